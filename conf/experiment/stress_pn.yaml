# @package _global_
# Beyond the paper (docs/extensions.md): the stress test (experiment=stress, a lunging human,
# conf/human/lunge.yaml) with the noise-aware planners (ellipsoids from the GP's predictive
# standard deviation, conf/planner/*_pn.yaml; docs/method.md S13.2): does covering the noise
# keep the lunge's impacts safe? 5 environments x H-Lunge-R x 3 planners x 30 trials = 450
# trials. The seeds are the stress run's (S1.5: they do not depend on the planner), so each trial
# pairs with the same trial of the standard planner in results/stress (`make report-stress-pn`).
#   python -m pipeline.run -m experiment=stress_pn results_dir=results/stress_pn
experiment_name: stress_pn
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: lunge
      planner: ca_pn,casi_06_pn,casi_03_pn
      trial: range(0,30)
