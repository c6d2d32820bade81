# @package _global_
# The fidelity ablation's grid (docs/fidelity.md): env1 and env2 x 3 behaviours x 3 planners x 30
# trials = 540 trials, run once per single switch flipped from the corrected profile:
#   python -m pipeline.campaign.ablation      (or: make ablation)
# The corrected and original baselines are the same 540 trials of results/paper and
# results/paper_original (same seeds and configs).
experiment_name: ablation
hydra:
  sweeper:
    params:
      env: env1,env2
      human: indep,to_robot,away_robot
      planner: ca,casi_06,casi_03
      trial: range(0,30)
