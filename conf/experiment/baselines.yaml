# @package _global_
# Beyond the paper (docs/extensions.md, docs/method.md S13.5): ISO/TS 15066's baselines, speed and
# separation monitoring (planner=ssm) and power and force limiting (planner=pfl), on the paper's
# grid: 5 environments x 3 behaviours x 2 planners x 30 trials = 900 trials. The seeds are the
# paper's (S1.5: they do not depend on the planner), so each trial pairs with the same trial of
# CA, CASI (0.6) and CASI (0.3) in results/paper (`make baselines`, `make report-baselines`).
# SSM's NLP is planner=none's library, PFL's its own:
#   python -m pipeline.tools.nlp_cache build --experiment baselines
#   python -m pipeline.run -m experiment=baselines results_dir=results/baselines
experiment_name: baselines
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: indep,to_robot,away_robot
      planner: ssm,pfl
      trial: range(0,30)
