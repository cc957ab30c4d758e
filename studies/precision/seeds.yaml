# Issue 26, bf16 training against seed noise: repro.yaml's dataset and base model (the fp32
# base's train job has repro's hash) trained in fp32 and in bf16, each with 3 training seeds
# (sweep.replicates), evaluated without planning. The question: does the precision move the
# models' test S_eps more than the seeds do? (results/precision/seeds/ once it has run.)
name: precision_seeds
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
    train:
      loss: granular
      loss_norm: l2
      steps: 16000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  replicates: 3
  axes:
    model.precision: [bf16]
