# Smoke study: the whole pipeline on a coarse scene in well under two minutes on 2 cores.
# The paper's scene and defaults, with a 1/64 m grid (125 sand and 160 cup particles), 20
# settling frames and the paper's 300 recorded frames (the training families pour over
# that horizon: 6 of the 7 pouring trajectories put most of their sand below the cup's
# start height; over 60 frames none did), one training trajectory per family and one of
# each other split.
name: smoke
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
# A tiny GNS and a three-point ablation (the base, the L_g+r loss, one message-passing
# step), a few hundred optimiser steps each. Its rollouts hold the sand within the scene
# bounds (clamp_to_bounds): a model this small lets poured sand fall through the floor.
sweep:
  mode: one_at_a_time
  base:
    model:
      K: 2
      C: 2
      latent: 16
      hidden: 16
      clamp_to_bounds: true
    train:
      steps: 300
      steps_per_epoch: 50
      learning_rate: 0.001
      validate_every: 2
  axes:
    train.loss: [granular, granular_rigid]
    model.K: [1, 2]
# Planning (paper Sec. IV-C) on one test case with one seed: CMA-ES through the base GNS
# over the whole horizon (300 frames, 6 via-points), a few iterations; then the MPM
# executes the plan.
planning:
  cases: 1
  seeds: 1
  planners: cmaes
  dynamics: gns
  problem:
    horizon: 300
  planner:
    population: 8
    iterations: 5
    budget: 41
