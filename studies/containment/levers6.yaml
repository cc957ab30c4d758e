# Containment (issue 22), round 6: round 5's offset of 1.5 mm (restore 0.3) took the resting
# bias from 0.07-0.12 g to 0.012-0.015 g and the wall's stiffness from 0.001-0.004 to 0.026-0.028
# per frame^2, yet the sand still leaks early, as the cup starts to move: a spring of 0.03
# per frame^2 stops a grain that the cup meets at 1 mm per frame only ~6 mm in, nearly
# through the 8 mm wall. The base is that model (same hash: it is in the store); beside it
# a larger offset (3 mm), the whole offset undone per step (a spring of 1 per frame^2), and
# the loss of the sand within R of the cup weighed 5 times.
name: containment6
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
      offset_std: 0.0015
      offset_restore: 0.3
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.offset_std: [0.003]
    train.offset_restore: [1.0]
    train.cup_weight: [5]
