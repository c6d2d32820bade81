"""Safety quantities: impact potential, CA, SI and the CASI surrogate constraints (S5).

Paper Sec. III-A, V-A, App. D. Like :mod:`pipeline.method.ellipsoids`, every function is one CasADi
formulation evaluated on symbols (``SX``/``MX``, for the NLP of S6) or on numbers (converted to
``casadi.DM``). The exception is :func:`impact_potential`, which also accepts stacked numpy
velocities ``(..., 2)`` so that S8 can judge a whole sub-step trajectory at once; the physics
(the factor of S5) is shared, only the norm is taken by CasADi or numpy.

Sign conventions follow the paper: ``C_CA > 0`` is collision-free, ``C_SI_i <= 0`` is a safe
impact, and the planner enforces every surrogate value ``<= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from pipeline.method.ellipsoids import (
    DIM,
    ArrayLike,
    Ellipsoid,
    EllipsoidExpr,
    Expr,
    as_casadi,
    as_column,
    as_ellipsoid,
    quadratic_form_inverse,
    support_function,
)

#: Coefficient of restitution e of the robot-human impact (S5).
RESTITUTION = 1.0
#: Robot mass m_R in kg (S5, S6.2).
ROBOT_MASS = 1.0
#: Human (hand) mass m_H in kg (S5, S2.3).
HUMAN_MASS = 0.5
#: Surrogate slope theta_1 for C_CA < 0 (paper Eq. 4, Fig. 3; S5).
THETA1 = 0.01
#: Surrogate slope theta_2 for C_CA >= 0 (paper Eq. 4, Fig. 3; S5).
THETA2 = 1000.0


@dataclass(frozen=True)
class SafetyParams:
    """Parameters of the safety constraints of one planner (S1.4, S5).

    Attributes
    ----------
    omega_max : float
        Largest admissible impact potential ``Omega_max`` (S1.4: 0.6 or 0.3 for CASI; the CA
        planner is judged with 0.3, S8).
    restitution : float
        Coefficient of restitution ``e`` (S5, 1).
    robot_mass : float
        Robot mass ``m_R`` in kg (S5, 1).
    human_mass : float
        Human mass ``m_H`` in kg (S5, 0.5).
    theta1 : float
        Surrogate slope for ``C_CA < 0`` (S5, paper Eq. 4: 0.01).
    theta2 : float
        Surrogate slope for ``C_CA >= 0`` (S5, paper Eq. 4: 1000).
    ca_shape_jitter : float
        Added to every entry of ``Q_p`` in ``C_CA`` (0; the original's 1e-9, ORIGINAL 6.4).
    ca_margin : float
        The CA planner requires ``C_CA >= ca_margin`` (0; the original's ``d >= 1 + 1e-6``).
    """

    omega_max: float
    restitution: float = RESTITUTION
    robot_mass: float = ROBOT_MASS
    human_mass: float = HUMAN_MASS
    theta1: float = THETA1
    theta2: float = THETA2
    ca_shape_jitter: float = 0.0
    ca_margin: float = 0.0

    def __post_init__(self) -> None:
        if self.ca_shape_jitter < 0.0 or self.ca_margin < 0.0:
            raise ValueError("ca_shape_jitter and ca_margin must be >= 0")
        if self.omega_max < 0.0:
            raise ValueError(f"omega_max must be >= 0, got {self.omega_max}")
        if self.robot_mass <= 0.0 or self.human_mass <= 0.0:
            raise ValueError("masses must be > 0")
        if self.theta1 < 0.0 or self.theta2 < 0.0:
            # Lemma 2 needs theta_1, theta_2 >= 0.
            raise ValueError("theta1 and theta2 must be >= 0 (Lemma 2)")

    @property
    def rho(self) -> float:
        """Safe relative speed ``rho`` (S5), see :func:`safe_relative_speed`."""
        return safe_relative_speed(
            self.omega_max, self.restitution, self.robot_mass, self.human_mass
        )


def impact_factor(
    restitution: float = RESTITUTION,
    robot_mass: float = ROBOT_MASS,
    human_mass: float = HUMAN_MASS,
) -> float:
    """``(e + 1) / (1/m_R + 1/m_H)``: impact potential per unit relative speed (S5; 2/3 here)."""
    return (restitution + 1.0) / (1.0 / robot_mass + 1.0 / human_mass)


def impact_potential(
    robot_velocity: ArrayLike,
    human_velocity: ArrayLike,
    restitution: float = RESTITUTION,
    robot_mass: float = ROBOT_MASS,
    human_mass: float = HUMAN_MASS,
) -> Expr | np.ndarray:
    """Impact potential ``Omega = (e + 1) ||vR - vH|| / (1/m_R + 1/m_H)`` (S5, paper Sec. III-A).

    Parameters
    ----------
    robot_velocity, human_velocity : array_like
        Either CasADi 2-vectors (symbols or ``DM``; result is a CasADi scalar; note that the
        norm is not differentiable at ``vR = vH``, so this is for evaluation, not for the NLP),
        or numpy arrays of shape ``(..., 2)`` (result has shape ``(...)``).
    restitution, robot_mass, human_mass : float
        ``e``, ``m_R``, ``m_H`` (S5).

    Returns
    -------
    Expr or numpy.ndarray
        ``Omega``.
    """
    factor = impact_factor(restitution, robot_mass, human_mass)
    if isinstance(robot_velocity, ca.SX | ca.MX | ca.DM) or isinstance(
        human_velocity, ca.SX | ca.MX | ca.DM
    ):
        relative = as_column(robot_velocity) - as_column(human_velocity)
        return factor * ca.norm_2(relative)
    relative_np = np.asarray(robot_velocity, dtype=float) - np.asarray(human_velocity, dtype=float)
    return factor * np.linalg.norm(relative_np, axis=-1)


def safe_relative_speed(
    omega_max: float,
    restitution: float = RESTITUTION,
    robot_mass: float = ROBOT_MASS,
    human_mass: float = HUMAN_MASS,
) -> float:
    """``rho = Omega_max (1/m_R + 1/m_H) / (e + 1)`` (S5): ``Omega <= Omega_max`` iff speed <= rho.

    0.9 for ``Omega_max = 0.6`` and 0.45 for 0.3 with the default masses.
    """
    return omega_max / impact_factor(restitution, robot_mass, human_mass)


def ca_constraint(
    robot_position: ArrayLike,
    position_ellipsoid: Ellipsoid | EllipsoidExpr,
    shape_jitter: float = 0.0,
) -> Expr:
    """``C_CA = (pR - c_p)^T Q_p^-1 (pR - c_p) - 1`` (S5, paper Sec. V-A); > 0 means outside.

    Uses the closed-form 2x2 inverse (:func:`pipeline.method.ellipsoids.quadratic_form_inverse`), so
    ``Q_p`` must be positive definite (the S4 shapes are, by construction).

    Parameters
    ----------
    robot_position : array_like
        ``pR``.
    position_ellipsoid : Ellipsoid or EllipsoidExpr
        ``E_p = E(c_p, Q_p)``.
    shape_jitter : float
        Added to *every* entry of ``Q_p`` (off-diagonal ones included) before inverting: 0 (S5),
        or the original's 1e-9 (ORIGINAL 6.4, 11.1 item 5).

    Returns
    -------
    Expr
        Scalar ``C_CA``.
    """
    e = as_ellipsoid(position_ellipsoid)
    shape = e.shape + shape_jitter if shape_jitter else e.shape
    return quadratic_form_inverse(shape, as_column(robot_position) - e.centre) - 1


#: Rows ``L_i`` of ``L = [-I; I]`` (paper Eq. 11), i = 1..4 in this order.
SI_DIRECTIONS = np.vstack([-np.eye(DIM), np.eye(DIM)])


def si_constraints(
    robot_velocity: ArrayLike, velocity_ellipsoid: Ellipsoid | EllipsoidExpr, rho: float
) -> Expr:
    """``C_SI_i = L_i c_v + sqrt(L_i Q_v L_i^T) - (L_i vR + rho / sqrt(2))`` (S5, paper Eq. 12).

    All four ``<= 0`` iff ``|vR_j - vH_j| <= rho / sqrt(2)`` for every ``vH`` in ``E_v``
    (the box inscribed in the ball ``||vR - vH|| <= rho``, paper Eq. 10), hence a safe impact.

    Parameters
    ----------
    robot_velocity : array_like
        ``vR``, 2-vector.
    velocity_ellipsoid : Ellipsoid or EllipsoidExpr
        ``E_v = E(c_v, Q_v)``; ``Q_v`` positive definite for differentiability of the ``sqrt``.
    rho : float
        Safe relative speed (:func:`safe_relative_speed`).

    Returns
    -------
    Expr
        ``(4, 1)`` values, rows of ``L = [-I; I]`` in order.
    """
    v_r = as_column(robot_velocity)
    box_half_width = rho / np.sqrt(DIM)
    values = [
        support_function(velocity_ellipsoid, row) - (ca.dot(ca.DM(row), v_r) + box_half_width)
        for row in SI_DIRECTIONS
    ]
    return ca.vertcat(*values)


def surrogate_constraints(
    si_values: ArrayLike,
    ca_value: ArrayLike,
    theta1: float = THETA1,
    theta2: float = THETA2,
) -> Expr:
    """CASI surrogate values ``g_i = C_SI_i - max(theta1 C_CA, theta2 C_CA)``; safe iff all <= 0.

    Paper Eq. 4 and Lemma 2 (S5). With ``0 <= theta1 < theta2`` the max is ``theta2 C_CA`` for
    ``C_CA >= 0`` and ``theta1 C_CA`` for ``C_CA < 0``, so ``g_i <= 0`` implies ``C_CA > 0``
    (collision-free) or ``C_SI_i <= 0`` (safe impact), the same ``C_CA`` for every i.

    The max is written exactly, as ``casadi.fmax``, not smoothed: a smooth *upper* bound
    (softplus) would enlarge the feasible set and break Lemma 2, and a smooth *lower* bound
    would be sound but adds curvature ``~ (theta2 - theta1) / width`` at ``C_CA = 0``. The max of
    two linear functions is piecewise linear, so its exact Hessian is zero on both sides; only
    the gradient jumps across the surface ``C_CA = 0``, which IPOPT's interior-point steps
    handle like any active-set change.

    Parameters
    ----------
    si_values : array_like
        ``(4, 1)`` values from :func:`si_constraints`.
    ca_value : array_like
        Scalar ``C_CA`` from :func:`ca_constraint`.
    theta1, theta2 : float
        Surrogate slopes (S5; 0.01 and 1000).

    Returns
    -------
    Expr
        ``(4, 1)`` surrogate values; the planner enforces each ``<= 0``.
    """
    si = as_casadi(si_values)
    c_ca = as_casadi(ca_value)
    return si - ca.fmax(theta1 * c_ca, theta2 * c_ca)
