# @package _global_
# Beyond the paper (docs/extensions.md; docs/method.md S13.6): a robot fast enough to make
# impacts unsafe by its own speed. Under the paper's robot no impact comes near Omega_max: its
# goal is 0.54 m away and its plan ends at rest 4 steps ahead (S6.1), so it never moves faster
# than about 0.1 m/s. Here the robot crosses the human's world head-on along the human's start
# column x = 0.3, from y = 2.2 above the human's box [-0.125, 0.625]^2 to y = -1.3 below it
# (3.5 m), with a control bound of 0.35 per step: its top speed is 3 x 0.35 = 1.05 m/s (three
# steps of braking to the rest of S6.1 (d)), and the 3.5-m route is long enough for it (the
# human-free plan's peak speed is about 0.3 x the distance to the goal). A head-on impact at
# that speed with a still human has Omega = (2/3) 1.05 = 0.70 > 0.6: the safe-impact
# constraint of S5, not the human's restraint, is what must keep impacts safe.
# The constraints hold at the plan's 1-s samples only (S6.1, t = 1..4), and at 1.05 m/s the
# samples are 1.05 m apart, wider than the human's box. So the start is placed for the fastest
# sample to land where the human is: the robot accelerates 0.35, 0.70, 1.05 m/s and ends its
# third step, at 1.05 m/s, at y = 0.1 (with the start at y = 1.8 its samples fell at y = 0.75
# and -0.3, either side of the box, and CASI (0.6) hit the human at full speed: tried on 2 + 2
# trials). The human is H-Lunge-R, as in experiment=stress: drawn to the robot's position at
# the start of each step, it waits in the robot's column when the robot comes through, nearly
# still (tried, 2 trials per environment of planner=none: 7 of 10 with an unsafe collision, at
# Omega 0.58-0.81; H-Indep-R, which walks its own route around the obstacle: 1 of 10).
# 5 environments x H-Lunge-R x 4 planners x 30 trials = 600 trials. The control and position
# bounds are baked into the compiled NLPs (S6.1), so the experiment has libraries of its own:
#   python -m pipeline.tools.nlp_cache build --experiment stress_fast
#   python -m pipeline.run -m experiment=stress_fast results_dir=results/stress_fast
experiment_name: stress_fast
robot:
  start: [0.3, 2.2]                # S2.5 pR0, 1.575 m above the human's box, on x = 0.3
  goal: [0.3, -1.3]                # S2.5 pR*, 3.5 m below the start, 1.175 m below the box
  control_bound: 0.35              # S6.1 u in [-0.35, 0.35]^2: top speed 3 x 0.35 = 1.05 m/s
  position_bounds: [-1.4, 2.3]     # S6.1: the box holding start, goal and the route between
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: lunge
      planner: none,ca,casi_06,casi_03
      trial: range(0,30)
