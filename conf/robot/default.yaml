# The robot and its MPC (S2.5, S6).
start: [0.4, 0.0]                 # S2.5 pR0
goal: [0.2, 0.5]                  # S2.5 pR*
goal_tolerance: 0.1               # S2.5 reached when ||pR - pR*|| < 0.1
mass: 1.0                         # S5, S6.2 mR
horizon: 4                        # S4, S6.1 T
dt: 1.0                           # S6.2 one planning step = 1 s
control_bound: 0.03               # S6.1 u in [-0.03, 0.03]^2
position_bounds: [-0.1, 0.6]      # S6.1 pR in [-0.1, 0.6]^2
velocity_bound: 10.0              # S6.1 vR in [-10, 10]^2
control_weight: 0.001             # S6.1 J = 0.001 sum ||u||^2 + ||pR^4 - pR*||^2
terminal_weight: 1.0              # S6.1
human_workspace: [-10.0, 10.0]    # S6.1 (b) P_H box per axis; [-0.125, 0.625] is the human's real box
