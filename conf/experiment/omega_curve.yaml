# @package _global_
# Beyond the paper (docs/extensions.md, docs/method.md S13.4): CASI swept over Omega_max on the
# paper's grid. The sweep runs the new points only: 5 environments x 3 behaviours x 5 planners
# (Omega_max 0.1, 0.2, 0.45, 0.8, 1.0) x 30 trials = 2250 trials. The points 0.3 and 0.6 and CA
# (the limit of no admissible impact) are the paper's own trials: the same configs and seeds
# (S1.5), read from results/paper/records, which `analysis.omega_curve summarise --baseline`
# checks trial by trial before it copies them.
#   python -m pipeline.tools.nlp_cache build --experiment omega_curve   # 25 new NLP libraries
#   python -m pipeline.run -m experiment=omega_curve results_dir=results/omega_curve/run
# (or: make omega-curve). Every point in one run instead, the paper's trials again:
#   ... experiment=omega_curve planner=ca,casi_01,casi_02,casi_03,casi_045,casi_06,casi_08,casi_10
experiment_name: omega_curve
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: indep,to_robot,away_robot
      planner: casi_01,casi_02,casi_045,casi_08,casi_10
      trial: range(0,30)
