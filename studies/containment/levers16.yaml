# Containment (issue 35), round 16: the learning curve's 16x point of round 9's base (cup
# frame, rest weighed 100): 256,000 steps, the schedule stretched with it (the rate held for
# 640 epochs of 200 steps instead of 40, then x 0.93^(1/16) per epoch, so that it ends where
# the 16,000-step run's ends), validated every 16,000 steps (16 records, as the base), in
# bf16 on the CPU's units (the 1x and 4x points are fp32: bf16 was within fp32's spread over
# seeds on this AMD, results/precision/seeds, and its training step is about 1.3x faster at
# this size, BM_GnsTrainStep/285/32/10/1). No sweep axes: the one model.
name: containment16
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
      precision: bf16
    train:
      loss: granular
      loss_norm: l2
      steps: 256000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      rest_weight: 100
      constant_epochs: 640
      decay: 0.995475
      validate_every: 80
      validation_rollouts: 4
      keep: best_validation
