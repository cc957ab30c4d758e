# Containment (issue 35), round 11: round 9's base (cup frame, rest weighed 100) with rest
# counted only where the effective gravity in the cup frame is within 10 degrees of the
# cup's axis (train.rest_tilt: the sand slides along the cup's wall, friction 0.2, past
# about 11 degrees), and beside it the one-step targets averaged over 5 frames
# (train.target_average: 2); and a tilt of 20 degrees (the sand's friction angle). Of the
# training split's sand samples 42.9 % are at rest relative to the cup by speed alone, 15.1 %
# with a tilt of 10 degrees, 19.5 % with 20.
name: containment11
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
      frame: cup
    train:
      loss: granular
      loss_norm: l2
      steps: 16000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      rest_weight: 100
      rest_tilt: 10
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.rest_tilt: [20]
    train.target_average: [2]
