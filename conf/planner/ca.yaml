# S1.4: collision avoidance only. CA is judged at the strictest threshold of the study (S8).
name: ca
label: CA
safety: ca                  # "ca" | "casi"
omega_max: null             # S1.4: not used in planning
omega_max_judged: 0.3       # S8: collisions of CA are judged at Omega_max = 0.3
