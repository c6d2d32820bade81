# Environment env3 of the benchmark (S1.2). Loaded by envs2d.environment.load_environment.
name: env3
# One box obstacle of 40 cells: inclusive cell-index ranges (S1.2); covers [-0.125, 0.375] x [0.175, 0.375] m.
obstacle:
  ix: [0, 9]
  iy: [6, 9]
# Human start position in m (S2.5) and goal cell (S1.1: centre (0.3, 0.5)).
human_start: [0.3, 0.0]
human_goal_cell: [8, 12]
