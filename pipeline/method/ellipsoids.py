"""Ellipsoidal reachability of the human's future positions and velocities (S4).

An ellipsoid is ``E(c, Q) = {x : (x - c)^T Q^-1 (x - c) <= 1}`` in 2-D (paper Sec. IV-B,
App. C-A). Every function here is written once, in CasADi operations, and is evaluated two ways:

* on CasADi symbols (``SX`` or ``MX``): the planner (S6) builds its NLP from the expressions;
* on numbers (numpy arrays, floats or ``casadi.DM``): the inputs are converted to ``DM`` and the
  very same operations are carried out numerically. Numeric results therefore come back as
  ``casadi.DM``; :meth:`EllipsoidExpr.numeric` and :func:`to_numpy` turn them into numpy.

There is no second (numpy) implementation that could drift apart from the symbolic one.

Two numerical guards keep the expressions finite and differentiable everywhere (IPOPT with an
exact Hessian differentiates them twice); both only ever make an ellipsoid *larger*, so they keep
the outer approximation sound:

* :data:`TRACE_GUARD` in the Minkowski-sum weight ``p`` (division by a zero trace);
* :data:`EIGEN_SMOOTHING` in the closed-form ``lambda_max`` (``sqrt`` at 0 has an infinite
  derivative when the two eigenvalues coincide, e.g. an isotropic shape).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca
import numpy as np

#: A CasADi matrix: ``casadi.SX``, ``casadi.MX`` or ``casadi.DM``. CasADi ships no type stubs, so
#: the alias is ``Any``; shapes are given in each docstring (vectors are columns, ``(2, 1)``).
Expr = Any

#: Anything accepted where a 2-vector or a 2x2 matrix is expected: a CasADi matrix, a numpy
#: array, or a nested sequence of floats.
ArrayLike = Any

#: Dimension of the human's position and velocity (2-D benchmark, S1).
DIM = 2

#: Which GP standard deviation the ellipsoids are built from (ReachabilityParams.uncertainty):
#: the latent ``sigma_j`` of S3/S4, or the predictive ``sqrt(sigma_j^2 + n_j)`` with the fitted
#: noise variance ``n_j`` (docs/extensions.md).
UNCERTAINTIES = ("latent", "predictive")

#: Guard added to both traces in the Minkowski weight ``p = sqrt(tr Q1 / tr Q2)`` (units m^2 for
#: position ellipsoids). Any ``p > 0`` gives a valid outer approximation, so the guard costs only
#: tightness: with traces of order 1e-4 or more (a 1 cm ellipsoid) the enlargement of the summed
#: shape is below 1e-4 relative. A zero-shape (point) ellipsoid is summed exactly up to that
#: factor, and two points sum to a point (``p = 1``).
TRACE_GUARD = 1e-12

#: The original's guard in the Minkowski weight, on the second summand's trace only (ORIGINAL 4.1).
ORIGINAL_TRACE_GUARD = 1e-9

#: Smoothing added under the discriminant of the 2x2 eigenvalue formula,
#: ``lambda_max = (tr Q + sqrt((Q11 - Q22)^2 + 4 Q12^2 + EIGEN_SMOOTHING)) / 2`` (units m^4).
#: It overestimates ``lambda_max`` by at most ``sqrt(EIGEN_SMOOTHING) / 2 = 5e-7 m^2`` (so the
#: radius by at most ~2.5e-6 m at r = 0.1 m), always upwards, i.e. conservatively. It also keeps
#: ``r = sqrt(lambda_max) >= sqrt(sqrt(EIGEN_SMOOTHING) / 2) > 0``, so the ``sqrt`` in ``r`` is
#: differentiable too, even for a zero shape.
EIGEN_SMOOTHING = 1e-12


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReachabilityParams:
    """Parameters of the ellipsoidal multi-step prediction (S3, S4).

    Attributes
    ----------
    beta : float
        Confidence scaling of the GP standard deviation, ``beta = 2`` (S3, fixed as in the paper).
    l_mu : tuple of float
        Lipschitz constants ``L_mu`` of the gradients ``grad mu_j`` w.r.t. the human position,
        one per output axis (S4; set by hand, 0.05 each, as in the original).
    l_sigma : tuple of float
        Lipschitz constants ``L_sigma`` of the GP standard deviations ``sigma_j``, one per axis
        (S4; set by hand, 0.05 each).
    dt : float
        Duration of one planning step in s (S4, ``dt = 1``; also the environment step, S2.4).
    horizon : int
        Prediction horizon ``T``: ellipsoids ``E^1 .. E^T`` (S4, T = 4).
    radius : {"exact", "power_iteration"}
        How ``r^2`` of the remainder is computed (:data:`RADII`): :func:`squared_radius` (S4,
        S11.5) or the original's :func:`squared_radius_power_iteration` (ORIGINAL 4.1; set
        through ``fidelity.radius``).
    power_iterations : int
        Iterations of the original's power method (8).
    minkowski_sum : {"guarded", "original"}
        How the S4 step forms its Minkowski sums (:data:`MINKOWSKI_SUMS`): ``guarded``,
        :func:`guarded_sum`, or ``original``, :func:`original_sum`, the original's guard and
        order of summands (ORIGINAL 4.1, 4.3; ``fidelity.minkowski_sum``).
    uncertainty : {"latent", "predictive"}
        The standard deviation every ``sigma_j`` of S4 stands for: ``latent`` (S3, the paper's
        and the default) or ``predictive``, ``sqrt(sigma_j^2 + n_j)`` with the GP's fitted noise
        variance ``n_j``: the noise-aware ellipsoids of docs/extensions.md (the planner
        asks the GP for it, :meth:`pipeline.method.gp_casadi.CasadiGP.predict`).
    """

    beta: float = 2.0
    l_mu: tuple[float, float] = (0.05, 0.05)
    l_sigma: tuple[float, float] = (0.05, 0.05)
    dt: float = 1.0
    horizon: int = 4
    radius: str = "exact"
    power_iterations: int = 8
    minkowski_sum: str = "guarded"
    uncertainty: str = "latent"

    def __post_init__(self) -> None:
        if self.uncertainty not in UNCERTAINTIES:
            raise ValueError(
                f"uncertainty must be one of {UNCERTAINTIES}, got {self.uncertainty!r}"
            )
        if self.minkowski_sum not in MINKOWSKI_FORMS:
            raise ValueError(
                f"minkowski_sum must be one of {MINKOWSKI_FORMS}, got {self.minkowski_sum!r}"
            )
        if self.radius not in RADIUS_METHODS:
            raise ValueError(f"radius must be one of {RADIUS_METHODS}, got {self.radius!r}")
        if self.power_iterations < 1:
            raise ValueError(f"power_iterations must be >= 1, got {self.power_iterations}")
        if self.beta < 0.0:
            raise ValueError(f"beta must be >= 0, got {self.beta}")
        for name in ("l_mu", "l_sigma"):
            value = getattr(self, name)
            if len(value) != DIM or min(value) < 0.0:
                raise ValueError(f"{name} must be {DIM} non-negative numbers, got {value}")
        if self.dt <= 0.0:
            raise ValueError(f"dt must be > 0, got {self.dt}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")

    @property
    def minkowski(self) -> MinkowskiRule:
        """The Minkowski-sum rule :attr:`minkowski_sum` names (:data:`MINKOWSKI_SUMS`)."""
        return MINKOWSKI_SUMS[self.minkowski_sum]

    @property
    def remainder_radius(self) -> RadiusRule:
        """The ``r^2`` rule :attr:`radius` names (:data:`RADII`)."""
        return RADII[self.radius]


# --------------------------------------------------------------------------------------------
# Ellipsoid containers
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Ellipsoid:
    """A numeric ellipsoid ``E(c, Q)`` (S4), as recorded in a trial record.

    Attributes
    ----------
    centre : numpy.ndarray
        Centre ``c``, shape ``(2,)``.
    shape : numpy.ndarray
        Symmetric positive semi-definite shape matrix ``Q``, shape ``(2, 2)``.
    """

    centre: np.ndarray = field(repr=True)
    shape: np.ndarray = field(repr=True)

    def __post_init__(self) -> None:
        centre = np.array(self.centre, dtype=float).reshape(-1)
        shape = np.array(self.shape, dtype=float)
        if centre.shape != (DIM,) or shape.shape != (DIM, DIM):
            raise ValueError(
                f"expected centre ({DIM},) and shape ({DIM}, {DIM}), "
                f"got {centre.shape} and {shape.shape}"
            )
        centre.setflags(write=False)
        shape.setflags(write=False)
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "shape", shape)

    def to_dict(self) -> dict[str, list[Any]]:
        """Plain-JSON form ``{"centre": [2], "shape": [[2], [2]]}`` (design.md, record.json)."""
        return {"centre": self.centre.tolist(), "shape": self.shape.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Ellipsoid:
        """Inverse of :meth:`to_dict`."""
        return cls(centre=np.asarray(data["centre"]), shape=np.asarray(data["shape"]))

    def expr(self) -> EllipsoidExpr:
        """The same ellipsoid as CasADi ``DM`` matrices, the input form of the S4 functions."""
        return EllipsoidExpr(ca.DM(self.centre), ca.DM(self.shape))


@dataclass(frozen=True)
class EllipsoidExpr:
    """An ellipsoid ``E(c, Q)`` whose entries are CasADi matrices (symbols or ``DM`` numbers).

    This is what every S4 function returns. Build it from numbers with :func:`as_ellipsoid`.

    Attributes
    ----------
    centre : Expr
        Centre ``c``, a ``(2, 1)`` column.
    shape : Expr
        Shape matrix ``Q``, ``(2, 2)``.
    """

    centre: Expr
    shape: Expr

    def numeric(self) -> Ellipsoid:
        """Convert a numeric (``DM``) ellipsoid to :class:`Ellipsoid`.

        Raises
        ------
        TypeError
            If the entries are symbolic (evaluate them through a ``casadi.Function`` first).
        """
        return Ellipsoid(centre=to_numpy(self.centre), shape=to_numpy(self.shape))


def to_numpy(value: Expr) -> np.ndarray:
    """Numeric CasADi value (``DM`` or float) -> numpy array; columns become 1-D vectors.

    Raises
    ------
    TypeError
        If ``value`` is a symbolic ``SX``/``MX`` expression.
    """
    if isinstance(value, ca.SX | ca.MX):
        raise TypeError("symbolic expression: evaluate it through a casadi.Function first")
    array = np.array(ca.DM(value).full(), dtype=float)
    return array.reshape(-1) if array.shape[1] == 1 else array


def as_casadi(value: ArrayLike) -> Expr:
    """Return CasADi matrices unchanged and turn numbers into ``casadi.DM``.

    Converting numbers up front makes the numeric path run the same CasADi operations as the
    symbolic one (and stops numpy broadcasting from creating object arrays).
    """
    if isinstance(value, ca.SX | ca.MX | ca.DM):
        return value
    return ca.DM(np.asarray(value, dtype=float))


def as_column(value: ArrayLike) -> Expr:
    """A 2-vector in any accepted form -> ``(2, 1)`` CasADi column."""
    matrix = as_casadi(value)
    if matrix.numel() != DIM:
        raise ValueError(f"expected a {DIM}-vector, got shape {matrix.shape}")
    return ca.reshape(matrix, DIM, 1)


def as_ellipsoid(ellipsoid: Ellipsoid | EllipsoidExpr) -> EllipsoidExpr:
    """Either ellipsoid container -> :class:`EllipsoidExpr` (centre a column)."""
    if isinstance(ellipsoid, Ellipsoid):
        return ellipsoid.expr()
    return EllipsoidExpr(as_column(ellipsoid.centre), as_casadi(ellipsoid.shape))


# --------------------------------------------------------------------------------------------
# Elementary operations (S4)
# --------------------------------------------------------------------------------------------


def box_to_ellipsoid(half_widths: ArrayLike) -> Expr:
    """Shape of the ellipsoid covering a centred box: ``diag(n b^2)``, n = 2 (S4).

    For ``|x_j| <= b_j``: ``sum_j x_j^2 / (n b_j^2) <= sum_j 1/n = 1``; the corners lie on the
    boundary.

    Parameters
    ----------
    half_widths : array_like
        Box half-widths ``b``, 2 entries, non-negative.

    Returns
    -------
    Expr
        ``(2, 2)`` diagonal shape matrix.
    """
    b = as_column(half_widths)
    return ca.diag(DIM * b**2)


def minkowski_sum(
    first: Ellipsoid | EllipsoidExpr,
    second: Ellipsoid | EllipsoidExpr,
    original_guard: bool = False,
) -> EllipsoidExpr:
    """Outer ellipsoid of the Minkowski sum of two ellipsoids (S4).

    Centre ``c1 + c2``, shape ``(1 + 1/p) Q1 + (1 + p) Q2`` with the trace-minimising
    ``p = sqrt(tr Q1 / tr Q2)``. The shape contains the sum for *every* ``p > 0`` (support
    functions: ``sqrt(a) + sqrt(b) <= sqrt((1 + 1/p) a + (1 + p) b)`` by Cauchy-Schwarz), so the
    guard ``p = sqrt((tr Q1 + g) / (tr Q2 + g))``, ``g =`` :data:`TRACE_GUARD`, keeps soundness and
    makes a zero shape (a point) safe.

    Parameters
    ----------
    first, second : Ellipsoid or EllipsoidExpr
        The summands ``E(c1, Q1)`` and ``E(c2, Q2)``.

    original_guard : bool
        ORIGINAL 4.1 (``fidelity.minkowski_sum: original``): the original's
        ``p = sqrt(tr Q1 / (tr Q2 + 1e-9))``, guarded on the second summand only. Its 1e-9 is
        not small against the mean remainder's trace (~1e-7), so the order of the summands and
        the guard change the shapes by ~1e-6 relative.

    Returns
    -------
    EllipsoidExpr
        The outer-approximating ellipsoid.
    """
    e1, e2 = as_ellipsoid(first), as_ellipsoid(second)
    if original_guard:
        p = ca.sqrt(ca.trace(e1.shape) / (ca.trace(e2.shape) + ORIGINAL_TRACE_GUARD))
    else:
        p = ca.sqrt((ca.trace(e1.shape) + TRACE_GUARD) / (ca.trace(e2.shape) + TRACE_GUARD))
    shape = (1 + 1 / p) * e1.shape + (1 + p) * e2.shape
    return EllipsoidExpr(e1.centre + e2.centre, shape)


class MinkowskiRule(Protocol):
    """How the S4 step forms the Minkowski sum of a term and the error added to it."""

    def __call__(self, term: EllipsoidExpr, error: EllipsoidExpr) -> EllipsoidExpr:
        """Outer ellipsoid of ``term (+) error`` (the linear part and the remainder, or the
        mean box and the std box of the remainder)."""
        ...


def guarded_sum(term: EllipsoidExpr, error: EllipsoidExpr) -> EllipsoidExpr:
    """S4: :func:`minkowski_sum` ``term (+) error``, :data:`TRACE_GUARD` on both traces."""
    return minkowski_sum(term, error)


def original_sum(term: EllipsoidExpr, error: EllipsoidExpr) -> EllipsoidExpr:
    """ORIGINAL 4.1, 4.3: the original's order, ``error`` first (the remainder, or ``Q_sigma``),
    and its guard on the second summand's trace only (``fidelity.minkowski_sum: original``)."""
    return minkowski_sum(error, term, original_guard=True)


#: The Minkowski-sum rules, by the name ``ReachabilityParams.minkowski_sum`` (and
#: ``fidelity.minkowski_sum``) gives them: first the default, then the original's.
MINKOWSKI_SUMS: dict[str, MinkowskiRule] = {"guarded": guarded_sum, "original": original_sum}

#: The allowed values of ``ReachabilityParams.minkowski_sum`` (declared once, by
#: :data:`MINKOWSKI_SUMS`).
MINKOWSKI_FORMS = tuple(MINKOWSKI_SUMS)


def squared_radius(shape: ArrayLike) -> Expr:
    """Squared radius ``r^2 = lambda_max(Q)`` of a symmetric 2x2 shape, in closed form (S4, S11.5).

    ``lambda_max = (Q11 + Q22 + sqrt((Q11 - Q22)^2 + 4 Q12^2 + s)) / 2`` with the smoothing
    ``s =`` :data:`EIGEN_SMOOTHING`; the result exceeds the exact eigenvalue by at most
    ``sqrt(s) / 2`` (never less), see the constant's note.

    Parameters
    ----------
    shape : array_like
        ``(2, 2)`` symmetric shape matrix ``Q`` (the off-diagonal is symmetrised).

    Returns
    -------
    Expr
        Scalar ``r^2``.
    """
    q = as_casadi(shape)
    off_diagonal = (q[0, 1] + q[1, 0]) / 2
    discriminant = (q[0, 0] - q[1, 1]) ** 2 + 4 * off_diagonal**2 + EIGEN_SMOOTHING
    return (q[0, 0] + q[1, 1] + ca.sqrt(discriminant)) / 2


def squared_radius_power_iteration(shape: ArrayLike, n_iterations: int) -> Expr:
    """The original's ``r^2``: the power method on ``Q`` from ``e1`` (ORIGINAL 4.1, 11.1 item 4).

    ``x = e1``, ``y = Q x``; ``n_iterations`` times ``x = y / ||y||``, ``y = Q x``; return
    ``y^T x``. For a diagonal ``Q`` the iterate never leaves ``e1`` and the result is ``Q_11``,
    whatever ``Q_22`` is, so ``r`` can be the smaller semi-axis (an under-approximation).

    Parameters
    ----------
    shape : array_like
        ``(2, 2)`` shape matrix ``Q``.
    n_iterations : int
        Iterations (the original's 8).

    Returns
    -------
    Expr
        Scalar estimate of ``lambda_max(Q)``.
    """
    q = as_casadi(shape)
    x = ca.DM([1.0, 0.0])
    y = q @ x
    for _ in range(n_iterations):
        x = y / ca.norm_2(y)
        y = q @ x
    return ca.dot(y, x)


def remainder_squared_radius(shape: ArrayLike, params: ReachabilityParams) -> Expr:
    """``r^2`` of the remainder term by the method ``params.radius`` (S4; ORIGINAL 4.1)."""
    return params.remainder_radius(shape, params)


#: ``rule(Q, params) -> r^2``: one way to compute the remainder's squared radius (S4).
RadiusRule = Callable[[ArrayLike, "ReachabilityParams"], Expr]

#: The ways ``r^2`` may be computed, by the name ``ReachabilityParams.radius`` (and
#: ``fidelity.radius``) gives them: first the default, then the original's (ORIGINAL 4.1).
RADII: dict[str, RadiusRule] = {
    "exact": lambda shape, params: squared_radius(shape),
    "power_iteration": lambda shape, params: squared_radius_power_iteration(
        shape, params.power_iterations
    ),
}

#: The allowed values of ``ReachabilityParams.radius`` (declared once, by :data:`RADII`).
RADIUS_METHODS = tuple(RADII)


def quadratic_form_inverse(shape: ArrayLike, offset: ArrayLike) -> Expr:
    """``d^T Q^-1 d`` for a symmetric positive-definite 2x2 ``Q``, with the closed-form inverse.

    ``Q^-1 = [[Q22, -Q12], [-Q12, Q11]] / det Q``; no linear solve, so it works on symbols.

    Parameters
    ----------
    shape : array_like
        ``(2, 2)`` shape matrix ``Q`` (positive definite; the off-diagonal is symmetrised).
    offset : array_like
        The 2-vector ``d``.

    Returns
    -------
    Expr
        Scalar ``d^T Q^-1 d``.
    """
    q = as_casadi(shape)
    d = as_column(offset)
    off_diagonal = (q[0, 1] + q[1, 0]) / 2
    determinant = q[0, 0] * q[1, 1] - off_diagonal**2
    numerator = q[1, 1] * d[0] ** 2 - 2 * off_diagonal * d[0] * d[1] + q[0, 0] * d[1] ** 2
    return numerator / determinant


def support_function(ellipsoid: Ellipsoid | EllipsoidExpr, direction: ArrayLike) -> Expr:
    """Support function ``h^T c + sqrt(h^T Q h) = max_{x in E} h^T x`` of an ellipsoid.

    Used by the workspace constraint (S6.1 (b)) and the SI constraints (S5, paper Eq. 12).
    ``h^T Q h`` must be positive for a differentiable expression; the S4 shapes are positive
    definite by construction (the std remainder box is never empty, see :data:`EIGEN_SMOOTHING`).

    Parameters
    ----------
    ellipsoid : Ellipsoid or EllipsoidExpr
        ``E(c, Q)``.
    direction : array_like
        The 2-vector ``h`` (numbers; a constant direction of the constraint).

    Returns
    -------
    Expr
        Scalar support value.
    """
    e = as_ellipsoid(ellipsoid)
    h = as_column(direction)
    return ca.dot(h, e.centre) + ca.sqrt(ca.bilin(e.shape, h, h))


def workspace_constraints(
    ellipsoid: Ellipsoid | EllipsoidExpr, lower: ArrayLike, upper: ArrayLike
) -> Expr:
    """Workspace constraint values of a position ellipsoid in the box ``[lower, upper]`` (S6.1 (b)).

    Rows ``h_i`` of ``H = [I; -I]`` with bounds ``b = [upper; -lower]``: value
    ``h_i^T c + sqrt(h_i^T Q h_i) - b_i``; all four ``<= 0`` iff the ellipsoid lies in the box.

    Parameters
    ----------
    ellipsoid : Ellipsoid or EllipsoidExpr
        The position ellipsoid ``E_p^t``.
    lower, upper : array_like
        Box corners ``(x_min, y_min)`` and ``(x_max, y_max)`` of ``P_H``.

    Returns
    -------
    Expr
        ``(4, 1)`` constraint values, order ``+x, +y, -x, -y``.
    """
    directions = np.vstack([np.eye(DIM), -np.eye(DIM)])
    bounds = ca.vertcat(as_column(upper), -as_column(lower))
    support = [support_function(ellipsoid, h) for h in directions]
    return ca.vertcat(*support) - bounds


# --------------------------------------------------------------------------------------------
# One-step and multi-step prediction (S4, paper Eq. 3, App. C-A)
# --------------------------------------------------------------------------------------------


def first_step(
    human_position: ArrayLike,
    mean: ArrayLike,
    std: ArrayLike,
    beta: float,
    dt: float,
) -> tuple[EllipsoidExpr, EllipsoidExpr]:
    """Ellipsoids ``E_p^1``, ``E_v^1`` from the known current point ``z0 = (pH0, pR0)`` (S4 step 1).

    ``E_p^1 = E(pH0 + mu(z0), diag(2 (beta sigma_j(z0))^2))`` and
    ``E_v^1 = E(mu(z0) / dt, diag(2 (beta sigma_j(z0) / dt)^2))``: the confidence box
    ``mu +- beta sigma`` (Lemma 1) turned into its covering ellipsoid.

    Parameters
    ----------
    human_position : array_like
        Current human position ``pH0`` (2-vector).
    mean, std : array_like
        GP mean ``mu(z0)`` and standard deviation ``sigma(z0)`` of the 1-s displacement (S3).
    beta : float
        Confidence scaling (S3).
    dt : float
        Step duration in s.

    Returns
    -------
    tuple of EllipsoidExpr
        ``(E_p^1, E_v^1)``.
    """
    mu = as_column(mean)
    half_widths = beta * as_column(std)
    position = EllipsoidExpr(as_column(human_position) + mu, box_to_ellipsoid(half_widths))
    velocity = EllipsoidExpr(mu / dt, box_to_ellipsoid(half_widths / dt))
    return position, velocity


def remainder_ellipsoid(
    radius_squared: Expr,
    std: ArrayLike,
    params: ReachabilityParams,
) -> EllipsoidExpr:
    """Zero-centred ellipsoid covering the linearisation error of one step (S4, paper Eq. 8).

    For ``||pH - c|| <= r``, ``|g_j(z) - P_j(z)| <= L_mu_j r^2 / 2 + beta (sigma_j + L_sigma_j r)``
    (Taylor remainder with an ``L_mu``-Lipschitz gradient, plus Lemma 1 with an
    ``L_sigma``-Lipschitz ``sigma``). The mean box and the std box are each turned into an
    ellipsoid and Minkowski-summed, as S4 states.

    Parameters
    ----------
    radius_squared : Expr
        ``r^2 = lambda_max(Q_p^t)`` from :func:`squared_radius`.
    std : array_like
        ``sigma(zbar)``, 2-vector.
    params : ReachabilityParams
        ``beta``, ``L_mu``, ``L_sigma``.

    Returns
    -------
    EllipsoidExpr
        ``E(0, Q_rem)``.
    """
    radius = ca.sqrt(radius_squared)
    l_mu = ca.DM(params.l_mu)
    l_sigma = ca.DM(params.l_sigma)
    mean_half_widths = l_mu * radius_squared / 2
    std_half_widths = params.beta * (as_column(std) + l_sigma * radius)
    zero = ca.DM.zeros(DIM, 1)
    mean_box = EllipsoidExpr(zero, box_to_ellipsoid(mean_half_widths))
    std_box = EllipsoidExpr(zero, box_to_ellipsoid(std_half_widths))
    return params.minkowski(mean_box, std_box)


def propagate(
    position_ellipsoid: Ellipsoid | EllipsoidExpr,
    mean: ArrayLike,
    std: ArrayLike,
    jacobian: ArrayLike,
    params: ReachabilityParams,
) -> tuple[EllipsoidExpr, EllipsoidExpr]:
    """One-step prediction ``E_p^t -> (E_p^{t+1}, E_v^{t+1})`` (S4 step t -> t+1, paper Eq. 3).

    The GP is kept out: the caller evaluates it at ``zbar = (c, pR^t)`` (``c`` the centre of
    ``E_p^t``, ``pR^t`` the planned robot position) and passes ``mu(zbar)``, ``sigma(zbar)`` and
    ``A = d mu / d pH (zbar)``.

    * position: linear part ``E(c + mu, (I + A) Q (I + A)^T)`` (+) remainder;
    * velocity: linear part ``E(mu / dt, (A / dt) Q (A / dt)^T)`` (+) remainder / dt
      (built from ``E_p^t``, not from ``E_v^t``).

    Parameters
    ----------
    position_ellipsoid : Ellipsoid or EllipsoidExpr
        ``E_p^t = E(c, Q)``.
    mean, std : array_like
        ``mu(zbar)`` and ``sigma(zbar)``, 2-vectors.
    jacobian : array_like
        ``A = d mu / d pH (zbar)``, ``(2, 2)``, row j = gradient of ``mu_j``.
    params : ReachabilityParams
        ``beta``, ``L_mu``, ``L_sigma``, ``dt``.

    Returns
    -------
    tuple of EllipsoidExpr
        ``(E_p^{t+1}, E_v^{t+1})``.
    """
    e = as_ellipsoid(position_ellipsoid)
    mu = as_column(mean)
    a = as_casadi(jacobian)
    dt = params.dt
    remainder = remainder_ellipsoid(remainder_squared_radius(e.shape, params), std, params)

    growth = ca.DM.eye(DIM) + a
    position_linear = EllipsoidExpr(e.centre + mu, growth @ e.shape @ growth.T)
    velocity_linear = EllipsoidExpr(mu / dt, (a / dt) @ e.shape @ (a / dt).T)
    velocity_remainder = EllipsoidExpr(remainder.centre / dt, remainder.shape / dt**2)
    add = params.minkowski
    return add(position_linear, remainder), add(velocity_linear, velocity_remainder)


#: ``gp_eval(z) -> (mu, sigma, A)``: GP mean (2-vector), standard deviation (2-vector) and
#: Jacobian ``d mu / d pH`` (2x2) at the 4-D input ``z = [pH; pR]`` (a ``(4, 1)`` column), as
#: CasADi expressions or numbers (S3).
GPEvaluator = Callable[[Expr], tuple[ArrayLike, ArrayLike, ArrayLike]]


def _robot_position_at(robot_plan: ArrayLike | Sequence[ArrayLike], step: int) -> Expr:
    """Row ``step`` of a ``(T, 2)`` matrix (CasADi or numpy) or item of a sequence, as a column."""
    if isinstance(robot_plan, ca.SX | ca.MX | ca.DM | np.ndarray):
        return as_column(robot_plan[step, :])
    return as_column(robot_plan[step])


def predict_horizon(
    human_position: ArrayLike,
    robot_plan: ArrayLike | Sequence[ArrayLike],
    gp_eval: GPEvaluator,
    params: ReachabilityParams,
) -> tuple[list[EllipsoidExpr], list[EllipsoidExpr]]:
    """Multi-step prediction ``E_p^1..E_p^T`` and ``E_v^1..E_v^T`` (S4, paper Sec. IV-B2).

    Step 1 uses the known point ``z0 = (pH0, pR^0)`` (:func:`first_step`); step t -> t+1 uses
    ``zbar = (c_p^t, pR^t)`` (:func:`propagate`).

    Parameters
    ----------
    human_position : array_like
        Current (true) human position ``pH0``.
    robot_plan : array_like or sequence
        Robot positions ``pR^0 .. pR^{T-1}``: a ``(T, 2)`` matrix or a sequence of T 2-vectors.
        Row 0 is the current robot position; rows 1.. are the planner's decision variables.
        (``pR^T`` does not enter the prediction.)
    gp_eval : callable
        ``gp_eval(z) -> (mu, sigma, A)``, see :data:`GPEvaluator`.
    params : ReachabilityParams
        Prediction parameters; ``params.horizon`` is T.

    Returns
    -------
    tuple of list of EllipsoidExpr
        ``(positions, velocities)``, each of length T; index ``t - 1`` holds ``E^t``.
    """
    n_rows = robot_plan.shape[0] if hasattr(robot_plan, "shape") else len(robot_plan)
    if n_rows != params.horizon:
        raise ValueError(f"robot_plan needs {params.horizon} rows (pR^0..pR^T-1), got {n_rows}")
    p_h = as_column(human_position)
    mean, std, _ = gp_eval(ca.vertcat(p_h, _robot_position_at(robot_plan, 0)))
    position, velocity = first_step(p_h, mean, std, params.beta, params.dt)
    positions, velocities = [position], [velocity]
    for step in range(1, params.horizon):
        z_bar = ca.vertcat(position.centre, _robot_position_at(robot_plan, step))
        mean, std, jacobian = gp_eval(z_bar)
        position, velocity = propagate(position, mean, std, jacobian, params)
        positions.append(position)
        velocities.append(velocity)
    return positions, velocities


# --------------------------------------------------------------------------------------------
# Numeric membership (tests, S7 d containment rates)
# --------------------------------------------------------------------------------------------


def contains(ellipsoid: Ellipsoid | EllipsoidExpr, point: ArrayLike, tol: float = 1e-9) -> bool:
    """Whether ``point`` lies in the (numeric) ellipsoid, ``(x - c)^T Q^+ (x - c) <= 1 + tol``.

    Works for singular (flat or zero) shapes: ``Q^+`` is the pseudo-inverse, and the offset must
    also lie in the range of ``Q`` up to ``sqrt(tol)`` times the ellipsoid's scale.

    Parameters
    ----------
    ellipsoid : Ellipsoid or EllipsoidExpr
        A numeric ellipsoid.
    point : array_like
        The 2-vector ``x``.
    tol : float
        Absolute tolerance on the quadratic form.

    Returns
    -------
    bool
    """
    e = as_ellipsoid(ellipsoid).numeric()
    offset = np.asarray(to_numpy(as_column(point))) - e.centre
    eigenvalues, eigenvectors = np.linalg.eigh((e.shape + e.shape.T) / 2)
    coordinates = eigenvectors.T @ offset
    scale = max(float(eigenvalues[-1]), 0.0)
    in_range = eigenvalues > scale * np.finfo(float).eps * 1e3
    value = float(np.sum(coordinates[in_range] ** 2 / eigenvalues[in_range]))
    outside_range = float(np.sum(coordinates[~in_range] ** 2))
    return value <= 1.0 + tol and outside_range <= tol * max(scale, np.finfo(float).tiny)
