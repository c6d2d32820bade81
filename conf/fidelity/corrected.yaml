# @package _global_
# Fidelity profile "corrected" (the default): the method as this project implements it, with the
# deviations from the authors' implementation listed in docs/fidelity.md (S11). Every key is one
# switch; flip one alone on the command line, e.g. fidelity.robot_execution=original.
fidelity:
  name: corrected
  solid_obstacles: true            # S11.1: obstacle and walls are solid pymunk shapes
  human_plan: world                # S2.3, S2.4: the plan keeps to the box and out of the obstacle; no rebound on contact
  original_qp_box_margin: 1.0e-6   # ORIGINAL 2.3 (used only by human_plan: original)
  dataset_rule: fixed              # S11.2: 3 rollouts x loop.dataset_steps (= 45 pairs)
  dataset_max_steps: 21            # ORIGINAL 2.6 (used only by dataset_rule: original)
  robot_execution: planned         # S11.3: the robot moves at vR + u, as the planner predicts
  infeasible_fallback: stop        # S11.4: no stored plan left -> safety stop u = 0
  radius: exact                    # S11.5: r^2 = lambda_max(Q)
  power_iterations: 8              # ORIGINAL 4.1 (used only by radius: power_iteration)
  minkowski_sum: guarded           # S4: Minkowski weight guarded by 1e-12 on both traces
  gp_fit: ours                     # S3: L-BFGS-B on log-parameters
  gp_jitter: single                # S3: mean and variance share K + sn^2 I
  surrogate: rescaled              # S6: CASI surrogate given to IPOPT in an equivalent, rescaled form
  nlp_formulation: reduced        # S6: 8 scaled controls, dynamics eliminated
  ca_constraint: exact             # S5: C_CA with the exact inverse of Q, C_CA >= 0
  ipopt_options: spec              # S6.1: IPOPT options of conf/solver
  collision_judging: substeps      # S8, S11.6: judged on the simulated sub-steps, at the colliding instants
