# Beyond the paper (docs/extensions.md, docs/method.md S13.4): CASI (S1.4) with Omega_max = 1.0, a
# point of the Omega_max curve (experiment=omega_curve). Only the threshold differs from
# casi_06 / casi_03; the file's name (and the results folder) is casi_ + Omega_max without its
# decimal point.
name: casi_10
label: CASI (1.0)
safety: casi
omega_max: 1.0              # S1.4
omega_max_judged: 1.0       # S8: a CASI planner is judged at its own Omega_max (the guarantee tested)
