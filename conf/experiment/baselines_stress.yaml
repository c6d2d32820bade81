# @package _global_
# Beyond the paper (docs/extensions.md, docs/method.md S13.5): ISO/TS 15066's baselines, SSM
# (planner=ssm) and PFL (planner=pfl), on the stress test's grid (experiment=stress: the lunging
# human H-Lunge-R, S13.3): 5 environments x H-Lunge-R x 2 planners x 30 trials = 300 trials. The
# seeds are the stress run's (S1.5), so each trial pairs with the same trial of None, CA,
# CASI (0.6) and CASI (0.3) in results/stress (`make baselines-stress`, `make report-baselines`).
#   python -m pipeline.tools.nlp_cache build --experiment baselines_stress
#   python -m pipeline.run -m experiment=baselines_stress results_dir=results/baselines_stress
experiment_name: baselines_stress
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: lunge
      planner: ssm,pfl
      trial: range(0,30)
