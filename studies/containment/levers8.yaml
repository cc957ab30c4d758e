# Containment (issue 22), round 8: round 7's 3 mm per-axis offset (the model that held the
# sand longest) as the base (the same job, in the store); beside it 5 mm, and the loss of
# the sand within R of the cup weighed 5 times.
name: containment8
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
      offset_std: 0.003
      offset_restore: 0.3
      offset_axes: acceleration
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.offset_std: [0.005]
    train.cup_weight: [5]
