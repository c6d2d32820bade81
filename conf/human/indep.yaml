# Human behaviour H-Indep-R (S1.3): tracks the MDP path, ignores the robot.
# Loaded by envs2d.behaviour.load_behaviour; each term is a weighted sum over the QP horizon (S2.3).
name: indep
label: H-Indep-R
description: Tracks the obstacle-avoiding MDP path and ignores the robot.
terms:
  - {kind: tracking, weight: 1.0}          # sum_k ||r(kD) - p_k||^2 (S1.3)
  - {kind: control_effort, weight: 1.0e-4}  # sum_k ||u_k||^2 (S1.3)
