# Containment (issue 22), round 4: a share of the noise's displacement undone per step
# (train.restore_fraction with noise_target: position). Round 3's full restore (fraction 1)
# at noise 3e-4 made targets of ten standard deviations (the displacement ~1e-3 m against
# the x acceleration's std of 7e-5 m/frame^2) that swamped training; a fraction f is a spring
# of f per frame^2 toward the data, which against the resting bias of 0.06 g (5.9e-5
# m/frame^2) leaves an offset of 5.9e-5 / f m: 0.3 mm at f = 0.2. The base: cup features,
# repro's noise 1e-4, f = 0.2; beside it f = 0.05 and f = 0.5.
name: containment4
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
      noise_target: position
      restore_fraction: 0.2
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.restore_fraction: [0.05, 0.5]
