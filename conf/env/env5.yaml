# Environment env5 of the benchmark (S1.2). Loaded by envs2d.environment.load_environment.
name: env5
# One box obstacle of 40 cells: inclusive cell-index ranges (S1.2); covers [0.025, 0.525] x [0.275, 0.475] m.
obstacle:
  ix: [3, 12]
  iy: [8, 11]
# Human start position in m (S2.5) and goal cell (S1.1: centre (0.3, 0.5)).
human_start: [0.3, 0.0]
human_goal_cell: [8, 12]
