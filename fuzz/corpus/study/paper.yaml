# The paper's settings (RA-L 2022, Sec. IV-B, IV-D), for a cluster: the scene and data of
# configs/small.yaml, the full-size GNS (latent and hidden 128, K = 10, C = 5, at most 20
# neighbours as the authors' code) and the whole ablation of Fig. 5, trained for 2000
# epochs with lr 1e-4 for 500 epochs then x0.997 per epoch, minibatch 2. An epoch is one
# pass over the training samples (steps_per_epoch: 0): every frame of the 22 training
# trajectories that has C frames before it and one after, in minibatches of 2, so 3,234
# steps at C = 5 and about 6.5 million steps per model. That reading fits the paper's 12
# days on a V100 (about 6 steps a second); the 11 steps per epoch of one trajectory pair
# would be 22,000 steps, about an hour. `grain run configs/paper.yaml --dry-run` states the
# cost in core-hours.
name: paper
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
      latent: 128
      hidden: 128
      graph: {radius: 0.015, max_neighbours: 20}
    train:
      loss: granular
      epochs: 2000
      steps_per_epoch: 0
      batch: 2
      learning_rate: 0.0001
      constant_epochs: 500
      decay: 0.997
      validate_every: 100
  axes:
    train.loss: [granular, granular_rigid]
    model.control_inputs: [true, false]
    model.K: [1, 2, 4, 5, 6, 8, 10]
    model.C: [1, 2, 3, 4, 5]
