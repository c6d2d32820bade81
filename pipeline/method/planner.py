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

Two constraint vectors, one feasible set
----------------------------------------
The *named* constraints are the method's own quantities (S5, S6.1: ``ca[t=..]``, ``si[t=..,i=..]``
as ``C_SI - max(theta1 C_CA, theta2 C_CA)``, ``workspace[..]`` ...). Feasibility is always judged
on them, re-evaluated numerically (S6.1). The vector IPOPT sees is an equivalent reformulation,
chosen for speed (measured on 72 closed-loop problems, see ``pipeline.tools.bench``):

* ``E_p^1``, ``E_v^1`` depend on parameters only (S4 step 1), so they are computed numerically
  before the solve and enter as parameters: one GP evaluation less in every function call
  (Hessian 1.03 -> 0.93 ms), and the four ``workspace[t=1,..]`` rows, which are constant in
  ``x`` (zero Jacobian rows, unfixable by IPOPT), leave the NLP; they are still checked.
* The surrogate ``C_SI_i <= max(theta1 C_CA, theta2 C_CA)`` (S5) is passed to IPOPT as
  ``min(C_SI_i / theta1, C_SI_i / theta2) - C_CA <= 0``, which has exactly the same zero
  sub-level set for ``theta1, theta2 > 0`` (case split on the sign of ``C_SI_i``, see
  :func:`surrogate_nlp_rows`). The S5 form carries ``theta2 C_CA`` of order 1e4 (``C_CA`` is
  ~1-100 when the robot is far from a small ellipsoid), i.e. slack values of 1e4, primal steps
  ``||d||`` of 1e2-1e4 and dual infeasibilities of 1e5 in the first iterations, and its kink
  sits at ``C_CA = 0``, exactly where CASI plans go (into an ellipsoid). The equivalent form is
  of the scale of ``C_CA`` and its kink sits at ``C_SI = 0``, which the slow robot rarely meets.
  CASI 0.6 iterations: median 18 -> 13, mean solve time 105 -> 25 ms; CASI 0.3: 32 -> 18.
* The controls are scaled to ``w = u / u_max in [-1, 1]`` (an affine change of variables: the
  barrier problem and the optimum are unchanged), so that IPOPT's ``bound_push`` (absolute 0.01)
  does not move the human-free initial guess by a sixth of the control range.
* The ellipsoid algebra of S4 (:func:`pipeline.method.ellipsoids.propagate`) is one SX function
  called from the MX graph (fewer MX nodes; the GP stays in MX, see
  :mod:`pipeline.method.gp_casadi`).

The variants of the fidelity switches are objects chosen once by name: the formulation of the
NLP (:class:`NlpFormulation`: :class:`ReducedFormulation` above, the original's
:class:`OriginalFormulation`; :data:`NLP_FORMULATIONS`, ``fidelity.nlp_formulation``) and the
form of the surrogate (:data:`SURROGATE_ROWS`, ``fidelity.surrogate``); their names are the
allowed values (:data:`NLP_FORMS`, :data:`SURROGATE_FORMS`).

How the functions are evaluated is a separate, speed-only choice (:mod:`pipeline.method.codegen`):
the interpreted MX functions, or the same functions generated as C, compiled once and cached on
disk (about half the PlanTime, bit-identical results). A planner starts interpreted and switches to
the compiled library as soon as it exists (:attr:`Planner.compiled`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import casadi as ca
import numpy as np

from pipeline.method.codegen import CodegenOptions, FunctionLibrary
from pipeline.method.ellipsoids import (
    Ellipsoid,
    EllipsoidExpr,
    ReachabilityParams,
    first_step,
    propagate,
    workspace_constraints,
)
from pipeline.method.gp_casadi import CasadiGP
from pipeline.method.safety import (
    SafetyParams,
    ca_constraint,
    si_constraints,
    surrogate_constraints,
)

log = logging.getLogger(__name__)

SafetyKind = Literal["ca", "casi", "none", "pfl"]
#: Safety definitions a planner's NLP may have: S1.4's two, ``none``, the unconstrained baseline
#: (no human constraint at all; its ellipsoids are still computed and recorded), and ``pfl``,
#: ISO/TS 15066's power and force limiting: no human constraint, the robot's speed capped
#: (S13.5). The standard's other baseline, SSM, plans with the ``none`` NLP and is a monitor
#: in the controller.
SAFETY_KINDS = ("ca", "casi", "none", "pfl")
#: ORIGINAL 6.2, 6.4: the original's tolerance band of its equality rows (dynamics, rest).
ORIGINAL_EQUALITY_BAND = 1e-6
PlanStatus = Literal["feasible", "shifted", "stop"]

#: Dimension of positions, velocities and controls (2-D benchmark).
DIM = 2
#: Numbers describing one ellipsoid in the parameter vector: centre (2) and shape (2 x 2).
_ELLIPSOID_SIZE = DIM + DIM * DIM
#: Rows of the workspace constraint (paper (b)) and of the SI / surrogate constraints (S5).
_N_BOX_ROWS = 2 * DIM
#: Name of the IPOPT solver function (interpreted or compiled).
_SOLVER_NAME = "safe_mpc"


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
    safety : {"ca", "casi", "none", "pfl"}
        Collision avoidance only, or collision avoidance OR safe impact (S1.4); ``none``: the
        unconstrained baseline, the same MPC without any human constraint (no CA, SI or
        workspace rows), so its solution is the human-free plan of S6.1; its ellipsoids are
        still evaluated at the solution and recorded. ``pfl``: ``none`` with the robot's speed
        capped, ``||vR^t|| <= speed_cap`` for t = 1..T (ISO/TS 15066 PFL, S13.5).
    safety_params : SafetyParams
        ``Omega_max`` (used by CASI only), masses, surrogate slopes (S5).
    robot : RobotParams
    reachability : ReachabilityParams
    solver : SolverOptions
    gp_max_points : int
        Size of the GP's padded parameter buffers (S3).
    surrogate_form : {"rescaled", "original"}
        The form in which the CASI surrogate reaches IPOPT: the equivalent, rescaled
        :func:`surrogate_nlp_rows` (default) or the SPEC's own ``C_SI - max(theta1 C_CA,
        theta2 C_CA)``, as the original passes it (ORIGINAL 6.4; ``fidelity.surrogate``).
        Feasibility is judged on the SPEC's form either way.
    speed_cap : float or None
        PFL's cap on the robot's speed in m/s (``safety: pfl`` only, and > 0 there; S13.5).
    nlp_form : {"reduced", "original"}
        ``reduced``: 8 scaled controls, the dynamics eliminated (module docstring);
        ``original``: the original's NLP (ORIGINAL 6.1-6.5; ``fidelity.nlp_formulation``) with
        positions, velocities and controls as 24 free variables, the dynamics as equality rows
        within +-1e-6, every bound as a constraint row and the E^1 workspace rows included;
        feasibility is then the original's own check, every row within its bounds +-tol.
    """

    safety: SafetyKind
    safety_params: SafetyParams
    robot: RobotParams = field(default_factory=RobotParams)
    reachability: ReachabilityParams = field(default_factory=ReachabilityParams)
    solver: SolverOptions = field(default_factory=SolverOptions)
    gp_max_points: int = 100
    surrogate_form: str = "rescaled"
    nlp_form: str = "reduced"
    speed_cap: float | None = None

    def __post_init__(self) -> None:
        if self.safety not in SAFETY_KINDS:
            raise ValueError(f"safety must be one of {SAFETY_KINDS}, got {self.safety!r}")
        if (self.safety == "pfl") != (self.speed_cap is not None):
            raise ValueError("speed_cap is set exactly for safety 'pfl'")
        if self.speed_cap is not None and not self.speed_cap > 0.0:
            raise ValueError(f"speed_cap must be > 0, got {self.speed_cap}")
        if self.nlp_form not in NLP_FORMS:
            raise ValueError(f"nlp_form must be one of {NLP_FORMS}, got {self.nlp_form!r}")
        if self.surrogate_form not in SURROGATE_FORMS:
            raise ValueError(
                f"surrogate_form must be one of {SURROGATE_FORMS}, got {self.surrogate_form!r}"
            )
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
    objective : float
        ``J`` of S6.1 at the returned plan.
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
    objective: float = float("nan")
    compiled: bool = False
    """The NLP of this solve was evaluated from the compiled library (speed only: compiled and
    interpreted solves are bit-identical, their PlanTime is not)."""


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


def surrogate_nlp_rows(si_values: Any, ca_value: Any, theta1: float, theta2: float) -> Any:
    """The CASI surrogate (S5, paper Eq. 4) in the equivalent form IPOPT is given.

    ``C_SI <= max(theta1 C_CA, theta2 C_CA)`` holds iff
    ``min(C_SI / theta1, C_SI / theta2) - C_CA <= 0`` (``0 < theta1 <= theta2``):

    * ``C_SI >= 0``: the S5 form needs ``C_CA >= 0`` and ``C_SI <= theta2 C_CA``, i.e.
      ``C_CA >= C_SI / theta2``, which is the min (``C_SI / theta2 <= C_SI / theta1``) and
      itself implies ``C_CA >= 0``;
    * ``C_SI < 0``: the S5 form holds for every ``C_CA >= 0`` and, for ``C_CA < 0``, iff
      ``C_SI <= theta1 C_CA``, i.e. ``C_CA >= C_SI / theta1``; the min is ``C_SI / theta1 < 0``.

    With a zero slope the quotient is undefined, and the S5 form is returned unchanged.

    Parameters
    ----------
    si_values : casadi expression, (4, 1)
        ``C_SI_i`` (:func:`pipeline.method.safety.si_constraints`).
    ca_value : casadi expression, scalar
        ``C_CA`` (:func:`pipeline.method.safety.ca_constraint`).
    theta1, theta2 : float
        Surrogate slopes (S5).

    Returns
    -------
    casadi expression, (4, 1)
        Values whose ``<= 0`` sub-level set equals that of the S5 surrogate.
    """
    if theta1 <= 0.0 or theta2 <= 0.0 or theta1 > theta2:
        return surrogate_constraints(si_values, ca_value, theta1, theta2)
    return ca.fmin(si_values / theta1, si_values / theta2) - ca_value


#: ``rows(C_SI, C_CA, theta1, theta2)``: the CASI surrogate's rows in one of its forms.
SurrogateRows = Callable[[Any, Any, float, float], Any]

#: The forms in which the CASI surrogate may reach IPOPT, by the name
#: ``PlannerSpec.surrogate_form`` (and ``fidelity.surrogate``) gives them: first the default,
#: the equivalent :func:`surrogate_nlp_rows`, then the original's, S5's own form.
SURROGATE_ROWS: dict[str, SurrogateRows] = {
    "rescaled": surrogate_nlp_rows,
    "original": surrogate_constraints,
}

#: The allowed values of ``PlannerSpec.surrogate_form`` (declared once, by :data:`SURROGATE_ROWS`).
SURROGATE_FORMS = tuple(SURROGATE_ROWS)


# ------------------------------------------------------------------ the robot's rows


def _reduced_robot_rows(
    robot: RobotParams, positions: list[Any], velocities: list[Any]
) -> list[_Constraint]:
    """Bounds of ``pR^t`` and ``vR^t`` and the terminal rest (S6.1), the dynamics eliminated."""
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


def _original_bound_rows(
    robot: RobotParams, positions: list[Any], velocities: list[Any], controls: list[Any]
) -> list[_Constraint]:
    """The original's bound rows, in its order (ORIGINAL 6.4): ``u``, ``pR``, then ``vR`` with
    ``vR^T`` within the equality band (terminal rest)."""
    lo, hi = robot.position_bounds
    ub, vb, band = robot.control_bound, robot.velocity_bound, ORIGINAL_EQUALITY_BAND
    horizon = robot.horizon
    rows: list[_Constraint] = []
    for name, values, lower, upper in (
        ("control", controls, -ub, ub),
        ("position", positions, lo, hi),
    ):
        rows += [
            _Constraint(f"{name}[t={t + 1},{'xy'[a]}]", values[t][a], lower, upper)
            for t in range(horizon)
            for a in range(DIM)
        ]
    for t in range(horizon):
        bound = band if t == horizon - 1 else vb
        name = "terminal_rest" if t == horizon - 1 else "velocity"
        for a in range(DIM):
            rows.append(
                _Constraint(f"{name}[t={t + 1},{'xy'[a]}]", velocities[t][a], -bound, bound)
            )
    return rows


def _original_dynamics_rows(
    robot: RobotParams,
    p_r0: Any,
    v_r0: Any,
    positions: list[Any],
    velocities: list[Any],
    controls: list[Any],
) -> list[_Constraint]:
    """The dynamics of S6.2 as the original's equality rows within the band (ORIGINAL 6.4):
    every position row, then every velocity row."""
    band = ORIGINAL_EQUALITY_BAND
    previous_p, previous_v = p_r0, v_r0
    position_rows, velocity_rows = [], []
    for t in range(robot.horizon):
        p_next = previous_p + robot.dt * velocities[t]
        v_next = previous_v + robot.dt * controls[t] / robot.mass
        for a in range(DIM):
            position_rows.append(
                _Constraint(
                    f"dynamics_position[t={t + 1},{'xy'[a]}]",
                    positions[t][a] - p_next[a],
                    -band,
                    band,
                )
            )
            velocity_rows.append(
                _Constraint(
                    f"dynamics_velocity[t={t + 1},{'xy'[a]}]",
                    velocities[t][a] - v_next[a],
                    -band,
                    band,
                )
            )
        previous_p, previous_v = positions[t], velocities[t]
    return position_rows + velocity_rows


def _objective(robot: RobotParams, control: Any, positions: list[Any], goal: Any) -> Any:
    """``J = w_u sum_t ||u^t||^2 + w_T ||pR^T - pR*||^2`` (S6.1)."""
    return robot.control_weight * ca.sumsqr(control) + robot.terminal_weight * ca.sumsqr(
        positions[-1] - goal
    )


# ------------------------------------------------------------------ the NLP's formulations


@dataclass(frozen=True)
class _Symbols:
    """The NLP's symbols (S6.1): the scaled controls and every parameter."""

    scaled: Any
    """``w = u / u_max`` (``T * 2``): the reduced NLP's and the human-free QP's variables."""
    robot_position: Any
    """``pR^0``."""
    robot_velocity: Any
    """``vR^0``."""
    goal: Any
    """``pR*``."""
    first: Any
    """``E_p^1``, ``E_v^1`` (S4 step 1), computed numerically before the solve."""
    gp: Any
    """The GP posterior (:meth:`pipeline.method.gp_casadi.CasadiGP.pack`)."""
    parameters: Any
    """All of them, the NLP's parameter vector ``[pR0; vR0; goal; E1; gp]``."""


@dataclass(frozen=True)
class _Trajectory:
    """The robot's plan over the horizon as expressions of an NLP's decision vector."""

    decision: Any
    """The decision vector ``x`` the expressions depend on."""
    control: Any
    """``u^1..u^T`` as one vector (the objective's)."""
    controls: list[Any]
    """``u^1..u^T``, 2-vectors."""
    positions: list[Any]
    """``pR^1..pR^T``."""
    velocities: list[Any]
    """``vR^1..vR^T``."""


def _reduced_trajectory(symbols: _Symbols, robot: RobotParams) -> _Trajectory:
    """The plan in the scaled controls, positions and velocities from the dynamics (S6.2)."""
    u = symbols.scaled * robot.control_bound
    controls = [u[DIM * t : DIM * (t + 1)] for t in range(robot.horizon)]
    positions, velocities = rollout(
        symbols.robot_position, symbols.robot_velocity, controls, robot.dt
    )
    return _Trajectory(symbols.scaled, u, controls, positions, velocities)


class NlpFormulation(Protocol):
    """How the MPC of S6.1 is posed to IPOPT (``PlannerSpec.nlp_form``; one object per form).

    Everything the two formulations do differently is here: the decision variables, the
    robot's rows, the variable bounds, the initial point and how a solution is read back.
    """

    name: str
    """The form's name (``PlannerSpec.nlp_form``, ``fidelity.nlp_formulation``)."""
    keeps_first_workspace: bool
    """The ``workspace[t=1,..]`` rows (constant in ``x``) are rows of the NLP too."""
    variable_bound: float
    """Every decision variable lies in ``[-b, b]``."""

    def trajectory(
        self, symbols: _Symbols, reduced: _Trajectory, robot: RobotParams
    ) -> _Trajectory:
        """The plan as expressions of this form's decision vector (``reduced``: in ``w``)."""
        ...

    def robot_rows(
        self, symbols: _Symbols, trajectory: _Trajectory, robot: RobotParams
    ) -> tuple[list[_Constraint], list[_Constraint]]:
        """The robot's named rows (feasibility, S6.1) and the robot's rows IPOPT sees."""
        ...

    def initial_point(
        self,
        controls: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot: RobotParams,
    ) -> np.ndarray:
        """IPOPT's initial point from the guessed controls ``(T, 2)`` (S6.1)."""
        ...

    def plan(
        self,
        x: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot: RobotParams,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plan at a solution ``x``: controls, velocities and positions, each ``(T, 2)``."""
        ...

    def control_bound_excess(self, x: np.ndarray, robot: RobotParams) -> np.ndarray:
        """By how much each control of ``x`` exceeds its bound when that is no NLP row (S6.1)."""
        ...


class ReducedFormulation:
    """``nlp_form: reduced`` (module docstring): the 8 scaled controls ``w = u / u_max in
    [-1, 1]``, the dynamics eliminated, the ``E^1`` workspace rows checked outside the NLP."""

    name = "reduced"
    keeps_first_workspace = False
    variable_bound = 1.0

    def trajectory(
        self, symbols: _Symbols, reduced: _Trajectory, robot: RobotParams
    ) -> _Trajectory:
        """The reduced plan itself."""
        return reduced

    def robot_rows(
        self, symbols: _Symbols, trajectory: _Trajectory, robot: RobotParams
    ) -> tuple[list[_Constraint], list[_Constraint]]:
        """The same rows for both: bounds of ``pR^t``, ``vR^t`` and the terminal rest."""
        rows = _reduced_robot_rows(robot, trajectory.positions, trajectory.velocities)
        return rows, rows

    def initial_point(
        self,
        controls: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot: RobotParams,
    ) -> np.ndarray:
        """The scaled controls."""
        return controls.ravel() / robot.control_bound

    def plan(
        self,
        x: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot: RobotParams,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The controls, and the states they lead to (S6.2)."""
        control = (x * robot.control_bound).reshape(robot.horizon, DIM)
        rolled = rollout(robot_position, robot_velocity, list(control), robot.dt)
        return control, np.array(rolled[1]), np.array(rolled[0])

    def control_bound_excess(self, x: np.ndarray, robot: RobotParams) -> np.ndarray:
        """``|u| <= u_max`` is the variable bound ``|w| <= 1``: checked on ``u = w u_max``."""
        bound = robot.control_bound
        control = x * bound
        return np.asarray(np.maximum(-bound - control, control - bound))


class OriginalFormulation:
    """``nlp_form: original`` (ORIGINAL 6.1-6.5): positions, velocities and controls as 24 free
    variables, each ``(T, 2)`` stored column by column, the dynamics as equality rows within
    +-1e-6, every bound as a row and the ``E^1`` workspace rows included."""

    name = "original"
    keeps_first_workspace = True
    variable_bound = np.inf

    def trajectory(
        self, symbols: _Symbols, reduced: _Trajectory, robot: RobotParams
    ) -> _Trajectory:
        """ORIGINAL 6.1: ``x = [pR; vR; u]``."""
        n_u, horizon = DIM * robot.horizon, robot.horizon
        decision = ca.MX.sym("x", 3 * n_u)
        positions, velocities, controls = (
            _original_columns(decision[k * n_u : (k + 1) * n_u], horizon) for k in range(3)
        )
        return _Trajectory(decision, ca.vertcat(*controls), controls, positions, velocities)

    def robot_rows(
        self, symbols: _Symbols, trajectory: _Trajectory, robot: RobotParams
    ) -> tuple[list[_Constraint], list[_Constraint]]:
        """The original's rows, judged as IPOPT sees them (ORIGINAL 6.4)."""
        positions, velocities, controls = (
            trajectory.positions,
            trajectory.velocities,
            trajectory.controls,
        )
        p_r0, v_r0 = symbols.robot_position, symbols.robot_velocity
        rows = _original_bound_rows(robot, positions, velocities, controls)
        rows += _original_dynamics_rows(robot, p_r0, v_r0, positions, velocities, controls)
        return rows, rows

    def initial_point(
        self,
        controls: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot: RobotParams,
    ) -> np.ndarray:
        """ORIGINAL 6.5: the guess's positions, velocities and controls."""
        positions, velocities = rollout(robot_position, robot_velocity, list(controls), robot.dt)
        return np.concatenate(
            [_original_layout(np.array(m)) for m in (positions, velocities, controls)]
        )

    def plan(
        self,
        x: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot: RobotParams,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The solution's own positions, velocities and controls (ORIGINAL 6.1)."""
        n_u = DIM * robot.horizon
        positions, velocities, control = (
            x[k * n_u : (k + 1) * n_u].reshape(DIM, robot.horizon).T for k in range(3)
        )
        return control, np.array(velocities), np.array(positions)

    def control_bound_excess(self, x: np.ndarray, robot: RobotParams) -> np.ndarray:
        """None: the control bounds are rows of the NLP, judged with the others."""
        return np.zeros(0)


#: The NLP's formulations, by the name ``PlannerSpec.nlp_form`` (and
#: ``fidelity.nlp_formulation``) gives them: first the default, then the original's.
NLP_FORMULATIONS: dict[str, NlpFormulation] = {
    "reduced": ReducedFormulation(),
    "original": OriginalFormulation(),
}

#: The allowed values of ``PlannerSpec.nlp_form`` (declared once, by :data:`NLP_FORMULATIONS`).
NLP_FORMS = tuple(NLP_FORMULATIONS)


# ------------------------------------------------------------------ the planner


class Planner:
    """A built MPC solver for one :class:`PlannerSpec`; reuse it for every step and trial.

    Parameters
    ----------
    spec : PlannerSpec
    codegen : CodegenOptions, optional
        Evaluate the NLP from a compiled library (:mod:`pipeline.method.codegen`); default:
        interpret.

    Notes
    -----
    Building takes a fraction of a second; :attr:`build_time` records it. Constraint names
    follow ``kind[t=..,i=..]`` so a violated constraint is reported by name (S6.1). The NLP
    given to IPOPT is the equivalent reformulation described in the module docstring;
    :attr:`constraint_names` name the constraints of S5, S6.1, on which feasibility is judged.

    The build is split as do-mpc splits ``prepare_nlp()`` / ``create_nlp()``: the symbols
    (:meth:`_symbols`), the plan in the formulation's variables (:attr:`formulation`), the
    ellipsoids of S4 (:meth:`_ellipsoids`), the constraints by kind (:meth:`_constraints`), the
    objective (:func:`_objective`), the NLP and its solver (:meth:`_create_solver`), the
    planner's own functions (:meth:`_create_functions`), the human-free QP
    (:meth:`_create_human_free_qp`) and the compiled library (:meth:`_hook_up_library`).
    """

    def __init__(self, spec: PlannerSpec, codegen: CodegenOptions | None = None) -> None:
        started = time.perf_counter()
        self.spec = spec
        self.gp = CasadiGP(spec.gp_max_points)
        self.formulation = NLP_FORMULATIONS[spec.nlp_form]
        """How the NLP is posed (``spec.nlp_form``), chosen here once."""
        symbols = self._symbols()
        # The human-free QP (initial guess) is always posed in the reduced variables.
        reduced = _reduced_trajectory(symbols, spec.robot)
        trajectory = self.formulation.trajectory(symbols, reduced, spec.robot)
        ellipsoids = self._ellipsoids(symbols, trajectory.positions)
        named, nlp_rows = self._constraints(symbols, trajectory, *ellipsoids)
        objective = _objective(spec.robot, trajectory.control, trajectory.positions, symbols.goal)
        self._create_solver(symbols, trajectory.decision, objective, nlp_rows)
        self._create_functions(symbols, trajectory.decision, objective, named, ellipsoids)
        self._create_human_free_qp(symbols, reduced)
        self._hook_up_library(codegen)
        self.build_time = time.perf_counter() - started

    # ------------------------------------------------------------------ building the NLP

    def _symbols(self) -> _Symbols:
        """The scaled controls and the parameters (module docstring)."""
        scaled = ca.MX.sym("w", DIM * self.spec.robot.horizon)
        p_r0 = ca.MX.sym("pR0", DIM)
        v_r0 = ca.MX.sym("vR0", DIM)
        goal = ca.MX.sym("goal", DIM)
        first = ca.MX.sym("E1", 2 * _ELLIPSOID_SIZE)  # E_p^1, E_v^1 (S4 step 1), numeric
        gp_parameters = ca.MX.sym("gp", self.gp.n_parameters)
        parameters = ca.vertcat(p_r0, v_r0, goal, first, gp_parameters)
        return _Symbols(scaled, p_r0, v_r0, goal, first, gp_parameters, parameters)

    def _ellipsoids(
        self, symbols: _Symbols, positions: list[Any]
    ) -> tuple[list[EllipsoidExpr], list[EllipsoidExpr]]:
        """``E_p^1..E_p^T``, ``E_v^1..E_v^T``: ``E^1`` from the parameters, then each step
        linearised at ``zbar = (c_p^t, pR^t)`` (S4)."""
        position_ellipsoids = [_unpack_ellipsoid(symbols.first[:_ELLIPSOID_SIZE])]
        velocity_ellipsoids = [_unpack_ellipsoid(symbols.first[_ELLIPSOID_SIZE:])]
        step = self._propagation_function()
        predictive = self.spec.reachability.uncertainty == "predictive"
        for t in range(1, self.spec.robot.horizon):
            previous = position_ellipsoids[-1]
            prediction = self.gp.predict(
                symbols.gp, ca.vertcat(previous.centre, positions[t - 1]), predictive=predictive
            )
            c_p, q_p, c_v, q_v = step(
                previous.centre,
                previous.shape,
                prediction.mean,
                prediction.std,
                prediction.mean_jacobian_position,
            )
            position_ellipsoids.append(EllipsoidExpr(c_p, q_p))
            velocity_ellipsoids.append(EllipsoidExpr(c_v, q_v))
        return position_ellipsoids, velocity_ellipsoids

    def _constraints(
        self,
        symbols: _Symbols,
        trajectory: _Trajectory,
        position_ellipsoids: list[EllipsoidExpr],
        velocity_ellipsoids: list[EllipsoidExpr],
    ) -> tuple[list[_Constraint], list[_Constraint]]:
        """The named rows (S5, S6.1: feasibility) and the rows IPOPT sees, with their bounds.

        Both are the robot's rows (:attr:`formulation`) followed by the human's
        (:meth:`_human_constraints`).
        """
        human = {
            form: self._human_constraints(
                trajectory, position_ellipsoids, velocity_ellipsoids, nlp_form=form
            )
            for form in (False, True)
        }
        robot_named, robot_nlp = self.formulation.robot_rows(symbols, trajectory, self.spec.robot)
        named = robot_named + human[False]
        nlp_rows = robot_nlp + human[True]
        self.constraint_names = tuple(c.name for c in named)
        self._lbg = np.array([c.lower for c in named], dtype=float)
        self._ubg = np.array([c.upper for c in named], dtype=float)
        self._nlp_lbg = np.array([c.lower for c in nlp_rows], dtype=float)
        self._nlp_ubg = np.array([c.upper for c in nlp_rows], dtype=float)
        n_x = trajectory.decision.numel()
        self._lbx = np.full(n_x, -self.formulation.variable_bound)
        self._ubx = np.full(n_x, self.formulation.variable_bound)
        return named, nlp_rows

    def _create_solver(
        self, symbols: _Symbols, decision: Any, objective: Any, rows: list[_Constraint]
    ) -> None:
        """The NLP ``min_x f(x, p) s.t. g(x, p) in [lbg, ubg]`` and its IPOPT solver."""
        nlp = {
            "x": decision,
            "p": symbols.parameters,
            "f": objective,
            "g": ca.vertcat(*[c.expression for c in rows]),
        }
        options: dict[str, Any] = {
            "print_time": self.spec.solver.print_time,
            "record_time": True,
            # CasADi's multipliers of the parameters, computed after IPOPT has finished: ~1 ms
            # per solve for the GP's thousands of parameters, and never used (speed only: the
            # solve and its statistics are unchanged).
            "calc_lam_p": False,
            "ipopt": dict(self.spec.solver.ipopt),
        }
        self._solver_options = options
        self._solver = ca.nlpsol(_SOLVER_NAME, "ipopt", nlp, options)

    def _create_functions(
        self,
        symbols: _Symbols,
        decision: Any,
        objective: Any,
        named: list[_Constraint],
        ellipsoids: tuple[list[EllipsoidExpr], list[EllipsoidExpr]],
    ) -> None:
        """The planner's own functions of ``(x, p)``: the named rows, ``J``, the ellipsoids; and
        ``E^1`` of the current state (:meth:`nlp_parameters`)."""
        parameters = symbols.parameters
        self._g_function = ca.Function(
            "constraints", [decision, parameters], [ca.vertcat(*[c.expression for c in named])]
        )
        self._objective_function = ca.Function("objective", [decision, parameters], [objective])
        ellipsoid_outputs = []
        for e in (*ellipsoids[0], *ellipsoids[1]):
            ellipsoid_outputs += [e.centre, e.shape]
        self._ellipsoid_function = ca.Function(
            "ellipsoids", [decision, parameters], ellipsoid_outputs
        )
        self._first_step_function = self._build_first_step()

    def _create_human_free_qp(self, symbols: _Symbols, reduced: _Trajectory) -> None:
        """The human-free problem (S6.1 initial guess): same objective and robot constraints, in
        the scaled controls."""
        robot = self.spec.robot
        free = _reduced_robot_rows(robot, reduced.positions, reduced.velocities)
        qp = {
            "x": symbols.scaled,
            "p": ca.vertcat(symbols.robot_position, symbols.robot_velocity, symbols.goal),
            "f": _objective(
                robot, symbols.scaled * robot.control_bound, reduced.positions, symbols.goal
            ),
            "g": ca.vertcat(*[c.expression for c in free]),
        }
        self._free_bound = np.ones(DIM * robot.horizon)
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

    def _hook_up_library(self, codegen: CodegenOptions | None) -> None:
        """Evaluate the NLP from its compiled library when ``codegen`` asks for it (and it
        exists; its build starts otherwise)."""
        self.compiled = False
        """The NLP is evaluated from the compiled library (:mod:`pipeline.method.codegen`)."""
        self._codegen_enabled = codegen is not None and codegen.enabled
        self._library: FunctionLibrary | None = None
        if codegen is not None and self._codegen_enabled:
            self._library = FunctionLibrary(self.compilable_functions(), codegen)
            self._adopt_compiled()

    # ------------------------------------------------------------------ compiled evaluation

    def interpreted_reason(self) -> str:
        """Why this planner's NLP is interpreted (``""`` when it is compiled)."""
        if self.compiled:
            return ""
        if self._library is None:
            if not self._codegen_enabled:
                return "codegen.mode=off"
            return "its compiled library could not be loaded"
        return self._library.interpreted_reason()

    def compilable_functions(self) -> list[ca.Function]:
        """What a compiled library holds: the NLP, every derivative IPOPT calls, our own."""
        solver = self._solver
        derivatives = [solver.get_function(name) for name in solver.get_function()]
        return [
            solver.oracle(),
            *derivatives,
            self._g_function,
            self._objective_function,
            self._ellipsoid_function,
            self._first_step_function,
        ]

    def _adopt_compiled(self) -> None:
        """Switch to the compiled library if it exists now (starts its build otherwise)."""
        library = self._library
        if library is None or not library.ready():
            return
        try:
            solver = ca.nlpsol(_SOLVER_NAME, "ipopt", str(library.path), self._solver_options)
            compiled = [
                library.external(f.name())
                for f in (
                    self._g_function,
                    self._objective_function,
                    self._ellipsoid_function,
                    self._first_step_function,
                )
            ]
        except RuntimeError as error:  # an unloadable library: stay interpreted
            log.warning("cannot load %s (%s); the NLP stays interpreted", library.path, error)
            self._library = None
            return
        self._solver = solver
        (
            self._g_function,
            self._objective_function,
            self._ellipsoid_function,
            self._first_step_function,
        ) = compiled
        self.compiled = True
        library.release()  # the interpreted functions are no longer referenced: freed

    # ------------------------------------------------------------------ building blocks

    def _propagation_function(self) -> ca.Function:
        """S4 step t -> t+1 as one SX function ``(c, Q, mu, sigma, A) -> (c_p, Q_p, c_v, Q_v)``."""
        centre = ca.SX.sym("c", DIM)
        shape = ca.SX.sym("Q", DIM, DIM)
        mean = ca.SX.sym("mu", DIM)
        std = ca.SX.sym("sigma", DIM)
        jacobian = ca.SX.sym("A", DIM, DIM)
        position, velocity = propagate(
            EllipsoidExpr(centre, shape), mean, std, jacobian, self.spec.reachability
        )
        return ca.Function(
            "propagate",
            [centre, shape, mean, std, jacobian],
            [position.centre, position.shape, velocity.centre, velocity.shape],
        )

    def _build_first_step(self) -> ca.Function:
        """``(pH0, pR0, gp) -> [c_p^1; vec Q_p^1; c_v^1; vec Q_v^1]`` (S4 step 1), for numbers."""
        p_h0 = ca.MX.sym("pH0", DIM)
        p_r0 = ca.MX.sym("pR0", DIM)
        gp_parameters = ca.MX.sym("gp", self.gp.n_parameters)
        reach = self.spec.reachability
        prediction = self.gp.predict(
            gp_parameters,
            ca.vertcat(p_h0, p_r0),
            predictive=reach.uncertainty == "predictive",
        )
        position, velocity = first_step(p_h0, prediction.mean, prediction.std, reach.beta, reach.dt)
        packed = ca.vertcat(
            position.centre, ca.vec(position.shape), velocity.centre, ca.vec(velocity.shape)
        )
        return ca.Function("first_step", [p_h0, p_r0, gp_parameters], [packed])

    # ------------------------------------------------------------------ the human's rows

    def _human_constraints(
        self,
        trajectory: _Trajectory,
        position_ellipsoids: list[EllipsoidExpr],
        velocity_ellipsoids: list[EllipsoidExpr],
        *,
        nlp_form: bool,
    ) -> list[_Constraint]:
        """Paper (b) and the CA / CASI constraints (none for ``safety: none``); ``nlp_form`` selects
        IPOPT's equivalent rows.

        In the NLP form the ``workspace[t=1,..]`` rows (constant in ``x``) are left out unless the
        formulation keeps them, and the surrogate is in ``spec.surrogate_form``; otherwise every
        row is the method's quantity.
        """
        if self.spec.safety == "none":
            return []  # the unconstrained baseline: no constraint involves the human
        if self.spec.safety == "pfl":
            return self._speed_cap_rows(trajectory)
        skip_first = nlp_form and not self.formulation.keeps_first_workspace
        return self._workspace_rows(position_ellipsoids, skip_first) + self._safety_rows(
            trajectory, position_ellipsoids, velocity_ellipsoids, nlp_form
        )

    def _speed_cap_rows(self, trajectory: _Trajectory) -> list[_Constraint]:
        """PFL (S13.5): ``||vR^t|| <= speed_cap`` for t = 1..T (``pfl_speed[t=..]``).

        Posed as ``(||vR^t||^2 - cap^2) / (2 cap) <= 0``: smooth at rest (the norm is not), and
        equal to ``||vR^t|| - cap`` to first order at the cap, so that the feasibility tolerance
        of S6.1 is one in m/s there.
        """
        cap = self.spec.speed_cap
        assert cap is not None  # PlannerSpec: set for safety "pfl"
        return [
            _Constraint(f"pfl_speed[t={t}]", (ca.sumsqr(v) - cap**2) / (2 * cap), -np.inf, 0.0)
            for t, v in enumerate(trajectory.velocities, start=1)
        ]

    def _workspace_rows(
        self, position_ellipsoids: list[EllipsoidExpr], skip_first: bool
    ) -> list[_Constraint]:
        """Paper (b): ``E_p^t`` inside ``P_H`` (``skip_first``: from ``t = 2``)."""
        lo, hi = self.spec.robot.human_workspace
        out: list[_Constraint] = []
        for t, e_p in enumerate(position_ellipsoids, start=1):
            if skip_first and t == 1:
                continue  # E_p^1 is a parameter: checked numerically, not given to IPOPT
            values = workspace_constraints(e_p, (lo, lo), (hi, hi))
            for i in range(_N_BOX_ROWS):
                out.append(_Constraint(f"workspace[t={t},i={i + 1}]", values[i], -np.inf, 0.0))
        return out

    def _safety_rows(
        self,
        trajectory: _Trajectory,
        position_ellipsoids: list[EllipsoidExpr],
        velocity_ellipsoids: list[EllipsoidExpr],
        nlp_form: bool,
    ) -> list[_Constraint]:
        """``ca[t=..]`` (S1.4, S6.1) or the CASI surrogate's ``si[t=..,i=..]`` (S5), in S5's own
        form or, for IPOPT (``nlp_form``), in the form :data:`SURROGATE_ROWS` names."""
        spec = self.spec
        safety = spec.safety_params
        surrogate = SURROGATE_ROWS[spec.surrogate_form] if nlp_form else surrogate_constraints
        out: list[_Constraint] = []
        for t, (p, v, e_p, e_v) in enumerate(
            zip(
                trajectory.positions,
                trajectory.velocities,
                position_ellipsoids,
                velocity_ellipsoids,
                strict=True,
            ),
            start=1,
        ):
            c_ca = ca_constraint(p, e_p, safety.ca_shape_jitter)
            if spec.safety == "ca":
                out.append(_Constraint(f"ca[t={t}]", c_ca, safety.ca_margin, np.inf))
                continue
            rows = surrogate(si_constraints(v, e_v, safety.rho), c_ca, safety.theta1, safety.theta2)
            for i in range(_N_BOX_ROWS):
                out.append(_Constraint(f"si[t={t},i={i + 1}]", rows[i], -np.inf, 0.0))
        return out

    # ------------------------------------------------------------------ solving

    def human_free_plan(self, robot_position: np.ndarray, robot_velocity: np.ndarray) -> np.ndarray:
        """Controls ``(T * 2,)`` of the problem without any human constraint (S6.1 initial guess).

        Falls back to the straight line to the goal (constant velocity over the horizon) if the
        QP solver fails.
        """
        robot = self.spec.robot
        p = np.concatenate([robot_position, robot_velocity, robot.goal])
        solution = self._qp(
            x0=np.zeros(DIM * robot.horizon),
            p=p,
            lbx=-self._free_bound,
            ubx=self._free_bound,
            lbg=self._free_lbg,
            ubg=self._free_ubg,
        )
        if self._qp.stats().get("success", False):
            return np.asarray(solution["x"], dtype=float).ravel() * robot.control_bound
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

    def nlp_parameters(
        self,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        human_position: np.ndarray,
        gp_parameters: np.ndarray | ca.DM,
    ) -> ca.DM:
        """NLP parameters: ``pR^0, vR^0, pR*``, the numeric ``E^1`` (S4) and the GP (S3)."""
        gp = gp_parameters if isinstance(gp_parameters, ca.DM) else ca.DM(gp_parameters)
        first = self._first_step_function(
            np.asarray(human_position, dtype=float), np.asarray(robot_position, dtype=float), gp
        )
        return ca.vertcat(
            ca.DM(np.asarray(robot_position, dtype=float)),
            ca.DM(np.asarray(robot_velocity, dtype=float)),
            ca.DM(np.asarray(self.spec.robot.goal, dtype=float)),
            first,
            gp,
        )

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
            :meth:`pipeline.method.gp_casadi.CasadiGP.pack` of the current posterior.
        initial_guess : numpy.ndarray, optional
            Controls ``(T * 2,)``; default: the human-free plan (S6.1).

        Returns
        -------
        PlanResult
        """
        if self._library is not None and not self.compiled:
            self._adopt_compiled()  # a stat() until the background build has finished
        robot = self.spec.robot
        p_r = np.asarray(robot_position, dtype=float)
        v_r = np.asarray(robot_velocity, dtype=float)
        parameters = self.nlp_parameters(p_r, v_r, human_position, gp_parameters)
        guess = self.human_free_plan(p_r, v_r) if initial_guess is None else initial_guess
        guess_controls = np.asarray(guess, dtype=float).reshape(robot.horizon, DIM)
        solution = self._solver(
            x0=self.formulation.initial_point(guess_controls, p_r, v_r, robot),
            p=parameters,
            lbx=self._lbx,
            ubx=self._ubx,
            lbg=self._nlp_lbg,
            ubg=self._nlp_ubg,
        )
        x = np.asarray(solution["x"], dtype=float).ravel()
        return self._result(x, parameters, self._solver.stats(), p_r, v_r)

    def _result(
        self,
        x: np.ndarray,
        parameters: ca.DM,
        stats: dict[str, Any],
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
    ) -> PlanResult:
        """The :class:`PlanResult` of the solution ``x`` with IPOPT's statistics ``stats``."""
        horizon = self.spec.robot.horizon
        violated, max_violation = self._violations(x, parameters)
        control, velocities, positions = self.formulation.plan(
            x, robot_position, robot_velocity, self.spec.robot
        )
        ellipsoids = self._ellipsoids_at(x, parameters)
        return PlanResult(
            feasible=not violated,
            solver_status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            plan_time=float(stats.get("t_wall_total", np.nan)),
            control=control,
            robot_velocity=np.array(velocities),
            robot_position=np.array(positions),
            position_ellipsoids=ellipsoids[:horizon],
            velocity_ellipsoids=ellipsoids[horizon:],
            violated=violated,
            max_violation=max_violation,
            objective=float(self._objective_function(x, parameters)),
            compiled=self.compiled,
        )

    def _ellipsoids_at(self, x: np.ndarray, parameters: ca.DM) -> tuple[Ellipsoid, ...]:
        """``E_p^1..E_p^T, E_v^1..E_v^T`` at ``x``, numbers."""
        values = [np.asarray(v, dtype=float) for v in self._ellipsoid_function(x, parameters)]
        return tuple(
            Ellipsoid(centre=values[2 * k].ravel(), shape=values[2 * k + 1])
            for k in range(len(values) // 2)
        )

    def violations_at(
        self,
        x: np.ndarray,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        human_position: np.ndarray,
        gp_parameters: np.ndarray,
    ) -> tuple[tuple[str, ...], float]:
        """The constraints violated at a decision vector ``x`` of this planner's NLP form, and
        the largest violation (the feasibility judgement of :meth:`solve`, S6.1)."""
        parameters = self.nlp_parameters(
            np.asarray(robot_position, float),
            np.asarray(robot_velocity, float),
            human_position,
            gp_parameters,
        )
        return self._violations(np.asarray(x, dtype=float), parameters)

    def _violations(self, x: np.ndarray, parameters: ca.DM) -> tuple[tuple[str, ...], float]:
        """Re-evaluate every named constraint (S6.1) at ``x``; the names of those off by > tol.

        The control bounds that are no rows (:meth:`NlpFormulation.control_bound_excess`) are
        checked too."""
        tol = self.spec.solver.feasibility_tol
        g = np.asarray(self._g_function(x, parameters), dtype=float).ravel()
        excess = np.maximum(self._lbg - g, g - self._ubg)
        excess = np.where(np.isnan(g), np.inf, excess)
        names = [n for n, e in zip(self.constraint_names, excess, strict=True) if e > tol]
        bound_excess = self.formulation.control_bound_excess(x, self.spec.robot)
        for t, e in enumerate(bound_excess):
            if e > tol:
                names.append(f"control[t={t // DIM + 1},{'xy'[t % DIM]}]")
        worst = float(max(np.max(excess, initial=0.0), np.max(bound_excess, initial=0.0)))
        return tuple(names), max(worst, 0.0)


def _original_columns(block: Any, horizon: int) -> list[Any]:
    """A ``(T, 2)`` matrix stored column by column (the original's layout) -> T 2-vectors."""
    return [ca.vertcat(block[t], block[horizon + t]) for t in range(horizon)]


def _original_layout(matrix: np.ndarray) -> np.ndarray:
    """``(T, 2)`` numbers -> the original's column-by-column layout."""
    return np.asarray(matrix, dtype=float).T.ravel()


def _unpack_ellipsoid(values: Any) -> EllipsoidExpr:
    """``[c (2); vec Q (4)]`` (column-major, as :func:`casadi.vec`) -> :class:`EllipsoidExpr`."""
    return EllipsoidExpr(values[:DIM], ca.reshape(values[DIM:_ELLIPSOID_SIZE], DIM, DIM))


class RecedingHorizon:
    """The receding-horizon fallback of S6.2 (paper Alg. 1).

    Holds the stored plan, ``(T, 2)`` controls, initially all safety stop (``u = 0``; the robot
    is at rest at the start of a trial).

    Parameters
    ----------
    horizon : int
        ``T`` (S4, S6.1).
    execute_infeasible : bool
        ORIGINAL 6.6, 11.1 item 1 (``fidelity.infeasible_fallback: infeasible_control``): when
        no stored control is left, execute the first control of the infeasible solution instead
        of the safety stop. The stored plan is still the safety stop, as in the original.
    """

    def __init__(self, horizon: int, execute_infeasible: bool = False) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.execute_infeasible = execute_infeasible
        self._plan = np.zeros((horizon, DIM))
        # How many entries of the stored plan still come from a feasible solution.
        self._remaining = 0

    @property
    def plan(self) -> np.ndarray:
        """The stored plan's controls ``(T, 2)`` after the last :meth:`step` (a copy)."""
        return self._plan.copy()

    def shifted(self) -> np.ndarray:
        """The stored plan shifted by one step, the safety stop ``u = 0`` appended (S6.2): what
        an infeasible solve leaves stored, and the warm start of the next solve (S6.1)."""
        return np.vstack([self._plan[1:], np.zeros((1, DIM))])

    def replace(self, controls: np.ndarray) -> np.ndarray:
        """Store ``controls`` ``(T, 2)`` instead of this step's plan and return the first.

        SSM's protective stop (S13.5) overrides the plan :meth:`step` stored: the stored plan is
        then the braking that was executed, so that a later infeasible solve shifts it (and
        keeps braking) rather than a plan made for a faster robot.
        """
        self._plan = np.array(controls, dtype=float).reshape(self._plan.shape)
        self._remaining = self._plan.shape[0]
        return self._plan[0].copy()

    def step(self, result: PlanResult) -> tuple[np.ndarray, PlanStatus]:
        """Store or shift the plan for one step and return the control to execute (S6.2).

        Parameters
        ----------
        result : PlanResult
            This step's solve.

        Returns
        -------
        executed_control : numpy.ndarray, shape (2,)
            The first control of the stored plan (with ``execute_infeasible`` and status
            ``"stop"``: the infeasible solution's first control).
        plan_status : {"feasible", "shifted", "stop"}
            ``"feasible"``: the new plan was stored; ``"shifted"``: the control is a remaining
            entry of an earlier feasible plan; ``"stop"``: the stored plan is all safety stop.
        """
        status: PlanStatus
        if result.feasible:
            self._plan = np.array(result.control, dtype=float).reshape(self._plan.shape)
            self._remaining = self._plan.shape[0]
            status = "feasible"
        else:
            self._plan = self.shifted()
            self._remaining = max(self._remaining - 1, 0)
            status = "shifted" if self._remaining > 0 else "stop"
            if status == "stop" and self.execute_infeasible:
                return np.array(result.control[0], dtype=float), status
        return self._plan[0].copy(), status
