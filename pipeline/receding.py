"""Receding horizon with the safety-stop fallback (S6.2, paper Alg. 1)."""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

PlanStatus = Literal["feasible", "shifted", "stop"]

#: Dimension of a control (2-D benchmark).
DIM = 2


class _Plan(Protocol):
    @property
    def feasible(self) -> bool: ...

    @property
    def control(self) -> np.ndarray: ...


class RecedingHorizon:
    """The stored plan of S6.2 and the rule that picks each executed control.

    At the start of a trial the stored plan is all safety stop (``u = 0``, the robot at rest).
    Each step: if the new solution is feasible it is stored and its first control executed;
    otherwise the stored plan is shifted by one, the safety stop appended, and its first control
    executed. Because a feasible plan ends at rest (terminal rest, S6.1), the robot is at rest
    after at most ``T - 1`` shifts and the safety stop keeps it there.

    Parameters
    ----------
    horizon : int
        ``T`` (S6.1: 4).
    """

    def __init__(self, horizon: int) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.horizon = horizon
        self._controls = np.zeros((horizon, DIM))
        self._from_feasible = 0  # entries of the stored plan that came from a feasible solve

    @property
    def controls(self) -> np.ndarray:
        """The stored plan ``(T, 2)``; row 0 is the control executed this step."""
        return self._controls.copy()

    def step(self, result: _Plan) -> tuple[np.ndarray, PlanStatus]:
        """Take one planning result; return the control to execute and the plan status.

        Returns
        -------
        control : numpy.ndarray
            ``(2,)``.
        status : {"feasible", "shifted", "stop"}
            ``feasible``: the new plan; ``shifted``: the next entry of an earlier feasible plan;
            ``stop``: the safety stop (no earlier feasible entry left).
        """
        if result.feasible:
            control = np.asarray(result.control, dtype=float).reshape(self.horizon, DIM)
            self._controls = control.copy()
            self._from_feasible = self.horizon
            status: PlanStatus = "feasible"
        else:
            self._controls = np.vstack([self._controls[1:], np.zeros((1, DIM))])
            self._from_feasible = max(self._from_feasible - 1, 0)
            status = "shifted" if self._from_feasible > 0 else "stop"
        return self._controls[0].copy(), status
