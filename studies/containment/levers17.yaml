# Containment (issue 35), round 17: three training seeds of round 14's base (cup frame, rest
# weighed 100, bounded 3-step unrolls from step 12,000 with gradients capped at 60, the last
# weights kept), which held the sand on every rollout of its one seed: the acceptance is
# asked of 3 seeds (sweep.replicates: the first replicate is round 14's base itself).
name: containment17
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
  replicates: 3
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
