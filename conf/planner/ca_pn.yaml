# @package _global_
# Beyond the paper (docs/extensions.md): CA (S1.4) with noise-aware ellipsoids. The
# ellipsoids of S4 are built from the GP's predictive standard deviation sqrt(sigma_j^2 + n_j),
# latent plus the fitted noise variance n_j (S3), instead of the latent sigma_j. This file sets
# the reachability block too, hence the global package.
planner:
  name: ca_pn
  label: CA pn
  safety: ca
  omega_max: null             # S1.4: not used in planning
  omega_max_judged: 0.3       # S8: judged at Omega_max = 0.3, like CA
reachability:
  uncertainty: predictive     # "latent" (S3, S4; the default) | "predictive" (latent + noise)
