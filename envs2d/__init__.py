"""The simulated world of the 2D benchmark (S1, S2): grid, MDP, behaviours, pymunk world.

It imports neither CasADi nor Hydra nor the pipeline, and is usable without a planner.

Modules
-------
grid         the 15 x 15 cell grid (S1.1)
environment  one box obstacle, the human's start and goal; ``load_environment`` (S1.2)
mdp          value iteration and the policy (S2.1)
behaviour    weighted cost terms of the human; ``load_behaviour`` (S1.3, S9)
reference    the reference trajectory of one step (S2.2)
human_qp     the human's QP, solved exactly (S2.3)
world        the pymunk world and ``World.step`` (S2.4)
dataset      the initial dataset (S2.5)
files        YAML reading (environments, behaviours, the world) for the render command and tests
render       ``python -m envs2d.render``: environment figures
validation   the one config validator: ``Checker`` and ``read_dataclass``, shared with the pipeline
"""
