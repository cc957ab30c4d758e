# Recipe search, step 1: the learning rate, on the repro scale's dataset (the scene,
# simulator and dataset sections are configs/repro.yaml's, so the store shares them).
# The base model of the paper (K 10, C 5, control inputs, L_g) at latent 32, 8,000 steps
# of minibatch 2; the rate is held for 1,000 steps, then decays x0.944 every 100 steps
# (to a hundredth of the initial rate at the end).
name: recipe_lr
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
    train: {loss: granular, steps: 8000, steps_per_epoch: 100, batch: 2, learning_rate: 0.001,
            constant_epochs: 10, decay: 0.944, validate_every: 10}
  axes:
    train.learning_rate: [0.003, 0.001, 0.0003]
