# Beyond the paper (docs/extensions.md, docs/method.md S13.5): ISO/TS 15066's power and force
# limiting. The MPC of planner=none (S6.1 without any human constraint) with the robot's speed
# capped, ||vR^t|| <= rho - v_h for t = 1..4, so that an impact with a human at speed <= v_h has
# ||vR - vH|| <= rho, i.e. Omega <= Omega_max (S5). A cap <= 0 is a config error.
name: pfl
label: PFL
safety: pfl                   # "ca" | "casi" | "none" | "ssm" | "pfl"
omega_max: 0.3                # S5: rho = 0.3 (1/1 + 1/0.5) / 2 = 0.45 m/s, the study's strictest
omega_max_judged: 0.3         # S8: judged at its own Omega_max, like CASI
pfl:
  # v_h: as for planner=ssm, the fastest speed of the reference every behaviour tracks (S2.2),
  # sqrt(2) x 0.05 m per 0.5 s = 0.1414 m/s; the cap is 0.45 - 0.1414 = 0.3086 m/s.
  human_speed: 0.1414213562373095
