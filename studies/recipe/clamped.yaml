# Recipe search, step 6: step 5's base (clamped rollouts, 16,000 steps), its learning
# rate and training noise: lr 1e-3 (3e-4 in the base), noise 3e-4 m/frame (1e-4).
name: recipe_clamped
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
            noise_std: 0.0001, constant_epochs: 40, decay: 0.93, validate_every: 10}
  axes:
    train.learning_rate: [0.001]
    train.noise_std: [0.0003]
