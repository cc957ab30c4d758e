# Recipe search, step 5: the scene's bounds. Step 4's 32,000-step model followed the cup
# (one-step accelerations within ~10 %) but its poured sand fell through the container's
# floor: sand reaches the floor at ~0.02 m a frame, farther than the boundary features see
# (R = 0.015 m). The base holds predicted sand within the bounds in the rollout
# (model.clamp_to_bounds); the axis also lets the features see the walls 0.05 m away.
# Step 3's recipe at 16,000 steps (epochs of 200 steps: held for 8,000, then x0.93).
name: recipe_bounds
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
    model.boundary_range: [0.05]
