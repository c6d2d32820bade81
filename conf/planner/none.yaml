# Beyond the paper (docs/extensions.md): the unconstrained baseline. The same MPC (S6.1)
# without any human constraint: no CA, no SI and no workspace rows, so it plans the human-free
# path to its goal. It still computes and records the ellipsoids E_p^t, E_v^t it would have had
# (S4), so its one-step containment and the audit are comparable with the other planners'.
name: none
label: None
safety: none                # "ca" | "casi" | "none"
omega_max: null             # not used in planning
omega_max_judged: 0.3       # S8: judged at the strictest threshold of the study, like CA
