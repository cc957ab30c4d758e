# Containment (issue 22), round 3: the noise's target restores the true next position, not
# only the velocity (train.noise_target: position), so that the model learns to undo a
# displacement as well as a velocity: round 2's models all let the sand sink with a one-step
# bias of 0.06-0.28 g, and with the velocity target a grain that has sunk is trained to stay
# where it is. The base: cup features, noise 3e-4, position target; beside it the same
# without the cup features, and with the pushforward trick (0..3 steps from step 4,000).
name: containment3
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
    model:
      K: 10
      C: 5
      control_inputs: true
      latent: 32
      hidden: 32
      graph: {radius: 0.015, max_neighbours: 20}
      clamp_to_bounds: true
      cup_features: distance
    train:
      loss: granular
      loss_norm: l2
      steps: 16000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0003
      noise_target: position
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
      pushforward_from: 4000
  axes:
    model.cup_features: [none]
    train.pushforward: [3]
