name: repro_planners  # name of the study's folder under <out>/studies  # the pouring world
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
    train:
      loss: granular
      loss_norm: l2
      steps: 16000
      steps_per_epoch: 200
      batch: 2
      learning_rate: 0.001
      noise_std: 0.0001
      constant_epochs: 40
      decay: 0.93
      validate_every: 5
      validation_rollouts: 4
      keep: best_validation
# sweep points (one_at_a_time): base
planning:
  cases: 4  # planning test cases: the first N targets (0: all)
  seeds: 5  # planner seeds per case
  planners: cmaes,lbfgs,adam,cmaes+lbfgs  # comma-separated planners: cmaes, ceres, nlopt:<ALGORITHM>
  dynamics: gns  # gns (the sweep's base model) or mpm (the simulator itself)  # the planning problem
  problem:
    via_points: 6  # Q, via-points per channel after the start pose
    horizon: 300  # H, frames of the planned trajectory (a multiple of via_points)
    rotation_scale: 3.141592653589793  # rad per unit of the decision vector
    translation_scale: 0.11  # m per unit of the decision vector
    alpha: 1000  # weight of the Sinkhorn divergence in J
    beta: 0.001  # weight of the trajectory's second differences in J
    max_rotation: 2.8973  # rad, bound on |rotation|
    max_translation: 0.1  # m, bound on |translation|
    max_rotation_step: 2.1973  # rad, rate limit between consecutive knots
    max_translation_step: 0.02  # m, rate limit between consecutive knots
    rate_limits: repair  # repair (roll out the nearest feasible plan, penalise the distance), penalty, or resample
    rate_penalty: 10  # J per squared scaled unit of repair distance or rate excess  # S_eps of the cost
    sinkhorn:
      p: 2  # ground cost exponent: 1 for |x-y|, 2 for |x-y|^2/2
      blur: 0.05  # final blur radius in metres; epsilon = blur^p
      scaling: 0.5  # epsilon-scaling ratio per step
      debias: true  # subtract the self-transport terms (Sinkhorn divergence)
      marginal_tolerance: 0  # 0 = GeomLoss; > 0 = iterate at the final epsilon until the plans' marginals are this close (L1) to the weights
      max_final_iterations: 10000  # cap on the iterations at the final epsilon  # planner settings
  planner:
    method: cmaes  # cmaes, ceres, or nlopt:<ALGORITHM> (a derivative-free NLopt algorithm)
    population: 8  # CMA-ES population lambda
    sigma0: 0.5  # CMA-ES initial step size (scaled units)
    iterations: 5  # CMA-ES iterations
    budget: 41  # rollouts at most, the start included
    tolerance: 1e-09  # CMA-ES: stop when J is flat to within this (0: never)
    seed: 1  # seed of the planner
    gradient_cost: 3.7  # lbfgs, adam, cmaes+lbfgs: rollouts one gradient is charged from the budget
    step: 0.05  # adam: step size in scaled units
    cmaes_share: 0.5  # cmaes+lbfgs: share of the budget CMA-ES spends before L-BFGS
    start_spread: 0.1  # lbfgs, adam: seeds after the first start this far (std, scaled units) from the start
    checkpoint_every: 1  # gradient planners: steps between the adjoint's stored frames (1: every frame; the same result)
