# @package _global_
# The paper's full grid (S1): 5 environments x 3 behaviours x 3 planners x 30 trials = 1350.
#   python -m pipeline.run -m experiment=paper      (or: make reproduce)
experiment_name: paper
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: indep,to_robot,away_robot
      planner: ca,casi_06,casi_03
      trial: range(0,30)
