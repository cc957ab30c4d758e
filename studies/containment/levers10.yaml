# Containment (issue 35), round 10: the unrolled loss beside round 9's cup frame and rest
# weight. The base is round 9's base (cup frame, rest weighed 100) whose samples, from step
# 8,000 of 16,000, are 5-step unrolls of the model scored in position and velocity at each
# step (train.unroll); beside it 10-step unrolls, and the 5-step unroll without the rest
# weight.
name: containment10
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
      unroll: 5
      unroll_from: 8000
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.rest_weight: [1]
    train.unroll: [10]
