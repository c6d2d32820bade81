"""The paper's method (S3-S6, S8): the GP, the reachable sets, the safety constraints, the
metrics, the MPC with its formulation and receding horizon, and its code generation.

Imports: numpy, scipy, casadi, ``records`` and ``envs2d`` only; nothing else of ``pipeline``
(the lowest layer).
"""
