"""Property tests of the safety quantities (S5, paper Eq. 4, 9-12, Lemma 2)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest

from pipeline.method.ellipsoids import (
    Ellipsoid,
    EllipsoidExpr,
    ReachabilityParams,
    contains,
    predict_horizon,
    to_numpy,
    workspace_constraints,
)
from pipeline.method.safety import (
    SafetyParams,
    ca_constraint,
    impact_potential,
    safe_relative_speed,
    si_constraints,
    surrogate_constraints,
)

TOL = 1e-9
N_CASES = 400
SAMPLES = 40  # human positions / velocities sampled per case


def random_shape(rng: np.random.Generator, scale: float) -> np.ndarray:
    """Random symmetric PD 2x2 shape, eigenvalues ``scale * [1e-3, 1]``."""
    angle = rng.uniform(0.0, np.pi)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    eigenvalues = scale * 10.0 ** rng.uniform(-3.0, 0.0, 2)
    return rotation @ np.diag(eigenvalues) @ rotation.T


def sample_ellipsoid(rng: np.random.Generator, ellipsoid: Ellipsoid, n: int) -> np.ndarray:
    """``n`` points of the ellipsoid (half on the boundary, half inside) plus its 4 axis-extreme
    points (the maximisers of ``+-x`` and ``+-y``), shape ``(n + 4, 2)``."""
    eigenvalues, eigenvectors = np.linalg.eigh(ellipsoid.shape)
    root = eigenvectors @ np.diag(np.sqrt(eigenvalues))
    angles = rng.uniform(0.0, 2.0 * np.pi, n)
    radii = np.where(np.arange(n) % 2 == 0, 1.0, np.sqrt(rng.uniform(0.0, 1.0, n)))
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radii[:, None]
    axis_extremes = [
        ellipsoid.shape @ h / np.sqrt(h @ ellipsoid.shape @ h)
        for h in np.vstack([np.eye(2), -np.eye(2)])
    ]
    return ellipsoid.centre + np.vstack([unit @ root.T, *axis_extremes])


# --------------------------------------------------------------------------------------------
# Impact potential and rho
# --------------------------------------------------------------------------------------------


def test_impact_potential_defaults() -> None:
    rng = np.random.default_rng(0)
    v_r, v_h = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    expected = 2.0 / 3.0 * np.linalg.norm(v_r - v_h, axis=1)
    np.testing.assert_allclose(impact_potential(v_r, v_h), expected, rtol=1e-14)
    assert float(impact_potential(ca.DM(v_r[0]), v_h[0])) == pytest.approx(expected[0], rel=1e-14)
    # S5 with other parameters: (e + 1) ||dv|| / (1/mR + 1/mH).
    value = impact_potential(v_r[0], v_h[0], restitution=0.5, robot_mass=2.0, human_mass=1.0)
    assert value == pytest.approx(1.5 * np.linalg.norm(v_r[0] - v_h[0]) / 1.5)


def test_safe_relative_speed() -> None:
    assert safe_relative_speed(0.6) == pytest.approx(0.9, rel=1e-14)
    assert safe_relative_speed(0.3) == pytest.approx(0.45, rel=1e-14)
    assert SafetyParams(omega_max=0.6).rho == pytest.approx(0.9, rel=1e-14)
    # Omega <= Omega_max iff ||vR - vH|| <= rho (at equality Omega == Omega_max).
    assert impact_potential(np.array([0.45, 0.0]), np.zeros(2)) == pytest.approx(0.3)


def test_safety_params_defaults_and_validation() -> None:
    params = SafetyParams(omega_max=0.3)
    assert (params.restitution, params.robot_mass, params.human_mass) == (1.0, 1.0, 0.5)
    assert (params.theta1, params.theta2) == (0.01, 1000.0)
    with pytest.raises(ValueError, match="Lemma 2"):
        SafetyParams(omega_max=0.3, theta1=-1.0)
    with pytest.raises(ValueError, match="masses"):
        SafetyParams(omega_max=0.3, human_mass=0.0)


# --------------------------------------------------------------------------------------------
# CA and SI constraints
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(10))
def test_ca_constraint_positive_iff_outside(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ellipsoid = Ellipsoid(rng.normal(size=2), random_shape(rng, 1.0))
    root = np.linalg.cholesky(ellipsoid.shape)
    n_inside = 0
    for point in ellipsoid.centre + rng.normal(size=(200, 2)) @ root.T:
        value = float(ca_constraint(point, ellipsoid))
        if abs(value) < 1e-9:
            continue  # on the boundary within rounding: either answer is right
        assert (value > 0.0) == (not contains(ellipsoid, point, tol=0.0))
        n_inside += value < 0.0
    assert n_inside > 0
    assert float(ca_constraint(ellipsoid.centre, ellipsoid)) == pytest.approx(-1.0)


@pytest.mark.parametrize("seed", range(N_CASES // 4))
def test_si_constraints_imply_safe_impact(seed: int) -> None:
    """All ``C_SI_i <= 0`` => ``|vR_j - vH_j| <= rho/sqrt(2)`` => ``||vR - vH|| <= rho``
    for every sampled ``vH`` in ``E_v`` (paper Eq. 9-12); and each ``C_SI_i`` is tight at the
    ellipsoid's extreme point along ``L_i``."""
    rng = np.random.default_rng(seed)
    rho = float(rng.choice([0.45, 0.9]))
    ellipsoid = Ellipsoid(rng.normal(scale=0.2, size=2), random_shape(rng, 0.2))
    v_r = ellipsoid.centre + rng.normal(scale=0.3, size=2)
    values = to_numpy(si_constraints(v_r, ellipsoid, rho))
    velocities = sample_ellipsoid(rng, ellipsoid, SAMPLES)
    # Tightness: the axis-extreme points attain the box margin exactly (rows of L = [-I; I]).
    extremes = velocities[-4:]  # +x, +y, -x, -y maximisers
    margins = np.array(
        [
            -(extremes[2, 0] - v_r[0]),
            -(extremes[3, 1] - v_r[1]),
            extremes[0, 0] - v_r[0],
            extremes[1, 1] - v_r[1],
        ]
    )
    np.testing.assert_allclose(values, margins - rho / np.sqrt(2), atol=1e-12)
    if np.all(values <= 0.0):
        relative = v_r - velocities
        assert np.all(np.abs(relative) <= rho / np.sqrt(2) + TOL)
        assert np.all(np.linalg.norm(relative, axis=1) <= rho + TOL)


# --------------------------------------------------------------------------------------------
# Surrogate constraint and Lemma 2
# --------------------------------------------------------------------------------------------


def test_surrogate_is_piecewise_linear_max() -> None:
    si = np.array([0.5, -0.2, 0.0, 1.0])
    for ca_value in (-2.0, -1e-3, 0.0, 1e-3, 3.0):
        slope = 1000.0 if ca_value >= 0.0 else 0.01
        np.testing.assert_allclose(
            to_numpy(surrogate_constraints(si, ca_value)), si - slope * ca_value, rtol=1e-15
        )


def random_configuration(
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, Ellipsoid, Ellipsoid, float]:
    """Robot state near the human ellipsoids, at every scale that makes either case occur."""
    position = Ellipsoid(rng.uniform(-0.1, 0.6, 2), random_shape(rng, 10.0 ** rng.uniform(-4, -1)))
    velocity = Ellipsoid(
        rng.normal(scale=0.1, size=2), random_shape(rng, 10.0 ** rng.uniform(-4, 0))
    )
    p_r = position.centre + rng.normal(scale=np.sqrt(np.trace(position.shape)), size=2)
    v_r = velocity.centre + rng.normal(scale=10.0 ** rng.uniform(-2, 0), size=2)
    return p_r, v_r, position, velocity, float(rng.choice([0.45, 0.9]))


def test_lemma_2_surrogate_implies_ca_or_si() -> None:
    """Lemma 2: if all 4 surrogate values are ``<= 0`` then for every sampled ``pH in E_p`` and
    ``vH in E_v``, ``pR != pH`` (collision-free) or ``||vR - vH|| <= rho`` (safe impact).

    A collision needs ``pH = pR``, which is possible iff ``pR`` lies in the closed ``E_p``
    (``C_CA <= 0``, boundary included). So the check is: whenever the surrogate holds and ``pR``
    is in ``E_p``, every sampled ``vH`` gives a safe impact; and every sampled ``pH`` differs
    from ``pR`` unless that holds. Non-vacuity: some accepted cases have ``pR`` inside ``E_p``
    (accepted because the impact is safe), some cases are rejected.
    """
    rng = np.random.default_rng(2021)
    accepted_inside = accepted_outside = rejected = 0
    for _ in range(N_CASES * 5):
        p_r, v_r, position, velocity, rho = random_configuration(rng)
        c_ca = ca_constraint(p_r, position)
        surrogate = to_numpy(surrogate_constraints(si_constraints(v_r, velocity, rho), c_ca))
        if np.any(surrogate > 0.0):
            rejected += 1
            continue
        collision_possible = contains(position, p_r, tol=0.0)
        speeds = np.linalg.norm(v_r - sample_ellipsoid(rng, velocity, SAMPLES), axis=1)
        impact_safe = bool(np.all(speeds <= rho + TOL))
        candidates = [*sample_ellipsoid(rng, position, SAMPLES)] + [p_r] * collision_possible
        for p_h in candidates:
            assert not np.array_equal(p_h, p_r) or impact_safe
        if collision_possible:
            assert impact_safe, (p_r, v_r, position, velocity, rho)
            accepted_inside += 1
        else:
            accepted_outside += 1
    assert accepted_inside > 20 and accepted_outside > 20 and rejected > 20
    # The boundary (C_CA = 0, a collision is possible) needs the safe impact too.
    position = Ellipsoid(np.zeros(2), np.diag([0.04, 0.01]))
    velocity = Ellipsoid(np.zeros(2), np.diag([1.0, 1.0]))  # no robot speed makes it safe
    on_boundary = np.array([0.2, 0.0])
    assert float(ca_constraint(on_boundary, position)) == pytest.approx(0.0, abs=1e-15)
    c_ca = ca_constraint(on_boundary, position)
    assert np.any(to_numpy(surrogate_constraints(si_constraints([0, 0], velocity, 0.9), c_ca)) > 0)


# --------------------------------------------------------------------------------------------
# One formulation: CasADi symbols and numbers agree
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("symbol_type", [ca.SX, ca.MX])
def test_safety_functions_symbolic_equals_numeric(symbol_type: Any) -> None:
    rng = np.random.default_rng(5)
    p_r, v_r, c_p, c_v = (symbol_type.sym(name, 2) for name in ("pR", "vR", "cp", "cv"))
    q_p, q_v = symbol_type.sym("Qp", 2, 2), symbol_type.sym("Qv", 2, 2)
    params = SafetyParams(omega_max=0.6)

    def build(p_r: Any, v_r: Any, c_p: Any, c_v: Any, q_p: Any, q_v: Any) -> list[Any]:
        c_ca = ca_constraint(p_r, EllipsoidExpr(c_p, q_p))
        si = si_constraints(v_r, EllipsoidExpr(c_v, q_v), params.rho)
        surrogate = surrogate_constraints(si, c_ca, params.theta1, params.theta2)
        return [c_ca, si, surrogate, impact_potential(v_r, c_v)]

    inputs = [p_r, v_r, c_p, c_v, q_p, q_v]
    function = ca.Function("safety", inputs, build(*inputs))
    for _ in range(20):
        values = [
            *rng.normal(scale=0.3, size=(4, 2)),
            random_shape(rng, 0.05),
            random_shape(rng, 0.05),
        ]
        for symbolic, numeric in zip(function(*values), build(*values), strict=True):
            np.testing.assert_allclose(
                to_numpy(symbolic), to_numpy(numeric), rtol=1e-12, atol=1e-15
            )


def test_planner_constraints_have_finite_derivatives_at_isotropic_shapes() -> None:
    """The S6 constraint set, built from decision variables, has finite gradient and Hessian at a
    point where every ellipsoid is a disc (repeated eigenvalues) and ``A = 0`` (zero linear
    velocity part): the two guards of :mod:`pipeline.method.ellipsoids` at work."""
    params = ReachabilityParams()
    safety = SafetyParams(omega_max=0.6)
    robot_positions = ca.MX.sym("pR", params.horizon, 2)  # pR^1..pR^T (decision variables)
    robot_velocities = ca.MX.sym("vR", params.horizon, 2)
    current_robot = ca.DM([0.4, 0.0])

    def gp_eval(z: Any) -> tuple[Any, Any, Any]:
        p_r = z[2:]
        std = 0.05 + 0.01 * ca.sumsqr(p_r)  # same on both axes: isotropic shapes
        return 0.1 * ca.tanh(p_r), ca.vertcat(std, std), ca.MX.zeros(2, 2)

    plan = ca.vertcat(current_robot.T, robot_positions[: params.horizon - 1, :])
    positions, velocities = predict_horizon([0.3, 0.0], plan, gp_eval, params)
    constraints = []
    for t in range(params.horizon):
        c_ca = ca_constraint(robot_positions[t, :], positions[t])
        si = si_constraints(robot_velocities[t, :], velocities[t], safety.rho)
        constraints += [c_ca, surrogate_constraints(si, c_ca, safety.theta1, safety.theta2)]
        constraints.append(workspace_constraints(positions[t], [-10.0, -10.0], [10.0, 10.0]))
    decision = ca.vertcat(ca.vec(robot_positions), ca.vec(robot_velocities))
    total = ca.sum1(ca.vertcat(*constraints))
    derivatives = ca.Function(
        "derivatives",
        [decision],
        [ca.jacobian(ca.vertcat(*constraints), decision), ca.hessian(total, decision)[0]],
    )
    jacobian, hessian = derivatives(np.zeros(decision.numel()))
    assert np.all(np.isfinite(jacobian.full())) and np.all(np.isfinite(hessian.full()))
