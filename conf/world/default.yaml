# The simulated world (S1.1, S2). Keys mirror envs2d.world.WorldParams.
grid:
  n_cells: 15                # S1.1 15 x 15 cells
  first_centre: -0.1         # S1.1 cell centres -0.1 .. 0.6 (spacing 0.05 m)
  last_centre: 0.6
mdp:
  step_reward: -1.0          # S1.1 R(s) = -1 + 1[goal] - 10[obstacle]
  goal_bonus: 1.0
  obstacle_penalty: -10.0
  tolerance: 1.0e-5          # S2.1 stop when max(dV) - min(dV) < 1e-5
  max_sweeps: 10000          # guard only; it converges in a few dozen sweeps
reference:
  seconds_per_cell: 0.5      # S2.2 0.5 s per cell
  min_cells: 4               # S2.2 at least 4 cells
qp:
  step: 0.1                  # S2.3 D = 0.1 s
  min_horizon: 15            # S2.3 N >= 15
  applied_duration: 1.0      # S2.3 only the first 1 s of controls is applied
human_mass: 0.5              # S2.3, S2.4 mH
human_radius: 0.01           # S2.4 "small radius" for contact with obstacle and walls
contact_distance: 0.05       # S8 collision distance (the robot's sensor radius + human radius)
noise_sigma: 0.05            # S2.4 Brownian position noise per sqrt(s) per axis
substep: 0.01                # S2.4 0.01 s sub-steps
substeps_per_step: 100       # S2.4 100 per 1-s step
wall_thickness: 0.5          # geometry of the four static walls (outside the box)
collision_slop: 1.0e-5       # pymunk's allowed overlap, in m
solver_iterations: 10        # pymunk's contact solver iterations
max_projection_passes: 4     # noise projection passes out of static shapes
