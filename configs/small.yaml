# Small study, paper-shaped: the paper's scene, grid (1/128 m), 100 settling and 300
# recorded frames, and the paper's 20 + 2 training trajectories, 4 validation, 4 test and
# 4 planning targets. About 30 minutes of simulation on 2 cores.
name: small
dataset:
  per_family: 5
  noise_only: 1
  no_cup: 1
  valid: 4
  test: 4
  targets: 4
  seed: 1
