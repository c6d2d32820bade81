"""The human's trajectory optimisation of one environment step, solved exactly (S2.3).

Variables ``p_k, v_k, u_k`` (k = 1..N) with fixed ``p_0, v_0``, semi-implicit Euler dynamics
``v_k = v_{k-1} + D u_k / mH``, ``p_k = p_{k-1} + D v_k`` and terminal rest ``v_N = 0``. The
dynamics are eliminated: per axis ``v = v_0 1 + H u`` and ``p = p_0 1 + D k v_0 + G u`` with
``H = (D / mH) L`` and ``G = D L H`` (``L`` the lower-triangular matrix of ones). What is left is an
equality-constrained least-squares problem in ``u`` with one constraint per axis, ``c^T u = -v_0``
(``c = (D / mH) 1``), solved through its KKT system with a Cholesky factor of the reduced Hessian.
The two axes share every matrix and are solved together.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from envs2d.behaviour import CostWeights
from envs2d.grid import FloatArray
from envs2d.reference import Reference


class HumanQPError(RuntimeError):
    """The human's QP has no unique solution (its reduced Hessian is not positive definite)."""


@dataclass(frozen=True)
class HumanQPParams:
    """Discretisation of the human's QP (S2.3)."""

    step: float = 0.1
    """``D``: time step of the QP and duration of one piecewise-constant control, in s (S2.3)."""
    min_horizon: int = 15
    """Smallest horizon ``N`` (S2.3: ``N = T_ref / D``, at least 15)."""
    applied_duration: float = 1.0
    """Time over which the plan's first controls are applied: one environment step, in s (S2.3)."""
    position_box: tuple[float, float] | None = None
    """Bounds ``lo <= p_k <= hi`` on every planned position, per axis, or None (no bound, the
    first version of S2.3). The world fills it in from the box the human lives in
    (``fidelity.human_plan``): a plan through a wall that the pymunk world then stops makes the
    human rebound."""
    obstacle: tuple[float, float, float, float] | None = None
    """``(x0, x1, y0, y1)``: a box the planned positions stay out of (the obstacle grown by the
    human's radius, S2.3), or None. Each planned position ``p_k`` is kept on the outer side of
    one face of the box, the face that separates the reference point ``r(kD)`` from it best
    (:func:`position_bounds`): one linear constraint per step, so the QP stays convex."""
    max_active_set_iterations: int = 200
    """Guard of the active-set solve when ``position_box`` binds."""

    def __post_init__(self) -> None:
        if not self.step > 0.0:
            raise ValueError(f"HumanQPParams.step must be > 0, got {self.step}")
        if self.n_applied < 1 or not np.isclose(self.n_applied * self.step, self.applied_duration):
            raise ValueError(
                f"applied_duration ({self.applied_duration}) must be a positive multiple of "
                f"step ({self.step})"
            )
        if self.min_horizon < self.n_applied:
            raise ValueError(
                f"min_horizon ({self.min_horizon}) must be >= the {self.n_applied} applied controls"
            )

    @property
    def n_applied(self) -> int:
        """Number of controls applied per environment step (10 by default: ``u_1..u_10``)."""
        return round(self.applied_duration / self.step)

    def horizon(self, reference_duration: float) -> int:
        """``N = T_ref / D`` rounded, at least :attr:`min_horizon` (S2.3)."""
        return max(round(reference_duration / self.step), self.min_horizon)


@dataclass(frozen=True)
class HumanPlan:
    """The exact solution of the human's QP (S2.3).

    Attributes
    ----------
    controls : ndarray, shape (N, 2)
        Forces ``u_1..u_N`` in N.
    positions : ndarray, shape (N, 2)
        ``p_1..p_N`` in m.
    velocities : ndarray, shape (N, 2)
        ``v_1..v_N`` in m/s; ``v_N = 0`` up to rounding.
    n_applied : int
        How many leading controls one environment step applies.
    """

    controls: FloatArray
    positions: FloatArray
    velocities: FloatArray
    n_applied: int

    @property
    def horizon(self) -> int:
        """``N``, the number of QP steps."""
        return int(self.controls.shape[0])

    @property
    def applied_controls(self) -> FloatArray:
        """The controls of the first environment step, shape ``(n_applied, 2)`` (S2.3)."""
        return self.controls[: self.n_applied]


@lru_cache(maxsize=64)
def dynamics_matrices(horizon: int, step: float, mass: float) -> tuple[FloatArray, FloatArray]:
    """The matrices ``G`` and ``H`` mapping controls to positions and velocities (S2.3).

    Parameters
    ----------
    horizon : int
        ``N``.
    step : float
        ``D`` in s.
    mass : float
        ``mH`` in kg.

    Returns
    -------
    G, H : ndarray, shape (N, N)
        ``p - p_free = G u`` and ``v - v_free = H u`` on one axis (read-only arrays).
    """
    ones_lower = np.tril(np.ones((horizon, horizon)))
    velocity_map = (step / mass) * ones_lower
    position_map = step * ones_lower @ velocity_map
    position_map.flags.writeable = False
    velocity_map.flags.writeable = False
    return position_map, velocity_map


def solve_human_qp(
    weights: CostWeights,
    reference: Reference,
    position: npt.ArrayLike,
    velocity: npt.ArrayLike,
    robot_position: npt.ArrayLike,
    mass: float,
    params: HumanQPParams | None = None,
) -> HumanPlan:
    """Solve the human's QP of one environment step exactly (S2.3).

    Cost ``W_T sum ||r(kD) - p_k||^2 + W_R sum ||pR - p_k||^2 + W_u sum ||u_k||^2
    + W_v sum ||v_k||^2`` subject to the dynamics and ``v_N = 0``.

    Parameters
    ----------
    weights : CostWeights
        Summed term weights of the behaviour (:meth:`HumanBehaviour.weights`).
    reference : Reference
        ``r(t)`` of this step (S2.2); it also sets the horizon.
    position, velocity : array_like, shape (2,)
        The human's current ``p_0`` and ``v_0``.
    robot_position : array_like, shape (2,)
        ``pR`` at the start of the step.
    mass : float
        The human's mass ``mH`` in kg (S2.3: 0.5).
    params : HumanQPParams, optional
        Discretisation; the values of S2.3 if omitted.

    Returns
    -------
    HumanPlan

    Raises
    ------
    HumanQPError
        If the reduced Hessian is not positive definite for this horizon.
    """
    params = params if params is not None else HumanQPParams()
    p0 = np.asarray(position, dtype=float)
    v0 = np.asarray(velocity, dtype=float)
    p_robot = np.asarray(robot_position, dtype=float)
    n = params.horizon(reference.duration)
    step_index = np.arange(1, n + 1, dtype=float)
    target = reference(step_index * params.step)
    g, h = dynamics_matrices(n, params.step, mass)
    free_position = p0 + np.outer(step_index * params.step, v0)
    free_velocity = np.broadcast_to(v0, (n, 2))
    hessian, rhs = _normal_equations(weights, g, h, target, p_robot, free_position, free_velocity)
    controls = _solve_with_terminal_rest(hessian, rhs, h[-1], v0, weights)
    if params.position_box is not None or params.obstacle is not None:
        controls = _bound_positions(
            controls, hessian, rhs, h[-1], v0, g, free_position, target, params
        )
    return HumanPlan(
        controls=controls,
        positions=free_position + g @ controls,
        velocities=free_velocity + h @ controls,
        n_applied=params.n_applied,
    )


def _normal_equations(
    weights: CostWeights,
    position_map: FloatArray,
    velocity_map: FloatArray,
    target: FloatArray,
    robot_position: FloatArray,
    free_position: FloatArray,
    free_velocity: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """The QP's matrices: ``hessian @ u = rhs`` (the halved gradient of the cost in ``u``).

    ``hessian`` is shared by both axes, shape ``(N, N)``; ``rhs`` has one column per axis,
    shape ``(N, 2)``.
    """
    g, h = position_map, velocity_map
    hessian = (
        weights.position * (g.T @ g)
        + weights.velocity_damping * (h.T @ h)
        + weights.control_effort * np.eye(g.shape[0])
    )
    rhs = g.T @ (
        weights.tracking * target
        + weights.robot_distance * robot_position
        - weights.position * free_position
    ) - weights.velocity_damping * (h.T @ free_velocity)
    return hessian, rhs


def _solve_with_terminal_rest(
    hessian: FloatArray,
    rhs: FloatArray,
    rest_row: FloatArray,
    v0: FloatArray,
    weights: CostWeights,
) -> FloatArray:
    """The controls of the QP without position bounds, both axes, shape ``(N, 2)``.

    Terminal rest ``v_N = v_0 + c^T u = 0`` with ``c = rest_row = (D / mH) 1``: the KKT
    system solved through its Schur complement, with a Cholesky factor of ``hessian``.
    """
    import scipy.linalg  # here, not at start-up (docs/performance.md)

    try:
        factor = scipy.linalg.cho_factor(hessian)
    except np.linalg.LinAlgError as error:
        raise HumanQPError(
            f"the human's QP is not strictly convex for horizon {hessian.shape[0]} with weights "
            f"{weights}"
        ) from error
    c = rest_row
    unconstrained = scipy.linalg.cho_solve(factor, rhs)
    hessian_inv_c = scipy.linalg.cho_solve(factor, c)
    multiplier = (c @ unconstrained + v0) / (c @ hessian_inv_c)
    return unconstrained - np.outer(hessian_inv_c, multiplier)


def _bound_positions(
    controls: FloatArray,
    hessian: FloatArray,
    rhs: FloatArray,
    rest_row: FloatArray,
    v0: FloatArray,
    position_map: FloatArray,
    free_position: FloatArray,
    target: FloatArray,
    params: HumanQPParams,
) -> FloatArray:
    """The bounds of :func:`position_bounds` (walls, obstacle face) on the planned positions.

    Each axis whose plan without bounds leaves them is solved again with them by the
    active-set method (:func:`_bounded_axis`); the other axis keeps its controls. ``controls``
    (shape ``(N, 2)``) is changed in place and returned.
    """
    g = position_map
    lower, upper = position_bounds(target, params.position_box, params.obstacle)
    for axis in range(2):
        lo, hi = lower[:, axis], upper[:, axis]
        planned = free_position[:, axis] + g @ controls[:, axis]
        if np.any(planned < lo) or np.any(planned > hi):
            controls[:, axis] = _bounded_axis(
                hessian,
                rhs[:, axis],
                rest_row,
                -v0[axis],
                g,
                free_position[:, axis],
                lo,
                hi,
                params,
            )
    return controls


#: The faces of an obstacle box a planned position can be kept behind, in tie-break order:
#: (axis, the side of the face the position stays on, index of the face in (x0, x1, y0, y1)).
#: ``-1``: ``p[axis] <= face`` (left of x0, below y0); ``+1``: ``p[axis] >= face``.
_FACES: tuple[tuple[int, int, int], ...] = ((0, -1, 0), (0, 1, 1), (1, -1, 2), (1, 1, 3))


def position_bounds(
    targets: FloatArray,
    box: tuple[float, float] | None,
    obstacle: tuple[float, float, float, float] | None,
) -> tuple[FloatArray, FloatArray]:
    """Per-step, per-axis bounds ``lower <= p_k <= upper`` of the human's plan (S2.3).

    The walls give the box on every step. The obstacle is not convex to stay out of, so each
    step keeps the planned position on the outer side of one face of the box ``obstacle``: the
    face whose outside the reference point ``r(kD)`` lies deepest in (a separating half-plane
    between the point and the box; where the reference cuts a corner of the box, the face it
    penetrates least). A face whose outside leaves no room inside the walls (an obstacle that
    touches a wall) is never chosen. Faces are axis-aligned, so each constraint bounds one axis
    and the axes stay separate.

    Parameters
    ----------
    targets : ndarray, shape (N, 2)
        The reference points ``r(kD)``, k = 1..N.
    box : (low, high) or None
        The walls: the same bounds on both axes, or None.
    obstacle : (x0, x1, y0, y1) or None
        The box to stay out of, or None.

    Returns
    -------
    lower, upper : ndarray, shape (N, 2)
        ``-inf`` / ``inf`` where nothing bounds.
    """
    n = targets.shape[0]
    lower = np.full((n, 2), -np.inf)
    upper = np.full((n, 2), np.inf)
    if box is not None:
        lower[:] = box[0]
        upper[:] = box[1]
    if obstacle is None:
        return lower, upper
    faces = [
        (axis, side, obstacle[index])
        for axis, side, index in _FACES
        if (box is None)
        or (side < 0 and obstacle[index] > box[0])
        or (side > 0 and obstacle[index] < box[1])
    ]
    if not faces:
        raise HumanQPError(f"the obstacle {obstacle} leaves no room inside the box {box}")
    # Depth of each reference point outside each face (negative: on the obstacle's side).
    depth = np.stack([side * (targets[:, axis] - value) for axis, side, value in faces], axis=1)
    chosen = np.argmax(depth, axis=1)  # ties: the first face in _FACES order
    for k, face in enumerate(chosen):
        axis, side, value = faces[face]
        if side < 0:
            upper[k, axis] = min(upper[k, axis], value)
        else:
            lower[k, axis] = max(lower[k, axis], value)
    return lower, upper


def _bounded_axis(
    hessian: FloatArray,
    rhs: FloatArray,
    rest_row: FloatArray,
    rest_value: float,
    position_map: FloatArray,
    free_position: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    params: HumanQPParams,
) -> FloatArray:
    """One axis of the QP with the bounds ``lo_k <= p_k <= hi_k``: a primal active-set method.

    ``min 1/2 u^T H u - rhs^T u`` s.t. ``rest_row^T u = rest_value`` and
    ``lo_k - free_k <= G_k u <= hi_k - free_k``. Violated bounds are made active (as
    equalities) one at a time, the most violated first; an active bound whose multiplier has the
    wrong sign is released. The problem is strictly convex, so the point where no bound is
    violated and every multiplier has its sign is the unique optimum (KKT).
    """
    n = hessian.shape[0]
    active: dict[int, bool] = {}  # step k -> held at its upper bound (True) or its lower one
    for _ in range(params.max_active_set_iterations):
        rows = [rest_row, *(position_map[k] for k in active)]
        values = [
            rest_value,
            *((hi[k] if upper else lo[k]) - free_position[k] for k, upper in active.items()),
        ]
        a = np.array(rows)
        kkt = np.block([[hessian, a.T], [a, np.zeros((len(rows), len(rows)))]])
        try:
            solution = np.linalg.solve(kkt, np.concatenate([rhs, values]))
        except np.linalg.LinAlgError as error:
            raise HumanQPError(
                f"the human's QP has contradicting active bounds at steps {sorted(active)}"
            ) from error
        u, multipliers = solution[:n], solution[n:]
        # H u - rhs + A^T lambda = 0: an upper bound needs lambda >= 0, a lower one lambda <= 0.
        wrong = [
            k
            for k, lam in zip(active, multipliers[1:], strict=True)
            if (active[k] and lam < -1e-12) or (not active[k] and lam > 1e-12)
        ]
        if wrong:
            del active[wrong[0]]
            continue
        planned = free_position + position_map @ u
        excess = np.maximum(planned - hi, lo - planned)
        excess[list(active)] = 0.0
        worst = int(np.argmax(excess))
        if excess[worst] <= 1e-12:
            return u
        active[worst] = bool(planned[worst] > hi[worst])
    raise HumanQPError(
        f"the human's QP with its position bounds did not converge in "
        f"{params.max_active_set_iterations} active-set iterations"
    )
