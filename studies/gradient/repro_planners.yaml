# Issue 36: configs/repro.yaml's Table I (4 targets x 5 seeds through its base model, every
# plan executed in the MPM) for CMA-ES and the gradient planners on one budget of 41
# rollout-equivalents (a gradient charged planner.gradient_cost = 3.7 rollouts, measured:
# bench/README.md, "Planning by gradients"). The base model alone: its train job, and the
# CMA-ES plans, are configs/repro.yaml's (the same hashes), without the ablation's 12 others.
# lbfgs and adam are deterministic from their start: seed 1 starts at CMA-ES's start, seeds
# 2-5 from it moved by N(0, 0.1^2) per scaled component (planner.start_spread).
name: repro_planners
scene:
  cup: {particle_spacing: 0.0124}   # about the sand's lattice spacing at this grid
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
# The best recipe of studies/recipe/ (bench/README.md, "Training recipe"; l2.yaml's
# learning_rate=0.001): 16,000 steps of minibatch 2, Adam at 1e-3 held for half of them,
# then x0.93 every 200 steps, the mean squared error of the normalised accelerations
# (DeepMind's GNS; the paper's L1 scored 0.0059 on test against this 0.0053), training noise
# 1e-4 m/frame, rollouts clamped to the scene, and the weights of the best of 16 validation
# records (4 rollouts each) kept.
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
# Table I: the four targets, five seeds each, CMA-ES through the base model over the
# whole horizon. A rollout of the base model is about 1.7 s here; the paper's 3,000
# rollouts per seed would take 85 minutes each, so each seed has 41 (population 8, 5
# iterations, sigma0 0.5 around the start).
planning:
  cases: 4
  seeds: 5
  planners: cmaes,lbfgs,adam,cmaes+lbfgs
  dynamics: gns
  problem:
    horizon: 300
  planner:
    population: 8
    sigma0: 0.5
    iterations: 5
    budget: 41
