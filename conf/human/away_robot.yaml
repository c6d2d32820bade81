# Human behaviour H-Away-R (S1.3): tracks the MDP path and is pushed away from the robot.
# Loaded by envs2d.behaviour.load_behaviour; each term is a weighted sum over the QP horizon (S2.3).
# Strict convexity needs tracking + robot_distance > 0 (S1.3), here 1.0 - 0.1 = 0.9.
name: away_robot
label: H-Away-R
description: Tracks the MDP path while pushed away from the robot's position at the start of the step.
terms:
  - {kind: tracking, weight: 1.0}          # sum_k ||r(kD) - p_k||^2 (S1.3)
  - {kind: control_effort, weight: 1.0e-4}  # sum_k ||u_k||^2 (S1.3)
  - {kind: robot_distance, weight: -0.1}   # -0.1 sum_k ||pR - p_k||^2: pushed away (S1.3)
