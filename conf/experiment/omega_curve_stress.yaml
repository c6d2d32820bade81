# @package _global_
# Beyond the paper (docs/extensions.md, docs/method.md S13.4): the Omega_max curve of CASI on the
# stress test's grid (experiment=stress: the lunging human H-Lunge-R, S13.3): 5 environments x
# H-Lunge-R x 5 planners (Omega_max 0.1, 0.2, 0.45, 0.8, 1.0) x 30 trials = 750 trials. The points
# 0.3, 0.6, CA and the unconstrained baseline are the stress run's trials (results/stress/records,
# same configs and seeds, checked by `analysis.omega_curve summarise --baseline`).
#   python -m pipeline.run -m experiment=omega_curve_stress results_dir=results/omega_curve_stress/run
# (or: make omega-curve-stress).
experiment_name: omega_curve_stress
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: lunge
      planner: casi_01,casi_02,casi_045,casi_08,casi_10
      trial: range(0,30)
