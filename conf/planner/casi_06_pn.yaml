# @package _global_
# Beyond the paper (docs/extensions.md): CASI with Omega_max = 0.6 (S1.4) and noise-aware
# ellipsoids. The ellipsoids of S4 are built from the GP's predictive standard deviation
# sqrt(sigma_j^2 + n_j), latent plus the fitted noise variance n_j (S3), instead of the latent
# sigma_j. This file sets the reachability block too, hence the global package.
planner:
  name: casi_06_pn
  label: CASI (0.6) pn
  safety: casi
  omega_max: 0.6               # S1.4
  omega_max_judged: 0.6        # S8: a CASI planner is judged at its own Omega_max
reachability:
  uncertainty: predictive     # "latent" (S3, S4; the default) | "predictive" (latent + noise)
