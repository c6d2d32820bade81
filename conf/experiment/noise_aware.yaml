# @package _global_
# Beyond the paper (docs/extensions.md): the noise-aware planners (ellipsoids from the GP's
# predictive standard deviation, conf/planner/*_pn.yaml; docs/method.md S13.2) on the ablation's
# part of the paper's grid: env1 and env2 x H-Indep-R, H-To-R, H-Away-R x 3 planners x 30 trials
# = 540 trials. Most noise-aware CA and CASI (0.3) trials run the full 50 steps; with compiled
# NLPs (make nlp-cache) a trial takes a few seconds (docs/extensions.md). The seeds are the
# paper's (S1.5), so each trial pairs with the same trial of the standard planner in
# results/paper (`make report-noise-aware`).
#   python -m pipeline.run -m experiment=noise_aware results_dir=results/noise_aware
experiment_name: noise_aware
hydra:
  sweeper:
    params:
      env: env1,env2
      human: indep,to_robot,away_robot
      planner: ca_pn,casi_06_pn,casi_03_pn
      trial: range(0,30)
