# The smoke study (configs/smoke.yaml) with issue 35's objective (round 9's holding recipe:
# the cup frame, the cup features, the L2 loss with sand at rest weighed 100), its base beside
# the main job's objective: the acceptance asks that its GNS beat at_rest on test.
# Smoke study: the whole pipeline on a coarse scene in well under two minutes on 2 cores.
# The paper's scene and defaults, with a 1/64 m grid (125 sand and 160 cup particles), 20
# settling frames and the paper's 300 recorded frames (the training families pour over
# that horizon: 6 of the 7 pouring trajectories put most of their sand below the cup's
# start height; over 60 frames none did), one training trajectory per family and one of
# each other split.
name: smoke_objective
simulator:
  dx: 0.015625
  settle_frames: 20
  frames: 300
scene:
  cup: {particle_spacing: 0.0124}  # the repro scale's cup: about the sand's spacing
dataset:
  per_family: 1
  noise_only: 1
  no_cup: 1
  valid: 1
  test: 1
  targets: 1
  seed: 1
sweep:
  mode: one_at_a_time
  base:
    model:
      K: 2
      C: 2
      latent: 16
      hidden: 16
      clamp_to_bounds: true
      cup_features: distance
      frame: cup
    train:
      loss_norm: l2
      rest_weight: 100
      steps: 300
      steps_per_epoch: 50
      learning_rate: 0.001
      validate_every: 2
  axes:
    model.frame: [world]
    train.rest_weight: [1]
