# @package _global_
# Fidelity profile "original": every switch set to what the authors' implementation does
# (safe-dressing/safe_mpc_rss21 at 9aa4e1d), as docs/fidelity.md describes each one.
#   python -m pipeline.run -m experiment=paper fidelity=original results_dir=results/paper_original
fidelity:
  name: original
  solid_obstacles: false           # ORIGINAL 2.4: no solid shapes; the human's state is clipped into the box
  human_plan: original             # ORIGINAL 2.3: planned positions in [-0.125 + 1e-6, 0.625 - 1e-6], no obstacle, open loop
  original_qp_box_margin: 1.0e-6   # ORIGINAL 2.3 (used only by human_plan: original)
  dataset_rule: original           # ORIGINAL 2.6: a rollout ends in the goal cell or after 21 steps
  dataset_max_steps: 21
  robot_execution: original        # ORIGINAL 2.4: float32 u as constant acceleration (pR + vR + u/2), clipped
  infeasible_fallback: infeasible_control   # ORIGINAL 6.6: executes the infeasible solution's first control
  radius: power_iteration          # ORIGINAL 4.1: 8 power iterations from e1
  power_iterations: 8
  minkowski_sum: original         # ORIGINAL 4.1: p = sqrt(tr Q1 / (tr Q2 + 1e-9)), remainder first
  gp_fit: gpy                      # ORIGINAL 3: GPy's fit (Logexp, 1e-8 jitter, L-BFGS-B, 1000 iterations)
  gp_jitter: original              # ORIGINAL 3: mean +1e-8; variance +1e-8 after the fit, +1e-5 after updates
  surrogate: original              # ORIGINAL 6.4: C_SI - max(theta1 C_CA, theta2 C_CA) <= 0 given to IPOPT
  nlp_formulation: original       # ORIGINAL 6.1: 24 variables, dynamics and bounds as rows, its feasibility check
  ca_constraint: original          # ORIGINAL 6.4: 1e-9 on every entry of Q, C_CA >= 1e-6
  ipopt_options: original          # ORIGINAL 6.5: required_infeasibility_reduction 0.85
  collision_judging: original      # ORIGINAL 8.1: Hermite paths, unsafe if Omega > Omega_max anywhere in the second
# The original's datasets reach 3 x 21 = 63 pairs, plus one per step: a larger GP buffer.
gp:
  max_points: 120
