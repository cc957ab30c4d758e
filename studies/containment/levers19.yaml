# Containment (issue 35), round 19: round 18's recipe (cup frame, rest and onset weighed 100,
# bounded unrolls from step 12,000 with gradients capped at 60, the last weights kept) with
# 10-step unrolls instead of 3: a pour that does not happen diverges over more steps. One
# model, one thread beside the 16x run.
name: containment19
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
      onset_weight: 100
      unroll: 10
      unroll_from: 12000
      unroll_weights: each_step
      unroll_target: bounded
      max_grad_norm: 60
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: last
