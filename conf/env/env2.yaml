# Environment env2 of the benchmark (S1.2). Loaded by envs2d.environment.load_environment.
name: env2
# One box obstacle of 40 cells: inclusive cell-index ranges (S1.2); covers [0.175, 0.575] x [0.025, 0.275] m.
obstacle:
  ix: [6, 13]
  iy: [3, 7]
# Human start position in m (S2.5) and goal cell (S1.1: centre (0.3, 0.5)).
human_start: [0.3, 0.0]
human_goal_cell: [8, 12]
