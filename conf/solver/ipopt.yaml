# S6.1: IPOPT through CasADi. Every option is written out; keys under `ipopt` go to IPOPT as is.
print_time: false
ipopt:
  hessian_approximation: exact     # S6.1 exact Hessian
  linear_solver: mumps             # S6.1
  print_level: 0                   # S6.1
  sb: "yes"                        # no banner
  max_iter: 2000                   # S6.1
  acceptable_tol: 1.0e-4           # S6.1
  acceptable_constr_viol_tol: 1.0e-5  # S6.1
  acceptable_iter: 8               # S6.1
  bound_frac: 0.5                  # S6.1
feasibility_tol: 1.0e-6            # S6.1: a plan is feasible iff every constraint holds within this
warm_start: false                  # S6.1: shifted previous plan as initial guess (option, not default)
