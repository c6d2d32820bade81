# @package _global_
# A small grid for CI and a first look: 1 env x 3 behaviours x 3 planners x 2 trials = 18 trials.
#   python -m pipeline.run -m experiment=smoke
experiment_name: smoke
hydra:
  sweeper:
    params:
      env: env1
      human: indep,to_robot,away_robot
      planner: ca,casi_06,casi_03
      trial: range(0,2)
