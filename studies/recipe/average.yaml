# Recipe search, step 11: weight averaging. The validation rollouts of one model move up to
# fivefold between records 1,000 steps apart (steps 8 and 10): the weights wander with
# gradients dominated by the sand's frame-to-frame jitter (on the training frames even a
# three-frame smoothing of the true accelerations is only 25 % better in L1 than zero).
# Step 10's best (L2, lr 1e-3) with an exponential moving average of its weights, decay
# 0.999 (about 1,000 steps) and 0.9997 (about 3,300), validated and kept.
name: recipe_average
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
    train: {loss: granular, loss_norm: l2, steps: 16000, steps_per_epoch: 200, batch: 2, learning_rate: 0.001,
            noise_std: 0.0001, constant_epochs: 40, decay: 0.93, validate_every: 5,
            validation_rollouts: 4, keep: best_validation, weight_average: 0.999}
  axes:
    train.weight_average: [0.9997]
