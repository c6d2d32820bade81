# Ellipsoidal reachability (S4). Keys mirror pipeline.method.ellipsoids.ReachabilityParams; the step
# duration and the horizon are the robot's (robot.dt, robot.horizon).
beta: 2.0                         # S3 confidence scaling
l_mu: [0.05, 0.05]                # S4 Lipschitz constants L_mu (set by hand, as in the original)
l_sigma: [0.05, 0.05]             # S4 Lipschitz constants L_sigma
dt: ${robot.dt}
horizon: ${robot.horizon}
