# Beyond the paper, the stress experiment (conf/experiment/stress.yaml; docs/extensions.md,
# section 1): a human that lunges at the robot. Same terms as H-To-R (S1.3), the attraction ten
# times stronger. The QP's positions then aim at the weighted mean (r + 3 pR) / 4 of its
# reference and the robot's position: it plans to close three quarters of its distance to the
# robot within its horizon, and with control effort nearly free (1e-4, as in the paper's
# behaviours) it does so within a few tenths of a second. A gap of 0.1-0.3 m closed in ~0.3 s is
# a speed of 0.3-1 m/s, so relative speeds above rho = 0.45 m/s (Omega > 0.3, S5) become
# possible; at H-To-R's 0.3 the largest impact potential of the paper run was 0.204.
# Strictly convex: tracking + robot_distance = 1.0 + 3.0 > 0 (S1.3).
name: lunge
label: H-Lunge-R
description: Tracks the MDP path while lunging at the robot's position at the start of the step.
terms:
  - {kind: tracking, weight: 1.0}          # sum_k ||r(kD) - p_k||^2 (S1.3)
  - {kind: control_effort, weight: 1.0e-4}  # sum_k ||u_k||^2 (S1.3)
  - {kind: robot_distance, weight: 3.0}    # +3.0 sum_k ||pR - p_k||^2: drawn hard toward
# The initial rollouts stop at the goal only under fidelity.dataset_rule=original, as for H-To-R.
dataset_goal_stop: false
