# Containment (issue 35), round 14: the unrolled loss measuring only what a rollout can do,
# from a holding model at a lower rate. Round 9's holding recipe (cup frame, rest weighed
# 100) trained one-step to step 12,000 (the rate already x 0.93^20 = 0.23 of its start),
# then 3-step unrolls started from and scored against the sand clamped to the scene bounds
# (train.unroll_target: bounded; in rounds 10 and 12 sand the simulator spilled past them
# entered the unroll outside, the first step's clamp moved it centimetres, and that jump
# dominated the loss: 103 raw against 0.12 bounded for round 9's model over 40 samples),
# each step weighed by its own rest, minibatch gradients capped at 60 (train.max_grad_norm;
# the one-step phase's norms fall from 40 to 15 by step 12,000). The weights after the last
# step are kept, so that the table shows what the unroll made. Beside it: the raw truth, no
# cap, and no rest weight (round 10's pouring model with this unroll).
name: containment14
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
      unroll: 3
      unroll_from: 12000
      unroll_weights: each_step
      unroll_target: bounded
      max_grad_norm: 60
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: last
  axes:
    train.unroll_target: [truth]
    train.max_grad_norm: [0]
    train.rest_weight: [1]
