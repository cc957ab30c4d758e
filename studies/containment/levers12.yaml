# Containment (issue 35), round 12: round 10's base (cup frame, rest weighed 100, 5-step
# unrolls from step 8,000), each unrolled step weighed by its own frame's rest (train.
# unroll_weights: each_step; round 10 weighed every step by the first frame's and leaked
# every grain), and beside it rest weighed 10.
name: containment12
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
      unroll_weights: each_step
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.rest_weight: [10]
