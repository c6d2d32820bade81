# One closed-loop trial (S7) and its initial dataset (S2.5).
max_steps: 50                     # S7 at most 50 steps; #Itr = 50 if never reached
dataset_starts: [[0.3, 0.0], [0.25, 0.0], [0.35, 0.0]]   # S2.5 three rollouts
dataset_steps: 15                 # S2.5 15 steps each = 45 pairs
store_trajectory: true            # write trajectory.npz (sub-steps) beside record.json
