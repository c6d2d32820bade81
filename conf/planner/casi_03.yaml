# S1.4: collision avoidance OR safe impact, Omega_max = 0.3.
name: casi_03
label: CASI (0.3)
safety: casi
omega_max: 0.3              # S1.4
omega_max_judged: 0.3       # S8
