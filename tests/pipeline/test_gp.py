"""Tests of the numpy exact GP (S3) against scikit-learn and finite differences."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from numpy.typing import NDArray
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from pipeline.method.gp import (
    NOISE_JITTER,
    GPHyperparameters,
    GPPosterior,
    _squared_differences,
    fit_hyperparameters,
    log_marginal_likelihood,
    negative_log_marginal_likelihood,
)

FloatArray = NDArray[np.float64]

# Realistic data (S1.1, S2.5): pH on the human's cell-centre range, pR held at pR0 for the 45
# initial pairs, outputs ~0.05 m displacements toward the human goal plus noise.
PH_RANGE = (-0.1, 0.6)
ROBOT_START = np.array([0.4, 0.0])
HUMAN_GOAL = np.array([0.3, 0.5])
N_INITIAL = 45
STEP_LENGTH = 0.05
NOISE_STD = 0.01


def displacement(human_positions: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Smooth ~0.05 m step toward the goal plus Gaussian noise."""
    direction = HUMAN_GOAL - human_positions
    norm = np.linalg.norm(direction, axis=1, keepdims=True) + 0.1
    return STEP_LENGTH * direction / norm + NOISE_STD * rng.standard_normal(direction.shape)


def initial_data(seed: int, n: int = N_INITIAL) -> tuple[FloatArray, FloatArray]:
    """Z (n, 4) with constant pR = pR0, Y (n, 2)."""
    rng = np.random.default_rng(seed)
    human = rng.uniform(*PH_RANGE, size=(n, 2))
    inputs = np.column_stack((human, np.tile(ROBOT_START, (n, 1))))
    return inputs, displacement(human, rng)


def varying_data(seed: int, n: int) -> tuple[FloatArray, FloatArray]:
    """Z (n, 4) with pR varying too (robot-dependent outputs), Y (n, 2)."""
    rng = np.random.default_rng(seed)
    human = rng.uniform(*PH_RANGE, size=(n, 2))
    robot = rng.uniform(*PH_RANGE, size=(n, 2))
    outputs = displacement(human, rng) + 0.02 * np.tanh(3.0 * (robot - human))
    return np.column_stack((human, robot)), outputs


def reference_hyperparameters() -> GPHyperparameters:
    """Plausible fixed hyper-parameters, different per output."""
    return GPHyperparameters(
        signal_variance=np.array([0.003, 0.002]),
        lengthscales=np.array([[0.3, 0.4, 0.8, 1.2], [0.25, 0.5, 1.0, 0.9]]),
        noise_variance=np.array([1.2e-4, 9e-5]),
    )


def sklearn_posterior(
    inputs: FloatArray, target: FloatArray, hp: GPHyperparameters, j: int
) -> GaussianProcessRegressor:
    kernel = ConstantKernel(hp.signal_variance[j], "fixed") * RBF(hp.lengthscales[j], "fixed")
    model = GaussianProcessRegressor(kernel=kernel, alpha=hp.noise_variance[j], optimizer=None)
    return model.fit(inputs, target)


# ---------------------------------------------------------------------------- hyper-parameters


def test_hyperparameters_json_round_trip() -> None:
    hp = reference_hyperparameters()
    back = GPHyperparameters.from_dict(json.loads(json.dumps(hp.to_dict())))
    assert back.to_dict() == hp.to_dict()
    assert (back.n_out, back.n_in) == (2, 4)


def test_hyperparameters_are_read_only_and_validated() -> None:
    hp = reference_hyperparameters()
    with pytest.raises(ValueError):
        hp.lengthscales[0, 0] = 2.0
    with pytest.raises(ValueError, match="positive"):
        GPHyperparameters(np.array([1.0, -1.0]), np.ones((2, 4)), np.ones(2))
    with pytest.raises(ValueError, match="shape"):
        GPHyperparameters(np.ones(3), np.ones((2, 4)), np.ones(2))
    with pytest.raises(ValueError, match="keys"):
        GPHyperparameters.from_dict({"signal_variance": [1.0]})


# ---------------------------------------------------------------------------- posterior


def test_posterior_matches_sklearn() -> None:
    inputs, targets = varying_data(seed=1, n=60)
    hp = reference_hyperparameters()
    posterior = GPPosterior(inputs, targets, hp)
    query, _ = varying_data(seed=2, n=25)
    mean, std = posterior.predict(query)
    for j in range(2):
        reference_mean, reference_std = sklearn_posterior(inputs, targets[:, j], hp, j).predict(
            query, return_std=True
        )
        np.testing.assert_allclose(mean[:, j], reference_mean, rtol=0, atol=1e-10)
        np.testing.assert_allclose(std[:, j], reference_std, rtol=0, atol=1e-8)
    # The single-point methods agree with the batch.
    np.testing.assert_allclose(posterior.mean(query[3]), mean[3], rtol=1e-13)
    np.testing.assert_allclose(posterior.std(query[3]), std[3], rtol=1e-13)
    np.testing.assert_allclose(posterior.variance(query[3]), std[3] ** 2, rtol=1e-12)


def test_log_marginal_likelihood_matches_sklearn() -> None:
    inputs, targets = varying_data(seed=3, n=40)
    hp = reference_hyperparameters()
    ours = log_marginal_likelihood(inputs, targets, hp)
    for j in range(2):
        kernel = ConstantKernel(hp.signal_variance[j]) * RBF(hp.lengthscales[j]) + WhiteKernel(
            hp.noise_variance[j]
        )
        model = GaussianProcessRegressor(kernel=kernel, alpha=0.0, optimizer=None)
        model.fit(inputs, targets[:, j])
        reference = model.log_marginal_likelihood(model.kernel_.theta)
        assert ours[j] == pytest.approx(reference, abs=1e-9)


def test_mean_jacobian_matches_finite_differences() -> None:
    inputs, targets = varying_data(seed=4, n=50)
    posterior = GPPosterior(inputs, targets, reference_hyperparameters())
    z = np.array([0.21, 0.33, 0.37, 0.08])
    step = 1e-6
    numeric = np.empty((2, 4))
    for d in range(4):
        shift = np.zeros(4)
        shift[d] = step
        numeric[:, d] = (posterior.mean(z + shift) - posterior.mean(z - shift)) / (2.0 * step)
    np.testing.assert_allclose(posterior.mean_jacobian(z), numeric, rtol=1e-6, atol=1e-9)


def test_with_data_equals_posterior_from_scratch() -> None:
    inputs, targets = varying_data(seed=5, n=50)
    hp = reference_hyperparameters()
    base = GPPosterior(inputs[:45], targets[:45], hp)
    one = base.with_data(inputs[45], targets[45])  # a single pair (S7 e)
    many = one.with_data(inputs[46:], targets[46:])  # several pairs at once
    scratch = GPPosterior(inputs, targets, hp)
    assert base.n_points == 45 and one.n_points == 46 and many.n_points == 50
    np.testing.assert_allclose(many.alpha, scratch.alpha, rtol=0, atol=1e-12)
    query, _ = varying_data(seed=6, n=10)
    for z in query:
        np.testing.assert_allclose(many.mean(z), scratch.mean(z), rtol=0, atol=1e-12)
        np.testing.assert_allclose(many.std(z), scratch.std(z), rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            many.mean_jacobian(z), scratch.mean_jacobian(z), rtol=0, atol=1e-12
        )
    np.testing.assert_array_equal(one.inputs, inputs[:46])


def test_variance_floor_clamps_and_is_finite() -> None:
    inputs, targets = initial_data(seed=7)
    hp = reference_hyperparameters()
    # A floor above the prior variance makes every prediction equal to the floor.
    clamped = GPPosterior(inputs, targets, hp, variance_floor=1.0)
    np.testing.assert_array_equal(clamped.variance(inputs[0]), [1.0, 1.0])
    posterior = GPPosterior(inputs, targets, hp)
    _, std = posterior.predict(inputs)
    assert np.all(np.isfinite(std)) and np.all(std > 0.0)


def test_posterior_rejects_bad_shapes() -> None:
    inputs, targets = initial_data(seed=8)
    hp = reference_hyperparameters()
    with pytest.raises(ValueError):
        GPPosterior(inputs[:, :3], targets, hp)
    with pytest.raises(ValueError):
        GPPosterior(inputs, targets[:-1], hp)
    posterior = GPPosterior(inputs, targets, hp)
    with pytest.raises(ValueError):
        posterior.mean(np.zeros(3))
    with pytest.raises(ValueError):
        posterior.predict(np.zeros(4))


# ---------------------------------------------------------------------------- fitting


def test_gradient_matches_finite_differences() -> None:
    inputs, targets = varying_data(seed=9, n=30)
    squared_differences = _squared_differences(inputs)
    rng = np.random.default_rng(10)
    step = 1e-6
    for _ in range(3):
        log_parameters = rng.normal(loc=[-6, -1, -1, -1, -1, -8], scale=0.5)
        _, gradient = negative_log_marginal_likelihood(
            log_parameters, squared_differences, targets[:, 0]
        )
        numeric = np.empty_like(gradient)
        for i in range(log_parameters.size):
            shift = np.zeros_like(log_parameters)
            shift[i] = step
            plus, _ = negative_log_marginal_likelihood(
                log_parameters + shift, squared_differences, targets[:, 0]
            )
            minus, _ = negative_log_marginal_likelihood(
                log_parameters - shift, squared_differences, targets[:, 0]
            )
            numeric[i] = (plus - minus) / (2.0 * step)
        np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-5)


def test_fit_reaches_sklearn_optimum() -> None:
    """From the same S3 start, our optimum is at least as good as scikit-learn's."""
    inputs, targets = varying_data(seed=11, n=45)
    hp = fit_hyperparameters(inputs, targets, noise_jitter=0.0)
    ours = log_marginal_likelihood(inputs, targets, hp)
    for j in range(2):
        kernel = ConstantKernel(1.0) * RBF(np.ones(4)) + WhiteKernel(1.0)
        model = GaussianProcessRegressor(kernel=kernel, alpha=0.0, n_restarts_optimizer=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)  # sklearn's bounds may bind
            model.fit(inputs, targets[:, j])
        # Up to the optimisers' convergence tolerance (LML values here are ~130).
        assert ours[j] >= model.log_marginal_likelihood_value_ - 1e-3


def test_constant_robot_position_keeps_lengthscales_at_one() -> None:
    """S3: pR never varies in the initial data, so its lengthscales stay exactly 1.0."""
    inputs, targets = initial_data(seed=12)
    hp = fit_hyperparameters(inputs, targets)
    assert np.all(hp.lengthscales[:, 2:] == 1.0)
    assert np.all(hp.lengthscales[:, :2] != 1.0)  # the pH lengthscales did move
    # ...and a different starting lengthscale is kept exactly too.
    other = fit_hyperparameters(inputs, targets, initial_lengthscale=0.7)
    assert np.all(other.lengthscales[:, 2:] == 0.7)


def test_noise_jitter_is_added_to_the_optimum() -> None:
    inputs, targets = initial_data(seed=13)
    plain = fit_hyperparameters(inputs, targets, noise_jitter=0.0)
    jittered = fit_hyperparameters(inputs, targets)
    np.testing.assert_allclose(
        jittered.noise_variance - plain.noise_variance, NOISE_JITTER, rtol=1e-9
    )
    np.testing.assert_array_equal(jittered.lengthscales, plain.lengthscales)
    np.testing.assert_array_equal(jittered.signal_variance, plain.signal_variance)


def test_fit_survives_overflowing_line_search_points() -> None:
    """Regression: on env1/indep's initial data of default_rng(0) an L-BFGS-B trial point made
    exp() overflow and the fit raised OverflowError; it must back off and return finite values."""
    from envs2d.dataset import initial_dataset
    from envs2d.files import load_behaviour_file, load_environment_file
    from tests.pipeline.conftest import CONF_DIR

    env = load_environment_file(CONF_DIR / "env" / "env1.yaml")
    behaviour = load_behaviour_file(CONF_DIR / "human" / "indep.yaml")
    data = initial_dataset(env, behaviour, np.random.default_rng(0))
    hp = fit_hyperparameters(data.inputs, data.outputs)
    for values in (hp.signal_variance, hp.lengthscales, hp.noise_variance):
        assert np.all(np.isfinite(values)) and np.all(values > 0)
    # The fit is a maximum: the start values (all 1) have a lower log marginal likelihood.
    start = GPHyperparameters(
        signal_variance=np.ones(2), lengthscales=np.ones((2, 4)), noise_variance=np.ones(2)
    )
    assert np.all(
        log_marginal_likelihood(data.inputs, data.outputs, hp)
        > log_marginal_likelihood(data.inputs, data.outputs, start)
    )
