# @package _global_
# The smallest real sweep, for the sweep's own tests (tests/pipeline/test_sweep.py) and a quick
# check of a launcher: 1 env x 1 behaviour x 2 planners x 2 trials = 4 trials of 3 steps each.
# The trials are real closed loops (S7), only cut short, so they take well under a second.
#   python -m pipeline.run -m experiment=tiny results_dir=/tmp/tiny
experiment_name: tiny
loop:
  max_steps: 3               # S7 allows 50; 3 is enough to exercise planner, world and record
hydra:
  sweeper:
    params:
      env: env1
      human: indep
      planner: ca,casi_06
      trial: range(0,2)
