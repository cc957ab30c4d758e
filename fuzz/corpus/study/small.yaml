# Small study, paper-shaped: the paper's scene, grid (1/128 m), 100 settling and 300
# recorded frames, and the paper's 20 + 2 training trajectories, 4 validation, 4 test and
# 4 planning targets. About 30 minutes of simulation on 2 cores.
#
# The ablation is the paper's whole Fig. 5 (13 models: the base, L_g+r, no control inputs,
# K in {1,2,4,5,6,8}, C in {1,2,3,4}), at a scale this machine trains overnight: latent and
# hidden width 64 instead of 128 (a quarter of the multiply-adds), at most 20 neighbours per
# particle as the authors' code keeps, and the paper's 2000 epochs with its schedule
# (lr 1e-4 for 500 epochs, then x0.997 per epoch) compressed to 3 optimiser steps per
# epoch: 6000 steps of minibatch 2. README.md ("Scale of configs/small.yaml") has the
# measured cost.
name: small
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
      latent: 64
      hidden: 64
      graph: {radius: 0.015, max_neighbours: 20}
    train:
      loss: granular
      steps: 6000
      steps_per_epoch: 3
      batch: 2
      learning_rate: 0.0001
      constant_epochs: 500
      decay: 0.997
      validate_every: 250
  axes:
    train.loss: [granular, granular_rigid]
    model.control_inputs: [true, false]
    model.K: [1, 2, 4, 5, 6, 8, 10]
    model.C: [1, 2, 3, 4, 5]
# Table I: the four test cases, five planner seeds each, CMA-ES through the base model over
# 300 frames. The paper's budget (population 20, 150 iterations: 3,000 rollouts) would take
# about 400 hours here (a rollout of the base model is 30-45 s on one core; the paper
# took 10 hours per seed on a V100), so small plans with 101 rollouts per seed (population
# 10, 10 iterations, sigma0 0.5): about 13 hours on 2 cores (grain run --dry-run).
planning:
  cases: 4
  seeds: 5
  planners: cmaes
  dynamics: gns
  problem:
    horizon: 300
  planner:
    population: 10
    sigma0: 0.5
    iterations: 10
    budget: 101
