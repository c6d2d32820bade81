# Human behaviour H-To-R (S1.3): tracks the MDP path and is drawn toward the robot.
# Loaded by envs2d.behaviour.load_behaviour; each term is a weighted sum over the QP horizon (S2.3).
name: to_robot
label: H-To-R
description: Tracks the MDP path while drawn toward the robot's position at the start of the step.
terms:
  - {kind: tracking, weight: 1.0}          # sum_k ||r(kD) - p_k||^2 (S1.3)
  - {kind: control_effort, weight: 1.0e-4}  # sum_k ||u_k||^2 (S1.3)
  - {kind: robot_distance, weight: 0.3}    # +0.3 sum_k ||pR - p_k||^2: drawn toward (S1.3)
# ORIGINAL 2.6: under fidelity.dataset_rule=original, H-To-R's initial rollouts never stop at the
# goal (the original tests for it only in H-Indep-R and H-Away-R); unused by the corrected profile.
dataset_goal_stop: false
