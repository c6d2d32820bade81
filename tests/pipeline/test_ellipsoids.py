"""Property tests of the ellipsoidal reachability (S4)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.method.ellipsoids import (
    EIGEN_SMOOTHING,
    Ellipsoid,
    EllipsoidExpr,
    ReachabilityParams,
    box_to_ellipsoid,
    contains,
    first_step,
    minkowski_sum,
    predict_horizon,
    propagate,
    quadratic_form_inverse,
    squared_radius,
    support_function,
    to_numpy,
    workspace_constraints,
)

TOL = 1e-9  # membership tolerance on the quadratic form (brief)
N_CASES = 60  # random cases per seeded property test
HYPOTHESIS = settings(max_examples=100, deadline=None, derandomize=True)


# --------------------------------------------------------------------------------------------
# Sampling helpers
# --------------------------------------------------------------------------------------------


def random_shape(rng: np.random.Generator, flat: bool = False) -> np.ndarray:
    """Random symmetric PD 2x2 shape, eigenvalues in [1e-5, 1]; ``flat``: condition up to 1e8."""
    angle = rng.uniform(0.0, np.pi)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    major = 10.0 ** rng.uniform(-5.0, 0.0)
    minor = major * 10.0 ** (-rng.uniform(6.0, 8.0) if flat else -rng.uniform(0.0, 3.0))
    return rotation @ np.diag([major, minor]) @ rotation.T


def shape_root(shape: np.ndarray) -> np.ndarray:
    """Symmetric square root ``S`` with ``S S^T = Q`` (works for singular Q)."""
    eigenvalues, eigenvectors = np.linalg.eigh(shape)
    return eigenvectors @ np.diag(np.sqrt(np.clip(eigenvalues, 0.0, None)))


def sample_ellipsoid(
    rng: np.random.Generator, centre: np.ndarray, shape: np.ndarray, n: int
) -> np.ndarray:
    """``n`` points of ``E(centre, shape)``, ``(n, 2)``: half on the boundary, half inside."""
    angles = rng.uniform(0.0, 2.0 * np.pi, n)
    radii = np.where(np.arange(n) % 2 == 0, 1.0, np.sqrt(rng.uniform(0.0, 1.0, n)))
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radii[:, None]
    return centre + unit @ shape_root(shape).T


def support_point(centre: np.ndarray, shape: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The point of ``E(c, Q)`` maximising ``h^T x``: ``c + Q h / sqrt(h^T Q h)``."""
    norm = np.sqrt(direction @ shape @ direction)
    return centre + (shape @ direction / norm if norm > 0 else 0.0)


def random_params(rng: np.random.Generator) -> ReachabilityParams:
    """The defaults (S4) half of the time, otherwise stressed constants (soundness must not depend
    on their values)."""
    if rng.uniform() < 0.5:
        return ReachabilityParams()
    return ReachabilityParams(
        beta=rng.uniform(0.5, 3.0),
        l_mu=(rng.uniform(0.0, 5.0), rng.uniform(0.0, 5.0)),
        l_sigma=(rng.uniform(0.0, 2.0), rng.uniform(0.0, 2.0)),
        dt=float(rng.choice([0.5, 1.0, 2.0])),
    )


# --------------------------------------------------------------------------------------------
# Box, Minkowski sum, radius
# --------------------------------------------------------------------------------------------

half_width = st.floats(1e-4, 10.0)


@HYPOTHESIS
@given(b0=half_width, b1=half_width, seed=st.integers(0, 2**32 - 1))
def test_box_ellipsoid_contains_corners_and_box_points(b0: float, b1: float, seed: int) -> None:
    b = np.array([b0, b1])
    box = Ellipsoid(np.zeros(2), to_numpy(box_to_ellipsoid(b)))
    corners = [np.array([sx * b0, sy * b1]) for sx in (-1, 1) for sy in (-1, 1)]
    inside = np.random.default_rng(seed).uniform(-b, b, size=(20, 2))
    for point in [*corners, *inside]:
        assert contains(box, point, TOL)
    # The corners lie on the boundary: S4's diag(n b^2) is the tightest axis-aligned choice.
    assert quadratic_form_inverse(box.shape, corners[0]) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("seed", range(N_CASES))
def test_minkowski_sum_contains_sums(seed: int) -> None:
    rng = np.random.default_rng(seed)
    c1, c2 = rng.normal(size=2), rng.normal(size=2)
    q1 = random_shape(rng, flat=seed % 3 == 0)
    q2 = random_shape(rng, flat=seed % 5 == 0)
    total = minkowski_sum(Ellipsoid(c1, q1), Ellipsoid(c2, q2)).numeric()
    x1 = sample_ellipsoid(rng, c1, q1, 50)
    x2 = sample_ellipsoid(rng, c2, q2, 50)
    for point in x1 + x2:
        assert contains(total, point, TOL)
    # Aligned support points are the extreme pairs: x1 + x2 then lies on the sum's support line.
    for angle in np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False):
        h = np.array([np.cos(angle), np.sin(angle)])
        assert contains(total, support_point(c1, q1, h) + support_point(c2, q2, h), TOL)


def test_minkowski_sum_with_point_uses_guard() -> None:
    """A zero shape (a point) is summed through the trace guard without NaN and almost exactly."""
    rng = np.random.default_rng(1)
    c1, q1 = rng.normal(size=2), random_shape(rng)
    point = Ellipsoid(np.array([0.3, -0.2]), np.zeros((2, 2)))
    for total in (
        minkowski_sum(Ellipsoid(c1, q1), point).numeric(),
        minkowski_sum(point, Ellipsoid(c1, q1)).numeric(),
    ):
        assert np.all(np.isfinite(total.shape))
        np.testing.assert_allclose(total.centre, c1 + point.centre)
        np.testing.assert_allclose(total.shape, q1, rtol=1e-3)
        for x in sample_ellipsoid(rng, c1, q1, 50):
            assert contains(total, x + point.centre, TOL)
    both = minkowski_sum(point, point).numeric()
    np.testing.assert_array_equal(both.shape, np.zeros((2, 2)))
    assert contains(both, 2 * point.centre, TOL)


@pytest.mark.parametrize("seed", range(N_CASES))
def test_squared_radius_matches_eigvalsh(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = random_shape(rng, flat=seed % 4 == 0)
    exact = np.linalg.eigvalsh(shape)[-1]
    value = float(squared_radius(shape))
    # Conservative (never below), and off by at most sqrt(smoothing)/2 = 5e-7.
    assert exact - 1e-15 <= value <= exact + np.sqrt(EIGEN_SMOOTHING) / 2 + 1e-15
    # Relative error negligible on the scales of the benchmark (eigenvalues >= 1e-4 m^2).
    if exact >= 1e-4:
        assert value == pytest.approx(exact, rel=5e-3)
    symbol = ca.SX.sym("q", 2, 2)
    through_function = ca.Function("r2", [symbol], [squared_radius(symbol)])
    assert float(through_function(shape)) == value


@pytest.mark.parametrize("shape", [np.eye(2) * 0.01, np.zeros((2, 2)), np.diag([0.0, 0.04])])
def test_squared_radius_derivatives_finite(shape: np.ndarray) -> None:
    """The smoothing keeps gradient and Hessian finite at repeated eigenvalues (IPOPT, S6.1)."""
    q = ca.SX.sym("q", 3)  # symmetric parametrisation (Q11, Q12, Q22)
    matrix = ca.vertcat(ca.horzcat(q[0], q[1]), ca.horzcat(q[1], q[2]))
    radius = ca.sqrt(squared_radius(matrix))
    derivatives = ca.Function("d", [q], [ca.gradient(radius, q), ca.hessian(radius, q)[0]])
    gradient, hessian = derivatives([shape[0, 0], shape[0, 1], shape[1, 1]])
    assert np.all(np.isfinite(gradient.full())) and np.all(np.isfinite(hessian.full()))


# --------------------------------------------------------------------------------------------
# Test functions for the propagation (the "human dynamics" seen by the GP)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SmoothField:
    """A GP-like mean/std pair and the family of true functions it bounds (S4 soundness tests).

    Per output axis j, with human position ``p`` and robot position ``q``:

    * mean ``mu_j(p, q) = m_j + a_j.(p - o) + b_j.q + (k_j / 2) (u_j.(p - e_j))^2
      + s_j sin(w_j.p + f_j.q + phi_j)``, ``||u_j|| = 1``;
      its Hessian in ``p`` is ``k_j u_j u_j^T - s_j sin(.) w_j w_j^T`` with spectral norm
      ``<= |k_j| + |s_j| ||w_j||^2``, drawn ``<= L_mu_j``; so ``grad_p mu_j`` is
      ``L_mu_j``-Lipschitz (2-norm);
    * std ``sigma_j(p) = n_j + l_j ||p - d_j|| + v_j sin(y_j.p)`` with ``n_j > |v_j|`` (so
      ``sigma_j > 0``) and ``l_j + |v_j| ||y_j|| <= L_sigma_j``: ``L_sigma_j``-Lipschitz;
    * true displacement ``g_j(p, q) = mu_j(p, q) + beta sigma_j(p) xi_j`` with any
      ``xi_j in [-1, 1]`` per point (Lemma 1's confidence interval; no smoothness of g needed).
    """

    offset: np.ndarray  # m, (2,)
    linear: np.ndarray  # a, (2, 2) rows a_j
    robot_linear: np.ndarray  # b, (2, 2)
    origin: np.ndarray  # o, (2,)
    curvature: np.ndarray  # k, (2,)
    curvature_direction: np.ndarray  # u, (2, 2) rows u_j
    curvature_centre: np.ndarray  # e, (2, 2) rows e_j
    wave_amplitude: np.ndarray  # s, (2,)
    wave_vector: np.ndarray  # w, (2, 2)
    wave_robot: np.ndarray  # f, (2, 2)
    wave_phase: np.ndarray  # phi, (2,)
    std_floor: np.ndarray  # n, (2,)
    std_slope: np.ndarray  # l, (2,)
    std_centre: np.ndarray  # d, (2, 2)
    std_wave_amplitude: np.ndarray  # v, (2,)
    std_wave_vector: np.ndarray  # y, (2, 2)

    @classmethod
    def random(cls, rng: np.random.Generator, params: ReachabilityParams) -> SmoothField:
        """Draw a field that respects ``params.l_mu`` and ``params.l_sigma`` (often tightly)."""
        l_mu, l_sigma = np.array(params.l_mu), np.array(params.l_sigma)
        share = rng.uniform(0.0, 1.0, 2)  # split of the curvature budget quadratic / wave
        wave_vector = rng.normal(size=(2, 2)) * 10.0 ** rng.uniform(-1.0, 1.0)
        wave_norm2 = np.sum(wave_vector**2, axis=1)
        angles = rng.uniform(0.0, 2.0 * np.pi, 2)
        std_share = rng.uniform(0.0, 1.0, 2)
        std_wave_vector = rng.normal(size=(2, 2)) * 10.0 ** rng.uniform(-1.0, 1.0)
        std_wave_norm = np.linalg.norm(std_wave_vector, axis=1)
        std_wave_amplitude = (1.0 - std_share) * l_sigma / std_wave_norm
        return cls(
            offset=rng.normal(scale=0.1, size=2),
            linear=rng.normal(scale=0.5, size=(2, 2)),
            robot_linear=rng.normal(scale=0.5, size=(2, 2)),
            origin=rng.normal(scale=0.3, size=2),
            curvature=share * l_mu * rng.choice([-1.0, 1.0], 2),
            curvature_direction=np.stack([np.cos(angles), np.sin(angles)], axis=1),
            curvature_centre=rng.normal(scale=0.3, size=(2, 2)),
            wave_amplitude=(1.0 - share) * l_mu / wave_norm2 * rng.choice([-1.0, 1.0], 2),
            wave_vector=wave_vector,
            wave_robot=rng.normal(size=(2, 2)),
            wave_phase=rng.uniform(0.0, 2.0 * np.pi, 2),
            std_floor=std_wave_amplitude + 10.0 ** rng.uniform(-3.0, -1.0, 2),
            std_slope=std_share * l_sigma,
            std_centre=rng.normal(scale=0.3, size=(2, 2)),
            std_wave_amplitude=std_wave_amplitude,
            std_wave_vector=std_wave_vector,
        )

    def gp_eval(self, z: Any) -> tuple[Any, Any, Any]:
        """``(mu, sigma, d mu / d p)`` at ``z = [p; q]`` in CasADi operations (symbols or DM)."""
        z = ca.reshape(z, 4, 1) if isinstance(z, ca.SX | ca.MX | ca.DM) else ca.DM(z)
        p, q = z[:2], z[2:]
        means, stds, rows = [], [], []
        for j in range(2):
            u = ca.DM(self.curvature_direction[j])
            along = ca.dot(u, p - ca.DM(self.curvature_centre[j]))
            phase = (
                ca.dot(ca.DM(self.wave_vector[j]), p)
                + ca.dot(ca.DM(self.wave_robot[j]), q)
                + self.wave_phase[j]
            )
            means.append(
                self.offset[j]
                + ca.dot(ca.DM(self.linear[j]), p - ca.DM(self.origin))
                + ca.dot(ca.DM(self.robot_linear[j]), q)
                + self.curvature[j] / 2 * along**2
                + self.wave_amplitude[j] * ca.sin(phase)
            )
            rows.append(
                ca.DM(self.linear[j]).T
                + self.curvature[j] * along * u.T
                + self.wave_amplitude[j] * ca.cos(phase) * ca.DM(self.wave_vector[j]).T
            )
            stds.append(
                self.std_floor[j]
                + self.std_slope[j] * ca.norm_2(p - ca.DM(self.std_centre[j]))
                + self.std_wave_amplitude[j] * ca.sin(ca.dot(ca.DM(self.std_wave_vector[j]), p))
            )
        return ca.vertcat(*means), ca.vertcat(*stds), ca.vertcat(*rows)

    def displacement(self, p: np.ndarray, q: np.ndarray, xi: np.ndarray, beta: float) -> np.ndarray:
        """True 1-s displacement ``g(p, q) = mu + beta sigma xi``, ``xi in [-1, 1]^2``."""
        mean, std, _ = self.gp_eval(np.concatenate([p, q]))
        return to_numpy(mean) + beta * to_numpy(std) * xi


def random_xi(rng: np.random.Generator) -> np.ndarray:
    """Where the truth sits in the confidence box: extreme corners most of the time."""
    if rng.uniform() < 0.7:
        return rng.choice([-1.0, 1.0], 2)
    return rng.uniform(-1.0, 1.0, 2)


@pytest.mark.parametrize("seed", range(N_CASES))
def test_propagation_is_sound(seed: int) -> None:
    """Sampled points of ``E_p^t`` map into ``E_p^{t+1}``, their velocities into ``E_v^{t+1}`` (S4).

    Bounds respected by the test functions (see :class:`SmoothField`): ``grad_p mu_j`` is
    ``L_mu_j``-Lipschitz, ``sigma_j > 0`` is ``L_sigma_j``-Lipschitz, and the truth satisfies
    ``|g_j - mu_j| <= beta sigma_j`` pointwise. ``A`` is the exact Jacobian ``d mu / d p`` at
    ``zbar = (c, pR)``.

    Why S4 contains the image: for ``x in E(c, Q)``, ``||x - c|| <= r = sqrt(lambda_max(Q))``.
    With ``P(x) = mu(zbar) + A (x - c)``,
    ``|g_j(x) - P_j(x)| <= |mu_j(x) - P_j(x)| + beta sigma_j(x)
    <= L_mu_j r^2 / 2 + beta (sigma_j(zbar) + L_sigma_j r)`` (Taylor with Lagrange/integral
    remainder; Lipschitz sigma). So ``x + g(x) = [c + mu + (I + A)(x - c)] + [g(x) - P(x)]``
    lies in the linear ellipsoid (+) the remainder boxes, and each box lies in its
    ``diag(2 b^2)`` ellipsoid, and the Minkowski formula outer-bounds every sum (any ``p > 0``).
    Dividing by ``dt`` gives the velocity statement. Point samples: half on the boundary of
    ``E_p^t``, plus the support points along the major axis, where the remainder is largest.
    """
    rng = np.random.default_rng(seed)
    params = random_params(rng)
    field = SmoothField.random(rng, params)
    centre = rng.uniform(-0.2, 0.8, 2)
    shape = random_shape(rng, flat=seed % 4 == 0)
    robot = rng.uniform(-0.1, 0.6, 2)
    mean, std, jacobian = field.gp_eval(np.concatenate([centre, robot]))
    position, velocity = propagate(Ellipsoid(centre, shape), mean, std, jacobian, params)
    position_next, velocity_next = position.numeric(), velocity.numeric()

    major_axis = np.linalg.eigh(shape)[1][:, -1]
    points = [
        *sample_ellipsoid(rng, centre, shape, 60),
        support_point(centre, shape, major_axis),
        support_point(centre, shape, -major_axis),
    ]
    for x in points:
        g = field.displacement(x, robot, random_xi(rng), params.beta)
        assert contains(position_next, x + g, TOL)
        assert contains(velocity_next, g / params.dt, TOL)


@pytest.mark.parametrize("seed", range(N_CASES // 3))
def test_predict_horizon_contains_rollouts(seed: int) -> None:
    """True multi-step rollouts from ``pH0`` stay in ``E_p^t`` and ``E_v^t`` for t = 1..T (S4)."""
    rng = np.random.default_rng(1000 + seed)
    params = random_params(rng)
    field = SmoothField.random(rng, params)
    human = rng.uniform(-0.1, 0.6, 2)
    plan = rng.uniform(-0.1, 0.6, (params.horizon, 2))
    positions, velocities = predict_horizon(human, plan, field.gp_eval, params)
    position_sets = [e.numeric() for e in positions]
    velocity_sets = [e.numeric() for e in velocities]
    for _ in range(20):
        x = human.copy()
        for t in range(params.horizon):
            g = field.displacement(x, plan[t], random_xi(rng), params.beta)
            x = x + g
            assert contains(position_sets[t], x, TOL)
            assert contains(velocity_sets[t], g / params.dt, TOL)


# --------------------------------------------------------------------------------------------
# One formulation: CasADi symbols and numbers agree
# --------------------------------------------------------------------------------------------


def _flatten(ellipsoids: list[EllipsoidExpr]) -> list[Any]:
    return [part for e in ellipsoids for part in (e.centre, e.shape)]


@pytest.mark.parametrize("symbol_type", [ca.SX, ca.MX])
def test_predict_horizon_symbolic_equals_numeric(symbol_type: Any) -> None:
    rng = np.random.default_rng(7)
    params = ReachabilityParams()
    field = SmoothField.random(rng, params)
    human_symbol = symbol_type.sym("pH0", 2)
    plan_symbol = symbol_type.sym("pR", params.horizon, 2)
    positions, velocities = predict_horizon(human_symbol, plan_symbol, field.gp_eval, params)
    function = ca.Function(
        "horizon", [human_symbol, plan_symbol], _flatten(positions) + _flatten(velocities)
    )
    human = rng.uniform(-0.1, 0.6, 2)
    plan = rng.uniform(-0.1, 0.6, (params.horizon, 2))
    symbolic = function(human, plan)
    numeric_positions, numeric_velocities = predict_horizon(human, plan, field.gp_eval, params)
    numeric = _flatten(numeric_positions) + _flatten(numeric_velocities)
    for a, b in zip(symbolic, numeric, strict=True):
        np.testing.assert_allclose(to_numpy(a), to_numpy(b), rtol=1e-12, atol=1e-15)
    # A list of rows is accepted as the plan too.
    listed, _ = predict_horizon(human, list(plan), field.gp_eval, params)
    np.testing.assert_array_equal(listed[-1].numeric().shape, numeric_positions[-1].numeric().shape)


@pytest.mark.parametrize("symbol_type", [ca.SX, ca.MX])
def test_elementary_functions_symbolic_equals_numeric(symbol_type: Any) -> None:
    rng = np.random.default_rng(3)
    params = ReachabilityParams()
    c1, c2, v = (symbol_type.sym(name, 2) for name in ("c1", "c2", "v"))
    q1, q2, a = (symbol_type.sym(name, 2, 2) for name in ("q1", "q2", "a"))
    inputs = [c1, c2, v, q1, q2, a]
    lower, upper = np.array([-0.125, -0.125]), np.array([0.625, 0.625])

    def build(c1: Any, c2: Any, v: Any, q1: Any, q2: Any, a: Any) -> list[Any]:
        first, second = EllipsoidExpr(c1, q1), EllipsoidExpr(c2, q2)
        total = minkowski_sum(first, second)
        step_p, step_v = first_step(c1, c2, v, params.beta, params.dt)
        next_p, next_v = propagate(first, c2, v, a, params)
        return [
            box_to_ellipsoid(v),
            total.centre,
            total.shape,
            squared_radius(q1),
            quadratic_form_inverse(q1, v),
            support_function(first, np.array([0.6, -0.8])),
            workspace_constraints(first, lower, upper),
            step_p.shape,
            step_v.centre,
            next_p.centre,
            next_p.shape,
            next_v.centre,
            next_v.shape,
        ]

    function = ca.Function("elementary", inputs, build(c1, c2, v, q1, q2, a))
    values = [
        rng.normal(size=2),
        rng.normal(size=2),
        rng.uniform(0.01, 0.2, 2),
        random_shape(rng),
        random_shape(rng),
        rng.normal(scale=0.3, size=(2, 2)),
    ]
    for symbolic, numeric in zip(function(*values), build(*values), strict=True):
        np.testing.assert_allclose(to_numpy(symbolic), to_numpy(numeric), rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------------------------
# Containers, workspace, parameters
# --------------------------------------------------------------------------------------------


def test_ellipsoid_round_trips_through_json() -> None:
    ellipsoid = Ellipsoid(np.array([0.1, 0.2]), np.array([[0.03, 0.01], [0.01, 0.02]]))
    restored = Ellipsoid.from_dict(json.loads(json.dumps(ellipsoid.to_dict())))
    np.testing.assert_array_equal(restored.centre, ellipsoid.centre)
    np.testing.assert_array_equal(restored.shape, ellipsoid.shape)
    assert ellipsoid.expr().numeric().to_dict() == ellipsoid.to_dict()
    with pytest.raises(ValueError, match="expected centre"):
        Ellipsoid(np.zeros(3), np.eye(2))


def test_to_numpy_refuses_symbols() -> None:
    with pytest.raises(TypeError, match="symbolic"):
        to_numpy(ca.SX.sym("x", 2))


@pytest.mark.parametrize("seed", range(20))
def test_workspace_constraints_match_sampled_extent(seed: int) -> None:
    """``h^T c + sqrt(h^T Q h)`` is the exact extent of the ellipsoid along h (S6.1 (b))."""
    rng = np.random.default_rng(seed)
    centre, shape = rng.uniform(0.0, 0.5, 2), random_shape(rng) * 0.01
    lower, upper = np.array([-0.125, -0.125]), np.array([0.625, 0.625])
    values = to_numpy(workspace_constraints(Ellipsoid(centre, shape), lower, upper))
    extent = np.sqrt(np.diag(shape))
    expected = np.concatenate([centre + extent - upper, -(centre - extent) + lower])
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-15)
    points = sample_ellipsoid(rng, centre, shape, 200)
    if np.all(values <= 0.0):
        assert np.all((points >= lower - 1e-12) & (points <= upper + 1e-12))


def test_contains_handles_flat_and_point_shapes() -> None:
    segment = Ellipsoid(np.zeros(2), np.diag([1.0, 0.0]))
    assert contains(segment, [0.9, 0.0]) and not contains(segment, [0.9, 1e-3])
    assert not contains(segment, [1.1, 0.0])
    point = Ellipsoid(np.ones(2), np.zeros((2, 2)))
    assert contains(point, [1.0, 1.0]) and not contains(point, [1.0, 1.0 + 1e-6])


def test_reachability_params_defaults_and_validation() -> None:
    params = ReachabilityParams()
    assert (params.beta, params.l_mu, params.l_sigma, params.dt, params.horizon) == (
        2.0,
        (0.05, 0.05),
        (0.05, 0.05),
        1.0,
        4,
    )
    with pytest.raises(ValueError, match="dt"):
        ReachabilityParams(dt=0.0)
    with pytest.raises(ValueError, match="l_mu"):
        ReachabilityParams(l_mu=(-1.0, 0.05))
    with pytest.raises(ValueError, match="rows"):
        predict_horizon(np.zeros(2), np.zeros((3, 2)), lambda z: (0, 0, 0), params)
