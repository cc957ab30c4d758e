# Containment (issue 22), round 5: an offset the velocities do not show. The stiffness probe
# (resting_stiffness) found the base model's wall stiffness nil and round 3's position target
# (fraction 1 of the random walk's displacement) no stiffer than the cup features alone
# (0.004 against 0.002-0.004 per frame^2): a random walk's displacement can be read off the
# jittering velocities, so the model learns to undo it from them, not from where the grain
# is. train.offset_std displaces each grain's whole history (velocities unchanged) and the
# target undoes offset_restore of it: only the geometry (the cup's signed distance, the
# neighbours) shows it. Holding the 0.06 g bias within 2 mm needs about 0.03 per frame^2.
# The base: cup features, repro's noise 1e-4 (velocity target), offset 5e-4 m, restore 0.3;
# beside it restore 0.1 and offset 1.5e-3 m.
name: containment5
scene:
  cup: {particle_spacing: 0.0124}
simulator:
  dx: 0.015625
dataset:
  per_family: 5
  noise_only: 1
  no_cup: 1
  valid: 4
  test: 4
  targets: 4
  seed: 1
sweep:
  mode: one_at_a_time
  base:
    model:
      K: 10
      C: 5
      control_inputs: true
      latent: 32
      hidden: 32
      graph: {radius: 0.015, max_neighbours: 20}
      clamp_to_bounds: true
      cup_features: distance
    train:
      loss: granular
      loss_norm: l2
      steps: 16000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      offset_std: 0.0005
      offset_restore: 0.3
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.offset_restore: [0.1]
    train.offset_std: [0.0015]
