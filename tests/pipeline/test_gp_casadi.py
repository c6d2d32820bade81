"""Tests of the CasADi GP (S3): same posterior as the numpy GP, data as NLP parameters."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from numpy.typing import NDArray
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from pipeline.method.gp import GPHyperparameters, GPPosterior, fit_hyperparameters
from pipeline.method.gp_casadi import CasadiGP

FloatArray = NDArray[np.float64]

# Realistic data (S1.1, S2.5): 45 initial pairs with pR held at pR0, then pairs where the robot
# has moved (the closed loop of S7), outputs ~0.05 m displacements.
PH_RANGE = (-0.1, 0.6)
ROBOT_START = np.array([0.4, 0.0])
HUMAN_GOAL = np.array([0.3, 0.5])
N_INITIAL = 45
MAX_POINTS = 100


def dataset(seed: int, n_initial: int = N_INITIAL, n_moved: int = 20) -> tuple[FloatArray, ...]:
    """Z (n, 4), Y (n, 2): the first ``n_initial`` rows with constant pR, then varying pR."""
    rng = np.random.default_rng(seed)
    n = n_initial + n_moved
    human = rng.uniform(*PH_RANGE, size=(n, 2))
    robot = np.tile(ROBOT_START, (n, 1))
    robot[n_initial:] = rng.uniform(*PH_RANGE, size=(n_moved, 2))
    direction = HUMAN_GOAL - human
    step = 0.05 * direction / (np.linalg.norm(direction, axis=1, keepdims=True) + 0.1)
    outputs = step + 0.02 * np.tanh(3.0 * (robot - human)) + 0.01 * rng.standard_normal((n, 2))
    return np.column_stack((human, robot)), outputs


def hyperparameters() -> GPHyperparameters:
    return GPHyperparameters(
        signal_variance=np.array([0.003, 0.002]),
        lengthscales=np.array([[0.3, 0.4, 0.8, 1.2], [0.25, 0.5, 1.0, 0.9]]),
        noise_variance=np.array([1.2e-4, 9e-5]),
    )


def query_points(seed: int, n: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.15, 0.65, size=(n, 4))


@pytest.fixture(scope="module")
def posterior() -> GPPosterior:
    inputs, targets = dataset(seed=0)
    return GPPosterior(inputs, targets, hyperparameters())


@pytest.fixture(scope="module")
def casadi_gp() -> CasadiGP:
    return CasadiGP(MAX_POINTS)


def test_matches_numpy_gp(posterior: GPPosterior, casadi_gp: CasadiGP) -> None:
    parameters = casadi_gp.pack(posterior)
    for z in query_points(seed=1, n=20):
        mean, std, jacobian = casadi_gp.evaluate(z, parameters)
        np.testing.assert_allclose(mean, posterior.mean(z), rtol=0, atol=1e-12)
        np.testing.assert_allclose(std, posterior.std(z), rtol=0, atol=1e-10)
        np.testing.assert_allclose(jacobian, posterior.mean_jacobian(z)[:, :2], rtol=0, atol=1e-10)


def test_matches_sklearn(posterior: GPPosterior, casadi_gp: CasadiGP) -> None:
    parameters = casadi_gp.pack(posterior)
    hp = posterior.hyperparameters
    query = query_points(seed=2, n=10)
    ours = np.array([casadi_gp.evaluate(z, parameters)[:2] for z in query])  # (m, 2, n_out)
    for j in range(2):
        kernel = ConstantKernel(hp.signal_variance[j], "fixed") * RBF(hp.lengthscales[j], "fixed")
        model = GaussianProcessRegressor(kernel=kernel, alpha=hp.noise_variance[j], optimizer=None)
        model.fit(posterior.inputs, posterior.targets[:, j])
        mean, std = model.predict(query, return_std=True)
        np.testing.assert_allclose(ours[:, 0, j], mean, rtol=0, atol=1e-10)
        np.testing.assert_allclose(ours[:, 1, j], std, rtol=0, atol=1e-8)


def test_jacobian_matches_finite_differences(posterior: GPPosterior, casadi_gp: CasadiGP) -> None:
    parameters = casadi_gp.pack(posterior)
    step = 1e-6
    for z in query_points(seed=3, n=5):
        numeric = np.empty((2, 2))
        for d in range(2):
            shift = np.zeros(4)
            shift[d] = step
            plus = casadi_gp.evaluate(z + shift, parameters)[0]
            minus = casadi_gp.evaluate(z - shift, parameters)[0]
            numeric[:, d] = (plus - minus) / (2.0 * step)
        np.testing.assert_allclose(casadi_gp.evaluate(z, parameters)[2], numeric, atol=1e-9)


def test_jacobian_matches_casadi_ad(posterior: GPPosterior, casadi_gp: CasadiGP) -> None:
    """The analytic d mu / d pH equals CasADi's own derivative of the mean expression."""
    z = ca.SX.sym("z", 4)
    p = ca.SX.sym("p", casadi_gp.n_parameters)
    prediction = casadi_gp.predict(p, z)
    automatic = ca.Function("ad", [z, p], [ca.jacobian(prediction.mean, z)[:, :2]])
    parameters = casadi_gp.pack(posterior)
    for point in query_points(seed=4, n=5):
        np.testing.assert_allclose(
            casadi_gp.evaluate(point, parameters)[2],
            np.asarray(automatic(point, parameters)),
            rtol=1e-12,
            atol=1e-15,
        )


def test_padding_contributes_exactly_nothing(posterior: GPPosterior) -> None:
    tight = CasadiGP(posterior.n_points)
    padded = CasadiGP(posterior.n_points + 37)
    tight_parameters = tight.pack(posterior)
    padded_parameters = padded.pack(posterior)
    assert padded.n_parameters > tight.n_parameters
    for z in query_points(seed=5, n=10):
        for a, b in zip(
            tight.evaluate(z, tight_parameters),
            padded.evaluate(z, padded_parameters),
            strict=True,
        ):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_too_many_points_is_an_error(posterior: GPPosterior) -> None:
    with pytest.raises(ValueError, match="max_points"):
        CasadiGP(posterior.n_points - 1).pack(posterior)


def test_one_function_follows_posterior_updates(casadi_gp: CasadiGP) -> None:
    """S3: a function built once tracks the posterior through parameter values only."""
    inputs, targets = dataset(seed=6, n_moved=40)
    hp = fit_hyperparameters(inputs[:N_INITIAL], targets[:N_INITIAL])
    assert np.all(hp.lengthscales[:, 2:] == 1.0)  # S3: pR constant in the initial data
    current = GPPosterior(inputs[:N_INITIAL], targets[:N_INITIAL], hp)
    function = casadi_gp.function
    query = query_points(seed=7, n=3)
    for k in range(N_INITIAL, inputs.shape[0] + 1, 10):
        if k > current.n_points:
            current = current.with_data(inputs[current.n_points : k], targets[current.n_points : k])
        parameters = casadi_gp.pack(current)
        for z in query:
            mean, std, jacobian = function(z, parameters)
            np.testing.assert_allclose(np.asarray(mean).ravel(), current.mean(z), atol=1e-12)
            np.testing.assert_allclose(np.asarray(std).ravel(), current.std(z), atol=1e-10)
            np.testing.assert_allclose(
                np.asarray(jacobian), current.mean_jacobian(z)[:, :2], atol=1e-10
            )
    assert casadi_gp.function is function


def _numeric_outputs(function: ca.Function, z: FloatArray, parameters: FloatArray) -> list:
    return [np.asarray(out) for out in function(z, parameters)]


def test_sx_and_mx_agree(posterior: GPPosterior, casadi_gp: CasadiGP) -> None:
    parameters = casadi_gp.pack(posterior)
    z = query_points(seed=8, n=1)[0]
    p_sx = ca.SX.sym("p", casadi_gp.n_parameters)
    x_sx = ca.SX.sym("x", 4)
    sx = casadi_gp.predict(p_sx, x_sx)
    p_mx = ca.MX.sym("p", casadi_gp.n_parameters)
    x_mx = ca.MX.sym("x", 4)
    mx = casadi_gp.predict(p_mx, x_mx)
    sx_function = ca.Function("f_sx", [x_sx, p_sx], [sx.mean, sx.std, sx.mean_jacobian_position])
    mx_function = ca.Function("f_mx", [x_mx, p_mx], [mx.mean, mx.std, mx.mean_jacobian_position])
    for a, b in zip(
        _numeric_outputs(sx_function, z, parameters),
        _numeric_outputs(mx_function, z, parameters),
        strict=True,
    ):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-16)


def test_predict_accepts_numbers_and_checks_types(
    posterior: GPPosterior, casadi_gp: CasadiGP
) -> None:
    parameters = casadi_gp.pack(posterior)
    z = query_points(seed=9, n=1)[0]
    p = ca.MX.sym("p", casadi_gp.n_parameters)
    numeric_z = casadi_gp.predict(p, z)  # z as numbers, e.g. a fixed start point
    function = ca.Function("f", [p], [numeric_z.mean])
    np.testing.assert_allclose(np.asarray(function(parameters)).ravel(), posterior.mean(z))
    with pytest.raises(TypeError):
        casadi_gp.predict(p, ca.SX.sym("z", 4))
    with pytest.raises(ValueError):
        casadi_gp.predict(p, ca.MX.sym("z", 3))
    with pytest.raises(TypeError):
        casadi_gp.predict(parameters, z)


def test_pack_layout(posterior: GPPosterior, casadi_gp: CasadiGP) -> None:
    parameters = casadi_gp.pack(posterior)
    assert parameters.shape == (casadi_gp.n_parameters,)
    m = MAX_POINTS
    assert casadi_gp.n_parameters == m + 4 * m + 2 * m + 2 * m * (m + 1) // 2 + 2 + 8 + 2
    mask = parameters[:m]
    np.testing.assert_array_equal(mask, np.r_[np.ones(posterior.n_points), np.zeros(m - 65)])
