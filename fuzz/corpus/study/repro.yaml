# The paper's study at a scale that fits (issue 10): its structure, scaled so that the whole
# study runs in at most 100 minutes on this machine's 2 cores from an empty store.
#
# The paper's structure: its scene, 100 settling and 300 recorded frames at 100 Hz, the
# Appendix's four pouring families (5 trajectories each) plus the noise-only and no-cup
# trajectories (20 + 2 for training), 4 validation and 4 test trajectories (the paper's 8
# evaluated simulations), 4 planning targets; the whole ablation of Fig. 5 (13 models: the
# base, L_g+r, no control inputs, K in {1,2,4,5,6,8} and C in {1,2,3,4} around K = 10,
# C = 5); Table I (4 targets x 5 CMA-ES seeds through the base model, each plan executed in
# the MPM); and the baselines (at_rest, rigid, mpm_coarse).
#
# Scaled: the grid at 1/64 m instead of 1/128 m (125 sand and 160 cup particles instead of
# 1,370 and 560: a GNS step and an MPM frame are about ten times cheaper), the network's
# latent and hidden width 32 instead of 128, training and planning budgets in minutes
# (below). README.md ("Reproducing the paper") says how the results change with scale.
name: repro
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
  axes:
    train.loss: [granular, granular_rigid]
    model.control_inputs: [true, false]
    model.K: [1, 2, 4, 5, 6, 8, 10]
    model.C: [1, 2, 3, 4, 5]
# Table I: the four targets, five seeds each, CMA-ES through the base model over the
# whole horizon. A rollout of the base model is about 1.7 s here; the paper's 3,000
# rollouts per seed would take 85 minutes each, so each seed has 41 (population 8, 5
# iterations, sigma0 0.5 around the start).
planning:
  cases: 4
  seeds: 5
  planners: cmaes
  dynamics: gns
  problem:
    horizon: 300
  planner:
    population: 8
    sigma0: 0.5
    iterations: 5
    budget: 41
