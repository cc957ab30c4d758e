name: containment16  # name of the study's folder under <out>/studies  # the pouring world
scene:
# open-top container
  container:
    size_x: 0.1  # inner width in m
    size_y: 0.2  # inner length in m (pouring direction)
    size_z: 0.2  # inner wall height in m
    friction: 0.2  # Coulomb friction of walls and floor  # the pouring cup
  cup:
    outer_diameter: 0.07  # outer diameter in m
    height: 0.1  # outer height in m
    wall_thickness: 0.008  # wall and bottom thickness in m
    start_x: 0.05  # cup axis x at rest, m
    start_y: 0.1  # cup axis y at rest, m
    start_z: 0.21  # outer bottom z at rest, m
    pivot_height: 0.1  # rotation pivot above the outer bottom, m
    friction: 0.2  # Coulomb friction with sand
    particle_spacing: 0.0124  # spacing of the cup's particles, m  # cup pose bounds and rate limits
  limits:
    max_rotation: 2.8973  # rad, bound on |rotation|
    max_translation: 0.1  # m, bound on |translation|
    max_rotation_rate: 0.05  # rad per frame
    max_translation_rate: 0.002  # m per frame  # the MLS-MPM ground truth
simulator:
# sand material
  sand:
    youngs_modulus: 353700  # Young's modulus in Pa
    poisson_ratio: 0.3  # Poisson's ratio
    density: 400  # kg/m^3
    friction_angle: 20  # Drucker-Prager friction angle in degrees
  dx: 0.015625  # grid spacing in m
  frame_rate: 100  # recorded frames per second
  settle_frames: 100  # frames at rest first, dropped
  frames: 300  # recorded frames H
  cfl: 0.5  # CFL number of the automatic time step
  dt: 0  # fixed substep in s (0 = automatic)
  particles_per_cell: 8  # sand particles per cell
  fill_height: 0.0395  # m of sand in the cup at the start
  jitter: 0.3  # sampling jitter in lattice spacings
  max_speed: 10  # m/s above which a run fails
  seed: 1  # seed of the sampling jitter  # the trajectories of each split
dataset:
  per_family: 5  # training trajectories per pouring family
  noise_only: 1  # training trajectories with small noise only
  no_cup: 1  # training trajectories with no cup
  valid: 4  # validation trajectories
  test: 4  # test trajectories
  targets: 4  # planning test cases
  seed: 1  # seed of the trajectories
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
      frame: cup
      precision: bf16
    train:
      loss: granular
      loss_norm: l2
      steps: 256000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      rest_weight: 100
      constant_epochs: 640
      decay: 0.995475
      validate_every: 80
      validation_rollouts: 4
      keep: best_validation
# sweep points (one_at_a_time): base
