"""The GP under the original profile against the original's numbers (ORIGINAL 3).

What is reproducible and what is not:

* the posterior, given the original's hyper-parameters and its jitter: to rounding;
* GPy's objective and gradient (the function L-BFGS-B sees): to rounding, at GPy's own
  evaluation points;
* the optimum: where the likelihood has a well-defined maximum (the x-outputs of hmdp1/indep
  and hmdp2/avoid), to a few 1e-6 in the predictions. On the other outputs GPy's L-BFGS-B stops
  on a flat ridge, where its relative-reduction test first fires; that point moves with the last
  bits of the objective (GPy itself, run with 2 BLAS threads instead of 1, stops elsewhere:
  lengthscale 345 instead of 331 on hmdp1/indep y). There the test asserts what holds: our fit
  reaches the original's likelihood (or a better one) to within 1e-3 nats (measured: 7e-4,
  7e-6 and 1.3e-4 below it, and 0.025 above it on hmdp2/avoid y, where GPy stopped early).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.method.gp import (
    GPPosterior,
    PosteriorJitter,
    fit_hyperparameters,
    fit_hyperparameters_gpy,
    gpy_negative_log_likelihood,
    log_marginal_likelihood,
)
from tests.fidelity.fixtures import (
    ORIGINAL_JITTER,
    TAGS,
    dataset,
    load,
    original_hyperparameters,
    original_posterior,
    relative_error,
)

#: Outputs whose GPy optimum is well defined (a clear maximum, not a ridge).
WELL_POSED = (("hmdp1_indep_seed0", 0), ("hmdp2_avoid_seed30", 0))
RIDGE = tuple((tag, j) for tag in TAGS for j in (0, 1) if (tag, j) not in WELL_POSED)


def _test_points(tag: str) -> np.ndarray:
    return np.array(load(f"gp_fit_{tag}")["test_points"])


@pytest.mark.parametrize("tag", TAGS)
def test_posterior_with_original_hyperparameters(tag: str) -> None:
    """Mean, latent variance, alpha and the mean's Jacobian equal the original's (ORIGINAL 3)."""
    fit = load(f"gp_fit_{tag}")
    posterior = original_posterior(tag)
    mean, std = posterior.predict(_test_points(tag))
    for j in (0, 1):
        assert relative_error(mean[:, j], np.array(fit["posterior_mean_gpy"])[:, j]) < 1e-9
        assert relative_error(std[:, j] ** 2, np.array(fit["latent_variance_gpy"])[:, j]) < 1e-9
        assert relative_error(posterior.alpha[j], np.array(fit["alpha_woodbury_vector"])[:, j]) < (
            1e-9
        )
    jacobian = np.array([posterior.mean_jacobian(z) for z in _test_points(tag)])
    expected = np.array(fit["jacobian_mean_casadi"])
    assert relative_error(jacobian[:, :, :2], expected[:, :, :2]) < 1e-8


def test_single_jitter_differs_from_the_original_only_slightly() -> None:
    """The corrected posterior (no extra jitter) moves the variance by the 1e-8 only."""
    z, y = dataset("hmdp1_indep_seed0")
    points = _test_points("hmdp1_indep_seed0")
    original = original_posterior("hmdp1_indep_seed0").predict(points)
    single = GPPosterior(z, y, original_hyperparameters("hmdp1_indep_seed0")).predict(points)
    assert 0.0 < relative_error(single[1] ** 2, original[1] ** 2) < 1e-4


def test_update_jitter_is_applied_after_an_update_only() -> None:
    """ORIGINAL 3: after an online update the variance's factor carries 1e-5 more noise."""
    posterior = original_posterior("hmdp1_indep_seed0")
    assert posterior.jitter == ORIGINAL_JITTER
    updated = posterior.with_data(np.array([0.3, 0.1, 0.4, 0.0]), np.array([0.0, 0.1]))
    assert updated.jitter == PosteriorJitter(1e-8, 1e-5, 1e-5)
    noise = posterior.hyperparameters.noise_variance[0]
    k = updated.variance_cholesky[0] @ updated.variance_cholesky[0].T
    m = updated.cholesky[0] @ updated.cholesky[0].T
    np.testing.assert_allclose(np.diag(k - m), 1e-5 - 1e-8, rtol=1e-6)
    assert noise > 0.0


@pytest.mark.parametrize("tag", TAGS)
@pytest.mark.parametrize("output", [0, 1])
def test_gpy_objective_equals_gpys_own(tag: str, output: int) -> None:
    """The objective and gradient L-BFGS-B sees equal GPy 1.10's at its own evaluations."""
    z, y = dataset(tag)
    trace = load("gpy_objective_trace_all")["datasets"][tag][output]["evaluations"]
    assert len(trace) >= 10
    for evaluation in trace:
        value, gradient, _ = gpy_negative_log_likelihood(np.array(evaluation["x"]), z, y[:, output])
        assert value == pytest.approx(evaluation["objective"], rel=1e-6)
        assert relative_error(gradient, np.array(evaluation["gradient"])) < 1e-6


@pytest.fixture(scope="module")
def gpy_fits() -> dict[str, GPPosterior]:
    out = {}
    for tag in TAGS:
        z, y = dataset(tag)
        out[tag] = GPPosterior(z, y, fit_hyperparameters_gpy(z, y), jitter=ORIGINAL_JITTER)
    return out


@pytest.mark.parametrize(("tag", "output"), WELL_POSED)
def test_gpy_fit_reaches_the_original_optimum(
    gpy_fits: dict[str, GPPosterior], tag: str, output: int
) -> None:
    """Where the likelihood has a clear maximum, the predictions agree to a few 1e-6."""
    fit = load(f"gp_fit_{tag}")
    mean, std = gpy_fits[tag].predict(_test_points(tag))
    assert relative_error(mean[:, output], np.array(fit["posterior_mean_gpy"])[:, output]) < 5e-6
    assert relative_error(std[:, output] ** 2, np.array(fit["latent_variance_gpy"])[:, output]) < (
        5e-6
    )
    lengthscales = gpy_fits[tag].hyperparameters.lengthscales[output]
    expected = fit["hyperparameters"][output]["lengthscales"]
    np.testing.assert_allclose(lengthscales, expected, rtol=1e-4)


@pytest.mark.parametrize(("tag", "output"), RIDGE)
def test_gpy_fit_on_a_ridge_reaches_the_original_likelihood(
    gpy_fits: dict[str, GPPosterior], tag: str, output: int
) -> None:
    """On a likelihood ridge the stopping point differs, the likelihood reached does not."""
    z, y = dataset(tag)
    fitted = gpy_fits[tag].hyperparameters
    fitted_log_likelihood = -gpy_negative_log_likelihood(
        _optimizer_array(fitted, output), z, y[:, output]
    )[0]
    original_log_likelihood = -load(f"gp_fit_{tag}")["hyperparameters"][output]["optimizer_f_opt"]
    assert fitted_log_likelihood > original_log_likelihood - 1e-3
    # The pR lengthscales get no gradient in the original either (S3): exactly 1.
    np.testing.assert_array_equal(fitted.lengthscales[output, 2:], [1.0, 1.0])


def _optimizer_array(hyperparameters: object, output: int) -> np.ndarray:
    """GPy's optimiser array of the fitted parameters (noise before the +1e-5)."""
    hp = hyperparameters
    theta = np.concatenate(
        (
            [hp.signal_variance[output]],  # type: ignore[attr-defined]
            hp.lengthscales[output],  # type: ignore[attr-defined]
            [hp.noise_variance[output] - 1e-5],  # type: ignore[attr-defined]
        )
    )
    return np.log(np.expm1(theta))


def test_our_fit_lands_elsewhere_on_two_datasets() -> None:
    """The corrected fit (S3) is not the original's procedure: its optimum on hmdp1/to_robot x
    and hmdp2/avoid y differs (the difference ORIGINAL 3 predicts), while both are maxima of
    the same likelihood."""
    for tag, output in (("hmdp1_move_to_seed60", 0), ("hmdp2_avoid_seed30", 1)):
        z, y = dataset(tag)
        ours = fit_hyperparameters(z, y)
        original = original_hyperparameters(tag)
        assert not np.allclose(ours.lengthscales[output], original.lengthscales[output], rtol=0.1)
        assert np.all(log_marginal_likelihood(z, y, ours) > -np.inf)
