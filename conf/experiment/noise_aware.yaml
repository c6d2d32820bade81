# @package _global_
# Beyond the paper (README "Beyond the paper"): the noise-aware planners (ellipsoids from the GP's
# predictive standard deviation, conf/planner/*_pn.yaml) on a subset of the paper's grid, env1
# and env2 x 3 behaviours x 3 planners x 30 trials = 540 trials. The seeds are the paper's
# (S1.5), so each trial pairs with the same trial of the standard planner in results/paper.
#   python -m pipeline.run -m experiment=noise_aware results_dir=results/noise_aware
experiment_name: noise_aware
hydra:
  sweeper:
    params:
      env: env1,env2
      human: indep,to_robot,away_robot
      planner: ca_pn,casi_06_pn,casi_03_pn
      trial: range(0,30)
