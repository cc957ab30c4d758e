# Recipe search, step 8: model selection. Step 5's base keeping the weights of its best
# validation record (mean per-frame rollout S_eps over all 4 validation trajectories, every
# 1,000 steps) instead of the last; and the same over 24,000 steps.
name: recipe_select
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
    model: {K: 10, C: 5, control_inputs: true, latent: 32, hidden: 32,
            graph: {radius: 0.015, max_neighbours: 20}, clamp_to_bounds: true}
    train: {loss: granular, steps: 16000, steps_per_epoch: 200, batch: 2, learning_rate: 0.0003,
            noise_std: 0.0001, constant_epochs: 40, decay: 0.93, validate_every: 5,
            validation_rollouts: 4, keep: best_validation}
  axes:
    train.steps: [24000]
