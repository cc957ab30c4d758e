# Recipe search, step 10: the loss norm. On the training frames the paper's L1 of predicting
# zero acceleration is 0.36 and step 8's base trains to 0.34-0.40: it has learnt little
# beyond "the sand is at rest", and its one-step predictions miss the cup's push and free fall
# by an order of magnitude (a probe at test frames 45-115). The mean squared error of
# DeepMind's GNS weighs those large, coherent accelerations above the sand's jitter.
# Step 8's base with the squared error (its L1 twin is recipe_select's base), and at lr 1e-3.
name: recipe_l2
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
    train: {loss: granular, loss_norm: l2, steps: 16000, steps_per_epoch: 200, batch: 2, learning_rate: 0.0003,
            noise_std: 0.0001, constant_epochs: 40, decay: 0.93, validate_every: 5,
            validation_rollouts: 4, keep: best_validation}
  axes:
    train.learning_rate: [0.001]
