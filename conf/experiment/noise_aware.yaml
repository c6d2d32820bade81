# @package _global_
# Beyond the paper (docs/extensions.md): the noise-aware planners (ellipsoids from the GP's
# predictive standard deviation, conf/planner/*_pn.yaml) on a subset of the paper's grid: env1 x
# H-Indep-R, H-To-R x 3 planners x 30 trials = 180 trials. More did not fit the time of the
# committed run: most noise-aware CA and CASI (0.3) trials run the full 50 steps (H-Away-R's
# all of them), at up to ~80 s a trial on the shared machine (docs/extensions.md). Add
# env=env1,env2 human=indep,to_robot,away_robot on the command line for the larger grid. The
# seeds are the paper's (S1.5), so each trial pairs with the same trial of the standard planner
# in results/paper.
#   python -m pipeline.run -m experiment=noise_aware results_dir=results/noise_aware
experiment_name: noise_aware
hydra:
  sweeper:
    params:
      env: env1
      human: indep,to_robot
      planner: ca_pn,casi_06_pn,casi_03_pn
      trial: range(0,30)
