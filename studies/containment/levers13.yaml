# Containment (issue 35), round 13: the learning curve of round 9's base (cup frame, rest
# weighed 100), which holds the sand best: 4x its steps (64,000), the schedule stretched with
# it (the rate held for 160 epochs of 200 steps instead of 40, then x 0.93^(1/4) per epoch,
# so that it ends where the 16,000-step run's ends), validated every 4,000 steps (16 records,
# as the base). No sweep axes: the one model.
name: containment13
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
      steps: 64000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      rest_weight: 100
      constant_epochs: 160
      decay: 0.98203
      validate_every: 20
      validation_rollouts: 4
      keep: best_validation
