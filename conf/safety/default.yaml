# Safety quantities and metrics (S5, S8). Masses and the collision distance are the world's and
# the robot's own, so they cannot drift apart.
restitution: 1.0                          # S5 e
human_mass: ${world.human_mass}           # S5 mH = 0.5
robot_mass: ${robot.mass}                 # S5 mR = 1
theta1: 0.01                              # S5 surrogate slope for C_CA < 0
theta2: 1000.0                            # S5 surrogate slope for C_CA >= 0
collision_distance: ${world.contact_distance}   # S8 collision when ||pR - pH|| < 0.05
