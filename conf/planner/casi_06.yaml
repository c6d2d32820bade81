# S1.4: collision avoidance OR safe impact, Omega_max = 0.6.
name: casi_06
label: CASI (0.6)
safety: casi
omega_max: 0.6              # S1.4
omega_max_judged: 0.6       # S8: a CASI planner is judged at its own Omega_max
