# Recipe search, step 4: is step 3's recipe limited by its steps or by its batch? The
# same schedule stretched to 32,000 steps (epochs of 400 steps), and the same 8,000 steps
# with minibatches of 8 graphs at lr 1e-3: four times the work each.
name: recipe_long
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
            graph: {radius: 0.015, max_neighbours: 20}}
    train: {loss: granular, steps: 32000, steps_per_epoch: 400, batch: 2, learning_rate: 0.0003,
            noise_std: 0.0001, constant_epochs: 40, decay: 0.93, validate_every: 10}
  axes:
    train.steps: [32000]
