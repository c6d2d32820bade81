# @package _global_
# Beyond the paper (docs/extensions.md): a stress test of the safe-impact constraint. The
# paper's robot and environments with a human that lunges at the robot (conf/human/lunge.yaml),
# so that impacts above Omega_max = 0.3 happen, and the unconstrained baseline planner=none
# beside the paper's three: 5 environments x 1 behaviour x 4 planners x 30 trials = 600 trials.
#   python -m pipeline.run -m experiment=stress results_dir=results/stress
experiment_name: stress
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: lunge
      planner: none,ca,casi_06,casi_03
      trial: range(0,30)
