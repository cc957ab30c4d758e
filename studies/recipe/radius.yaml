# Recipe search, step 9: the neighbour radius. At 1/64 m the sand lies 6.3 mm apart and the
# cup's particles 12 mm apart, so R = 0.015 m (the paper's, at twice the resolution) gives a
# sand particle 13 neighbours on average and leaves 46 % of the sand seeing no cup particle;
# the paper's graph is capped by its 20 nearest neighbours. R = 0.02 and 0.025 restore that
# cap-limited graph (26 and 46 neighbours within R, 20 kept), around step 8's base.
name: recipe_radius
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
    model.graph.radius: [0.02, 0.025]
