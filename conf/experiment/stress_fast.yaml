# @package _global_
# Beyond the paper (docs/extensions.md; docs/method.md S13.4): a robot fast enough to make
# impacts unsafe by its own speed. Under the paper's robot no impact comes near Omega_max: its
# goal is 0.54 m away and its plan ends at rest 4 steps ahead (S6.1), so it never moves faster
# than about 0.2 m/s. Here the robot crosses the human's world head-on along the human's start
# column x = 0.3, from y = 1.8 above the human's box [-0.125, 0.625]^2 to y = -1.7 below it
# (3.5 m), with a control bound of 0.35 per step: its top speed is then 3 x 0.35 = 1.05 m/s
# (three steps of braking to the rest of S6.1 (d)), and the 3.5-m route is long enough for it
# (the human-free plan's peak speed is about 0.3 x the distance to the goal: 0.16 m/s for the
# paper's 0.54 m). It runs at that speed on the step that crosses the human's box (y from
# 0.75 to -0.3 m), and a head-on impact with a still human would have Omega = (2/3) 1.05 =
# 0.70 > 0.6. So the safe-impact constraint of S5, not the human's restraint, is what must
# keep impacts safe. The human is
# H-Lunge-R, as in experiment=stress: drawn to the robot's position at the start of each
# step, it waits in the robot's column x = 0.3 when the robot crosses, so that the impact is
# head-on with a nearly still human (tried before the run, 2 trials per environment of
# planner=none: H-Lunge-R gave 7 collisions in 10 trials, all at Omega = 0.70, the robot's
# speed; H-Indep-R, which walks its own route around the obstacle, 1 in 10).
# 5 environments x H-Lunge-R x 4 planners x 30 trials = 600 trials. The compiled NLPs are new
# ones (the control and position bounds are baked into them, S6.1): build them first.
#   python -m pipeline.tools.nlp_cache build --experiment stress_fast     (new NLPs: the bound)
#   python -m pipeline.run -m experiment=stress_fast results_dir=results/stress_fast
experiment_name: stress_fast
robot:
  start: [0.3, 1.8]                # S2.5 pR0, 1.175 m above the human's box, on x = 0.3
  goal: [0.3, -1.7]                # S2.5 pR*, 3.5 m below the start, 1.575 m below the box
  control_bound: 0.35              # S6.1 u in [-0.35, 0.35]^2: top speed 3 x 0.35 = 1.05 m/s
  position_bounds: [-1.9, 2.0]     # S6.1: the box holding start, goal and the route between
hydra:
  sweeper:
    params:
      env: env1,env2,env3,env4,env5
      human: lunge
      planner: none,ca,casi_06,casi_03
      trial: range(0,30)
