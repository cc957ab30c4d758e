# Containment (issue 22), round 7: the offset spread per axis in proportion to the
# acceleration's std (train.offset_axes: acceleration). Rounds 5-6's isotropic offsets put
# most of the restoring target in x, whose acceleration std (7e-5 m/frame^2) is a tenth of
# y's and z's, so the loss was mostly undoing x offsets (12-150). The base: round 5's
# 1.5 mm offset (restore 0.3) scaled per axis; beside it 3 mm.
name: containment7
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
      offset_std: 0.0015
      offset_restore: 0.3
      offset_axes: acceleration
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
  axes:
    train.offset_std: [0.003]
