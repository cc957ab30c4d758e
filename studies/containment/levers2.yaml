# Containment (issue 22), round 2: round 1's model told the cup's shape (levers.yaml's
# cup_features=distance point, the same train job) as the base, and one lever at a time
# beside it: the training noise three and ten times larger, the pushforward trick (0..3 of
# the model's own steps from step 4,000 of 16,000), sand-cup edges never dropped by the
# neighbour cap, and the cup features seen over 0.05 m (the cup's size) instead of R, so
# that every grain in the cup, not only those near its wall, knows it is in a cup (sand of
# the no-cup trajectory starts in the same place at rest, and falls).
name: containment2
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
      pushforward_from: 4000
  axes:
    train.noise_std: [0.0003, 0.001]
    train.pushforward: [3]
    model.graph.rigid_uncapped: [true]
    model.cup_range: [0.05]
