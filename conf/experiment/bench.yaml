# @package _global_
# The fixed sweep of `make bench-sweep` (pipeline/tools/bench_sweep.py): every environment, behaviour
# and planner of the paper's grid, 2 trials each = 90 trials, run once on 1 and once on 2 workers.
#   python -m pipeline.run -m experiment=bench results_dir=/tmp/bench
experiment_name: bench
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: indep,to_robot,away_robot
      planner: ca,casi_06,casi_03
      trial: range(0,2)
