# Recipe search, step 3: the training noise with the paper's normalisation (the dataset's
# statistics), and a schedule that holds the rate for half the steps; on the repro
# scale's dataset (scene, simulator and dataset sections as configs/repro.yaml's).
# K 10, C 5, control inputs, L_g, latent 32; 8,000 steps of minibatch 2 at lr 3e-4, held
# for 4,000 steps, then x0.93 every 100 steps (to 5 % of the initial rate).
name: recipe_noise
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
    train: {loss: granular, steps: 8000, steps_per_epoch: 100, batch: 2, learning_rate: 0.0003,
            noise_std: 0.0001, constant_epochs: 40, decay: 0.93, validate_every: 10}
  axes:
    train.noise_std: [0.0001, 0.00003]
