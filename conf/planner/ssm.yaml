# Beyond the paper (docs/extensions.md, docs/method.md S13.5): ISO/TS 15066's speed and
# separation monitoring. The MPC of planner=none (S6.1 without any human constraint) plus a
# monitor in the controller: a protective stop (u = -clip(vR, -0.03, 0.03), the fastest braking
# the control bound allows) whenever the measured separation ||pR - pH|| is below
#   S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r,
# v_r, T_s, S_s computed each step from the velocity the robot would move at (S13.5).
name: ssm
label: SSM
safety: ssm                   # "ca" | "casi" | "none" | "ssm" | "pfl"
omega_max: null               # not used in planning
omega_max_judged: 0.3         # S8: judged at the strictest threshold of the study, like CA
ssm:
  # v_h: the fastest speed of the reference every behaviour tracks (S2.2): a diagonal cell move,
  # sqrt(2) x 0.05 m (world.grid spacing) per 0.5 s (world.reference.seconds_per_cell)
  # = 0.1414 m/s (tests/pipeline/test_standard.py derives it from the world config).
  human_speed: 0.1414213562373095
  reaction_time: ${robot.dt}  # T_r: the separation is measured once per control period (S6.2)
  intrusion_distance: ${world.contact_distance}   # C: a contact is ||pR - pH|| < 0.05 m (S8)
  human_position_uncertainty: 0.0   # Z_d: the planner is given the true pH (S6.1)
  robot_position_uncertainty: 0.0   # Z_r: the robot moves exactly as planned (S2.4)
