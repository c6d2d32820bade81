"""The robot's safe MPC (S6): one NLP per planner kind, built once, solved with parameters.

The planner follows acados' split of a plain *spec* (:class:`PlannerSpec`: what to solve) from
the built *solver* (:class:`Planner`: the CasADi/IPOPT object, built once per process and reused
for every step and trial). Everything that changes between solves is an NLP parameter: the
robot's and human's current states and the GP posterior (S3, padded buffers), so new data never
rebuilds the solver (S11.8).

Decision variables are the controls ``u^1..u^T`` (``T = 4``); positions and velocities follow
from the dynamics of S6.2 (``vR^t = vR^{t-1} + u^t``, ``pR^t = pR^{t-1} + vR^t dt``), which are
linear, so eliminating them changes neither the feasible set nor the optimum, and keeps the NLP
at 8 variables. Their bounds become named linear constraints.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np

from pipeline.ellipsoids import (
    Ellipsoid,
    EllipsoidExpr,
    ReachabilityParams,
    predict_horizon,
    workspace_constraints,
)
from pipeline.gp_casadi import CasadiGP
from pipeline.safety import SafetyParams, ca_constraint, si_constraints, surrogate_constraints

SafetyKind = Literal["ca", "casi"]

#: Dimension of positions, velocities and controls (2-D benchmark).
DIM = 2


@dataclass(frozen=True)
class RobotParams:
    """The robot and its MPC objective and bounds (S2.5, S6.1, S6.2).

    Attributes
    ----------
    start : tuple of float
        Initial robot position ``pR0`` (S2.5).
    goal : tuple of float
        Robot goal ``pR*`` (S2.5).
    goal_tolerance : float
        The goal is reached when ``||pR - pR*|| <`` this (S2.5).
    mass : float
        Robot mass ``mR`` (S5, S6.2).
    horizon : int
        MPC horizon ``T`` (S4, S6.1).
    dt : float
        Step duration in s (S6.2).
    control_bound : float
        ``u^t in [-b, b]^2`` (S6.1).
    position_bounds : tuple of float
        ``pR^t in [lo, hi]^2`` (S6.1).
    velocity_bound : float
        ``vR^t in [-b, b]^2`` (S6.1).
    control_weight, terminal_weight : float
        ``J = w_u sum_t ||u^t||^2 + w_T ||pR^T - pR*||^2`` (S6.1).
    human_workspace : tuple of float
        The box ``P_H = [lo, hi]^2`` the position ellipsoids must lie in (S6.1 (b)).
    """

    start: tuple[float, float] = (0.4, 0.0)
    goal: tuple[float, float] = (0.2, 0.5)
    goal_tolerance: float = 0.1
    mass: float = 1.0
    horizon: int = 4
    dt: float = 1.0
    control_bound: float = 0.03
    position_bounds: tuple[float, float] = (-0.1, 0.6)
    velocity_bound: float = 10.0
    control_weight: float = 0.001
    terminal_weight: float = 1.0
    human_workspace: tuple[float, float] = (-10.0, 10.0)


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT options and the feasibility rule (S6.1).

    Attributes
    ----------
    ipopt : dict
        Options passed to IPOPT unchanged (``ipopt.<key>``).
    print_time : bool
        CasADi's own timing printout.
    feasibility_tol : float
        A solution is feasible iff every constraint holds within this when re-evaluated.
    warm_start : bool
        Start from the shifted previous plan instead of the human-free QP (S6.1 option).
    """

    ipopt: dict[str, Any] = field(
        default_factory=lambda: {
            "hessian_approximation": "exact",
            "linear_solver": "mumps",
            "print_level": 0,
            "sb": "yes",
            "max_iter": 2000,
            "acceptable_tol": 1e-4,
            "acceptable_constr_viol_tol": 1e-5,
            "acceptable_iter": 8,
            "bound_frac": 0.5,
        }
    )
    print_time: bool = False
    feasibility_tol: float = 1e-6
    warm_start: bool = False


@dataclass(frozen=True)
class PlannerSpec:
    """What a planner solves: its safety definition and every parameter (S1.4, S4-S6).

    Attributes
    ----------
    safety : {"ca", "casi"}
        Collision avoidance only, or collision avoidance OR safe impact (S1.4).
    safety_params : SafetyParams
        ``Omega_max`` (used by CASI only), masses, surrogate slopes (S5).
    robot : RobotParams
    reachability : ReachabilityParams
    solver : SolverOptions
    gp_max_points : int
        Size of the GP's padded parameter buffers (S3).
    """

    safety: SafetyKind
    safety_params: SafetyParams
    robot: RobotParams = field(default_factory=RobotParams)
    reachability: ReachabilityParams = field(default_factory=ReachabilityParams)
    solver: SolverOptions = field(default_factory=SolverOptions)
    gp_max_points: int = 100

    def __post_init__(self) -> None:
        if self.safety not in ("ca", "casi"):
            raise ValueError(f"safety must be 'ca' or 'casi', got {self.safety!r}")
        if self.robot.horizon != self.reachability.horizon:
            raise ValueError(
                f"robot.horizon ({self.robot.horizon}) must equal the prediction horizon "
                f"({self.reachability.horizon})"
            )
        if self.robot.dt != self.reachability.dt:
            raise ValueError("robot.dt must equal reachability.dt (one step = 1 s, S6.2)")


@dataclass(frozen=True)
class PlanResult:
    """The outcome of one planning step (S6.1).

    Attributes
    ----------
    feasible : bool
        Every constraint holds within ``feasibility_tol`` at the returned solution (IPOPT's
        own status is recorded but not trusted).
    solver_status : str
        IPOPT's return status.
    iterations : int
        IPOPT iterations.
    plan_time : float
        Wall time of the IPOPT solve in s (CasADi statistics ``t_wall_total``).
    control, robot_velocity, robot_position : numpy.ndarray
        The plan ``u^t``, ``vR^t``, ``pR^t`` for t = 1..T, each ``(T, 2)``.
    position_ellipsoids, velocity_ellipsoids : tuple of Ellipsoid
        ``E_p^1..E_p^T`` and ``E_v^1..E_v^T`` of the returned solution.
    violated : tuple of str
        Names of the constraints violated by more than the tolerance (empty iff feasible).
    max_violation : float
        Largest constraint violation (0 if none).
    """

    feasible: bool
    solver_status: str
    iterations: int
    plan_time: float
    control: np.ndarray
    robot_velocity: np.ndarray
    robot_position: np.ndarray
    position_ellipsoids: tuple[Ellipsoid, ...]
    velocity_ellipsoids: tuple[Ellipsoid, ...]
    violated: tuple[str, ...]
    max_violation: float


@dataclass(frozen=True)
class _Constraint:
    name: str
    expression: Any
    lower: float
    upper: float


def rollout(
    robot_position: Any, robot_velocity: Any, control: Any, dt: float
) -> tuple[list[Any], list[Any]]:
    """Robot dynamics of S6.2 over the horizon, for numbers or CasADi symbols.

    Parameters
    ----------
    robot_position, robot_velocity : array_like or casadi column
        ``pR^0``, ``vR^0``.
    control : sequence of 2-vectors
        ``u^1..u^T``.
    dt : float
        Step duration (S6.2, 1 s).

    Returns
    -------
    positions, velocities : list
        ``pR^1..pR^T`` and ``vR^1..vR^T``.
    """
    positions, velocities = [], []
    p, v = robot_position, robot_velocity
    for u in control:
        v = v + u  # unit mass and dt = 1 s: vR^t = vR^{t-1} + u^t (S6.2)
        p = p + v * dt
        positions.append(p)
        velocities.append(v)
    return positions, velocities


class Planner:
    """A built MPC solver for one :class:`PlannerSpec`; reuse it for every step and trial.

    Parameters
    ----------
    spec : PlannerSpec

    Notes
    -----
    Building takes a fraction of a second; :attr:`build_time` records it. Constraint names
    follow ``kind[t=..,i=..]`` so a violated constraint is reported by name (S6.1).
    """

    def __init__(self, spec: PlannerSpec) -> None:
        started = time.perf_counter()
        self.spec = spec
        self.gp = CasadiGP(spec.gp_max_points)
        robot = spec.robot
        horizon = robot.horizon

        u = ca.MX.sym("u", DIM * horizon)
        p_r0 = ca.MX.sym("pR0", DIM)
        v_r0 = ca.MX.sym("vR0", DIM)
        p_h0 = ca.MX.sym("pH0", DIM)
        goal = ca.MX.sym("goal", DIM)
        gp_parameters = ca.MX.sym("gp", self.gp.n_parameters)
        parameters = ca.vertcat(p_r0, v_r0, p_h0, goal, gp_parameters)
        controls = [u[DIM * t : DIM * (t + 1)] for t in range(horizon)]
        positions, velocities = rollout(p_r0, v_r0, controls, robot.dt)

        def gp_eval(z: Any) -> tuple[Any, Any, Any]:
            prediction = self.gp.predict(gp_parameters, z)
            return prediction.mean, prediction.std, prediction.mean_jacobian_position

        # E^1 from (pH0, pR0); E^{t+1} linearised at (c^t, pR^t) (S4).
        robot_plan = ca.horzcat(p_r0, *positions[: horizon - 1]).T
        position_ellipsoids, velocity_ellipsoids = predict_horizon(
            p_h0, robot_plan, gp_eval, spec.reachability
        )

        constraints = self._dynamics_constraints(positions, velocities)
        constraints += self._human_constraints(
            positions, velocities, position_ellipsoids, velocity_ellipsoids
        )
        self.constraint_names = tuple(c.name for c in constraints)
        g = ca.vertcat(*[c.expression for c in constraints])
        self._lbg = np.array([c.lower for c in constraints], dtype=float)
        self._ubg = np.array([c.upper for c in constraints], dtype=float)
        bound = robot.control_bound
        self._lbx = np.full(DIM * horizon, -bound)
        self._ubx = np.full(DIM * horizon, bound)

        objective = robot.control_weight * ca.sumsqr(u) + robot.terminal_weight * ca.sumsqr(
            positions[-1] - goal
        )
        nlp = {"x": u, "p": parameters, "f": objective, "g": g}
        options: dict[str, Any] = {
            "print_time": spec.solver.print_time,
            "record_time": True,
            "ipopt": dict(spec.solver.ipopt),
        }
        self._solver = ca.nlpsol("safe_mpc", "ipopt", nlp, options)
        self._g_function = ca.Function("constraints", [u, parameters], [g])
        ellipsoid_outputs = []
        for e in (*position_ellipsoids, *velocity_ellipsoids):
            ellipsoid_outputs += [e.centre, e.shape]
        self._ellipsoid_function = ca.Function("ellipsoids", [u, parameters], ellipsoid_outputs)

        # The human-free problem (S6.1 initial guess): same objective and robot constraints.
        free = self._dynamics_constraints(positions, velocities)
        qp = {
            "x": u,
            "p": ca.vertcat(p_r0, v_r0, goal),
            "f": objective,
            "g": ca.vertcat(*[c.expression for c in free]),
        }
        self._free_lbg = np.array([c.lower for c in free], dtype=float)
        self._free_ubg = np.array([c.upper for c in free], dtype=float)
        self._qp = ca.qpsol(
            "human_free_qp",
            "qrqp",
            qp,
            {
                "print_iter": False,
                "print_header": False,
                "print_info": False,
                "error_on_fail": False,
            },
        )
        self.build_time = time.perf_counter() - started

    # ------------------------------------------------------------------ constraints

    def _dynamics_constraints(
        self, positions: list[Any], velocities: list[Any]
    ) -> list[_Constraint]:
        robot = self.spec.robot
        lo, hi = robot.position_bounds
        vb = robot.velocity_bound
        out: list[_Constraint] = []
        for t, (p, v) in enumerate(zip(positions, velocities, strict=True), start=1):
            for axis, name in enumerate("xy"):
                out.append(_Constraint(f"position[t={t},{name}]", p[axis], lo, hi))
                out.append(_Constraint(f"velocity[t={t},{name}]", v[axis], -vb, vb))
        for axis, name in enumerate("xy"):
            # Terminal rest (paper constraint (d)).
            out.append(_Constraint(f"terminal_rest[{name}]", velocities[-1][axis], 0.0, 0.0))
        return out

    def _human_constraints(
        self,
        positions: list[Any],
        velocities: list[Any],
        position_ellipsoids: list[EllipsoidExpr],
        velocity_ellipsoids: list[EllipsoidExpr],
    ) -> list[_Constraint]:
        spec = self.spec
        lo, hi = spec.robot.human_workspace
        out: list[_Constraint] = []
        for t, e_p in enumerate(position_ellipsoids, start=1):
            # Paper (b): E_p^t inside P_H.
            values = workspace_constraints(e_p, (lo, lo), (hi, hi))
            for i in range(4):
                out.append(_Constraint(f"workspace[t={t},i={i + 1}]", values[i], -np.inf, 0.0))
        rho = spec.safety_params.rho
        for t, (p, v, e_p, e_v) in enumerate(
            zip(positions, velocities, position_ellipsoids, velocity_ellipsoids, strict=True),
            start=1,
        ):
            c_ca = ca_constraint(p, e_p)
            if spec.safety == "ca":
                out.append(_Constraint(f"ca[t={t}]", c_ca, 0.0, np.inf))
                continue
            surrogate = surrogate_constraints(
                si_constraints(v, e_v, rho),
                c_ca,
                spec.safety_params.theta1,
                spec.safety_params.theta2,
            )
            for i in range(4):
                out.append(_Constraint(f"si[t={t},i={i + 1}]", surrogate[i], -np.inf, 0.0))
        return out

    # ------------------------------------------------------------------ solving

    def human_free_plan(self, robot_position: np.ndarray, robot_velocity: np.ndarray) -> np.ndarray:
        """Controls of the problem without any human constraint (S6.1 initial guess).

        Falls back to the straight line to the goal (constant velocity over the horizon) if the
        QP solver fails.
        """
        robot = self.spec.robot
        p = np.concatenate([robot_position, robot_velocity, robot.goal])
        solution = self._qp(
            x0=np.zeros(DIM * robot.horizon),
            p=p,
            lbx=self._lbx,
            ubx=self._ubx,
            lbg=self._free_lbg,
            ubg=self._free_ubg,
        )
        if self._qp.stats().get("success", False):
            return np.asarray(solution["x"], dtype=float).ravel()
        return self.straight_line_plan(robot_position, robot_velocity)

    def straight_line_plan(
        self, robot_position: np.ndarray, robot_velocity: np.ndarray
    ) -> np.ndarray:
        """Controls that move at constant velocity along the straight line to the goal."""
        robot = self.spec.robot
        velocity = (np.asarray(robot.goal) - robot_position) / (robot.horizon * robot.dt)
        control = np.zeros((robot.horizon, DIM))
        control[0] = velocity - robot_velocity
        return np.clip(control, -robot.control_bound, robot.control_bound).ravel()

    def solve(
        self,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        human_position: np.ndarray,
        gp_parameters: np.ndarray,
        initial_guess: np.ndarray | None = None,
    ) -> PlanResult:
        """Solve the MPC of S6.1 once.

        Parameters
        ----------
        robot_position, robot_velocity : numpy.ndarray
            Current ``pR^0``, ``vR^0``, shape ``(2,)``.
        human_position : numpy.ndarray
            The TRUE current human position ``pH^0``, shape ``(2,)``.
        gp_parameters : numpy.ndarray
            :meth:`pipeline.gp_casadi.CasadiGP.pack` of the current posterior.
        initial_guess : numpy.ndarray, optional
            Controls ``(T * 2,)``; default: the human-free plan (S6.1).

        Returns
        -------
        PlanResult
        """
        robot = self.spec.robot
        p_r = np.asarray(robot_position, dtype=float)
        v_r = np.asarray(robot_velocity, dtype=float)
        parameters = np.concatenate(
            [p_r, v_r, np.asarray(human_position, dtype=float), robot.goal, gp_parameters]
        )
        x0 = self.human_free_plan(p_r, v_r) if initial_guess is None else initial_guess
        solution = self._solver(
            x0=x0, p=parameters, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg
        )
        stats = self._solver.stats()
        x = np.asarray(solution["x"], dtype=float).ravel()
        violated, max_violation = self._violations(x, parameters)
        control = x.reshape(robot.horizon, DIM)
        positions, velocities = rollout(p_r, v_r, list(control), robot.dt)
        ellipsoids = [np.asarray(v, dtype=float) for v in self._ellipsoid_function(x, parameters)]
        pairs = [
            Ellipsoid(centre=ellipsoids[2 * k].ravel(), shape=ellipsoids[2 * k + 1])
            for k in range(2 * robot.horizon)
        ]
        return PlanResult(
            feasible=not violated,
            solver_status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            plan_time=float(stats.get("t_wall_total", np.nan)),
            control=control,
            robot_velocity=np.array(velocities),
            robot_position=np.array(positions),
            position_ellipsoids=tuple(pairs[: robot.horizon]),
            velocity_ellipsoids=tuple(pairs[robot.horizon :]),
            violated=violated,
            max_violation=max_violation,
        )

    def _violations(self, x: np.ndarray, parameters: np.ndarray) -> tuple[tuple[str, ...], float]:
        """Re-evaluate every constraint at ``x``; names of those off by more than the tolerance."""
        tol = self.spec.solver.feasibility_tol
        g = np.asarray(self._g_function(x, parameters), dtype=float).ravel()
        excess = np.maximum(self._lbg - g, g - self._ubg)
        excess = np.where(np.isnan(g), np.inf, excess)
        names = [n for n, e in zip(self.constraint_names, excess, strict=True) if e > tol]
        bound_excess = np.maximum(self._lbx - x, x - self._ubx)
        for t, e in enumerate(bound_excess):
            if e > tol:
                names.append(f"control[t={t // DIM + 1},{'xy'[t % DIM]}]")
        worst = float(max(np.max(excess, initial=0.0), np.max(bound_excess, initial=0.0)))
        return tuple(names), max(worst, 0.0)
