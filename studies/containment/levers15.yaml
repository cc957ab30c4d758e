# Containment (issue 35), round 15: statistics of their own for the sand at rest (model.
# rest_statistics: sand whose last input velocity relative to the cup is below 1e-4 m/frame
# is flagged by a node feature and its output decoded, and its target normalised, with the
# resting sand's acceleration mean and std; docs/reference.md, "Statistics of the sand at
# rest"). Round 9's recipe with it instead of the rest weight (the base), and with both.
name: containment15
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
      rest_statistics: true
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
  axes:
    train.rest_weight: [100]
