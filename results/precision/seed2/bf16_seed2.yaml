model:
  K: 10
  C: 5
  control_inputs: true
  latent: 32
  hidden: 32
  graph: {radius: 0.015, max_neighbours: 20}
  clamp_to_bounds: true
  precision: bf16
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
  seed: 2
