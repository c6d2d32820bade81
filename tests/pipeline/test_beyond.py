"""The extensions beyond the paper (docs/extensions.md): the unconstrained baseline
``planner=none`` and the noise-aware ellipsoids (``reachability.uncertainty: predictive``)."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from pipeline.loop.trial import run_trial
from pipeline.method.ellipsoids import ReachabilityParams, contains
from pipeline.method.gp import GPHyperparameters, GPPosterior
from pipeline.method.planner import DIM, Planner, PlannerSpec
from pipeline.method.safety import SafetyParams
from pipeline.settings.config import build_settings
from tests.pipeline.conftest import compose_plain

ROBOT_START = np.array([0.3, 0.2])
HUMAN_START = np.array([0.3, 0.3])
#: The noise variance fitted on the paper's datasets is of the order of the simulated Brownian
#: noise per step, 0.05^2 = 2.5e-3 (S2.4); the latent variance near the data is far smaller.
HYPERPARAMETERS = GPHyperparameters(
    signal_variance=np.array([1e-2, 2e-2]),
    lengthscales=np.array([[0.2, 0.3, 1.0, 1.0], [0.25, 0.2, 1.0, 1.0]]),
    noise_variance=np.array([2.4e-3, 2.9e-3]),
)


def _posterior(noise_variance: np.ndarray, seed: int = 0) -> GPPosterior:
    """A posterior of a human drifting upwards near HUMAN_START (synthetic, no world needed)."""
    rng = np.random.default_rng(seed)
    human = HUMAN_START + rng.uniform(-0.1, 0.1, (45, DIM))
    robot = ROBOT_START + rng.uniform(-0.05, 0.05, (45, DIM))
    outputs = np.array([0.0, 0.05]) + rng.normal(0.0, 0.05, (45, DIM))
    hp = dataclasses.replace(HYPERPARAMETERS, noise_variance=np.asarray(noise_variance))
    return GPPosterior(np.hstack([human, robot]), outputs, hp)


@cache
def _planner(safety: str, uncertainty: str = "latent") -> Planner:
    reach = ReachabilityParams(uncertainty=uncertainty)
    return Planner(PlannerSpec(safety, SafetyParams(0.6), reachability=reach))  # type: ignore[arg-type]


def _ellipsoids(
    planner: Planner, posterior: GPPosterior, x: np.ndarray, noise_free: bool = False
) -> list[np.ndarray]:
    """Every E_p^t and E_v^t of the planner at the decision ``x`` (centres and shapes); with
    ``noise_free`` the packed noise variance is set to zero (a GP cannot be fitted with none)."""
    gp = planner.gp.pack(posterior)
    if noise_free:
        block = planner.gp._blocks["noise_variance"]
        gp[block.start : block.stop] = 0.0
    parameters = planner.nlp_parameters(ROBOT_START, np.zeros(DIM), HUMAN_START, gp)
    return [np.asarray(v, dtype=float) for v in planner._ellipsoid_function(x, parameters)]


# ------------------------------------------------------------------ the unconstrained baseline


def test_the_baseline_has_no_human_rows() -> None:
    names = _planner("none").constraint_names
    assert names and not [n for n in names if n.split("[")[0] in ("ca", "si", "workspace")]
    assert set(_planner("ca").constraint_names) - set(names)  # CA has rows the baseline lacks


def test_the_baseline_plans_the_human_free_path_through_the_human() -> None:
    """Its plan is the human-free QP's, even with the human standing on its path, where CA must
    leave it; its ellipsoids are those CA would predict along the same plan."""
    posterior = _posterior(HYPERPARAMETERS.noise_variance)
    gp = _planner("none").gp.pack(posterior)
    human = ROBOT_START + np.array([0.0, 0.06])  # on the way to the goal (0.2, 0.5)
    free = _planner("none").human_free_plan(ROBOT_START, np.zeros(DIM))
    result = _planner("none").solve(ROBOT_START, np.zeros(DIM), human, gp)
    assert result.feasible
    # The same optimum as the QP (the objective is flat along x: the control weight is 0.001,
    # so IPOPT's and the QP's controls differ by up to ~1e-3 at objectives 1e-8 apart).
    parameters = _planner("none").nlp_parameters(ROBOT_START, np.zeros(DIM), human, gp)
    bound = _planner("none").spec.robot.control_bound
    optimum = float(_planner("none")._objective_function(free / bound, parameters))
    assert result.objective == pytest.approx(optimum, rel=1e-6)
    ca = _planner("ca").solve(ROBOT_START, np.zeros(DIM), human, gp)
    assert ca.objective > optimum * 1.01  # CA pays for keeping out of the ellipsoids
    # The recorded ellipsoids: the same algebra as CA's, evaluated at the baseline's plan.
    x = result.control.ravel() / _planner("none").spec.robot.control_bound
    parameters = _planner("ca").nlp_parameters(ROBOT_START, np.zeros(DIM), human, gp)
    expected = [np.asarray(v) for v in _planner("ca")._ellipsoid_function(x, parameters)]
    recorded = [*result.position_ellipsoids, *result.velocity_ellipsoids]
    for k, e in enumerate(recorded):
        np.testing.assert_allclose(e.centre, expected[2 * k].ravel(), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(e.shape, expected[2 * k + 1], rtol=1e-12, atol=1e-15)


def test_a_baseline_trial_records_its_ellipsoids(settings_for) -> None:  # type: ignore[no-untyped-def]
    settings = settings_for("planner=none", "loop.max_steps=3")
    assert settings.planner.safety == "none" and settings.judge.omega_max == 0.3
    outcome = run_trial(settings)
    assert outcome.steps
    for step in outcome.steps:
        assert step.plan_status == "feasible"
        assert len(step.ellipsoids.position) == len(step.ellipsoids.velocity) == 4
        assert all(np.all(np.linalg.eigvalsh(e.shape) > 0) for e in step.ellipsoids.position)


# ------------------------------------------------------------------ noise-aware ellipsoids


def test_noise_aware_planners_compose() -> None:
    for name in ("ca_pn", "casi_06_pn", "casi_03_pn"):
        settings = build_settings(compose_plain([f"planner={name}"]))
        assert settings.planner.reachability.uncertainty == "predictive"
        plain = build_settings(compose_plain([f"planner={name.removesuffix('_pn')}"]))
        assert plain.planner.reachability.uncertainty == "latent"
        assert dataclasses.replace(
            settings.planner, reachability=plain.planner.reachability
        ) == dataclasses.replace(plain.planner)  # nothing else differs
        assert settings.judge == plain.judge


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noise_aware_ellipsoids_contain_the_latent_ones(seed: int) -> None:
    """E^1 by construction (a larger std, the same centre); E^2..E^4 checked along random plans:
    every shape difference is positive semi-definite and the centres coincide."""
    posterior = _posterior(HYPERPARAMETERS.noise_variance, seed)
    rng = np.random.default_rng(seed)
    latent, predictive = _planner("ca"), _planner("ca", "predictive")
    for _ in range(5):
        x = rng.uniform(-1.0, 1.0, 8)
        small = _ellipsoids(latent, posterior, x)
        large = _ellipsoids(predictive, posterior, x)
        for k in range(0, len(small), 2):
            np.testing.assert_allclose(large[k], small[k], rtol=1e-12, atol=1e-15)
            gap = np.linalg.eigvalsh(large[k + 1] - small[k + 1])
            assert gap.min() >= -1e-12 * np.abs(large[k + 1]).max()
            assert gap.max() > 0.0  # strictly larger: the noise is not zero
        # Membership, sampled: points of the latent E_p^t lie in the noise-aware one.
        for k in range(0, 8, 2):
            centre, shape = small[k].ravel(), small[k + 1]
            root = np.linalg.cholesky(shape)
            for d in rng.normal(size=(50, DIM)):
                point = centre + root @ (d / np.linalg.norm(d))  # on the latent boundary
                assert contains(_as_ellipsoid(large[k], large[k + 1]), point, tol=1e-9)


def _as_ellipsoid(centre: np.ndarray, shape: np.ndarray):  # type: ignore[no-untyped-def]
    from pipeline.method.ellipsoids import Ellipsoid

    return Ellipsoid(centre=centre.ravel(), shape=shape)


def test_noise_aware_ellipsoids_equal_the_latent_ones_without_noise() -> None:
    posterior = _posterior(HYPERPARAMETERS.noise_variance)
    x = np.random.default_rng(3).uniform(-1.0, 1.0, 8)
    small = _ellipsoids(_planner("ca"), posterior, x)
    large = _ellipsoids(_planner("ca", "predictive"), posterior, x, noise_free=True)
    assert not np.array_equal(_ellipsoids(_planner("ca", "predictive"), posterior, x)[1], small[1])
    for a, b in zip(small, large, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_noise_aware_first_ellipsoid_has_the_predictive_std() -> None:
    """E_p^1 = E(pH + mu, diag(2 (beta s_j)^2)) with s_j^2 = sigma_j^2 + n_j (S4 step 1)."""
    posterior = _posterior(HYPERPARAMETERS.noise_variance)
    z = np.concatenate([HUMAN_START, ROBOT_START])
    mean, std = posterior.predict(z[None, :])
    predictive = np.sqrt(np.ravel(std) ** 2 + HYPERPARAMETERS.noise_variance)
    ellipsoids = _ellipsoids(_planner("ca", "predictive"), posterior, np.zeros(8))
    np.testing.assert_allclose(ellipsoids[0].ravel(), HUMAN_START + np.ravel(mean), rtol=1e-10)
    np.testing.assert_allclose(np.diag(ellipsoids[1]), 2 * (2.0 * predictive) ** 2, rtol=1e-8)


# ------------------------------------------------------------------ the fast robot (S13.6)

#: S5: Omega = (e + 1) ||vR - vH|| / (1/mR + 1/mH) = (2/3) ||vR - vH|| for e = 1, mR = 1, mH = 0.5.
IMPACT_PER_SPEED = 2.0 / 3.0


def _top_impact_potential_on_a_still_human(settings) -> float:  # type: ignore[no-untyped-def]
    """(2/3) max ||vR|| over a trial of the unconstrained robot: Omega against a still human."""
    speeds = np.linalg.norm(run_trial(settings).trajectory.robot_velocity, axis=-1)
    return IMPACT_PER_SPEED * float(speeds.max())


@pytest.mark.parametrize(
    ("experiment", "low", "high"), [("stress_fast", 0.6, None), ("stress", None, 0.3)]
)
def test_only_the_fast_robot_is_unsafe_by_its_own_speed(
    settings_for,  # type: ignore[no-untyped-def]
    experiment: str,
    low: float | None,
    high: float | None,
) -> None:
    """experiment=stress_fast exists to make the robot's own top speed an unsafe impact even
    at Omega_max = 0.6 (docs/method.md S13.6); under the paper's robot (experiment=stress) it
    stays below 0.3. Four steps of planner=none: it is at top speed on step 3."""
    settings = settings_for(
        f"experiment={experiment}", "planner=none", "loop.max_steps=4", "codegen.mode=off"
    )
    omega = _top_impact_potential_on_a_still_human(settings)
    assert low is None or omega > low
    assert high is None or omega < high


def test_the_fast_robot_compiles_its_own_nlp_and_the_cache_lists_it() -> None:
    """``robot.control_bound`` and ``robot.position_bounds`` are baked into the NLP (S6.1), so
    experiment=stress_fast needs libraries of its own, and ``nlp_cache build --experiment``
    lists the planners the experiment sweeps; experiment=stress reuses the paper's."""
    from pipeline.tools.nlp_cache import experiment_planners, planner_libraries

    assert experiment_planners("stress_fast") == ("none", "ca", "casi_06", "casi_03")
    assert experiment_planners("noise_aware") == ("ca_pn", "casi_06_pn", "casi_03_pn")
    small = ["gp.buffer_sizes=[]", "codegen.mode=auto"]
    keys = {
        e: [lib.key for _, lib in planner_libraries([f"experiment={e}", *small], ["ca"])]
        for e in ("stress_fast", "stress")
    }
    paper = [lib.key for _, lib in planner_libraries(small, ["ca"])]
    if not paper or paper[0] is None:
        pytest.skip("no C compiler: the libraries have no key")
    assert keys["stress"] == paper
    assert keys["stress_fast"] != paper


def test_an_experiment_without_a_planner_sweep_is_refused(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from pipeline.tools import nlp_cache

    swept = {"hydra": {"sweeper": {"params": {"env": "env1,env2"}}}}
    monkeypatch.setattr(nlp_cache, "compose_config", lambda *a, **k: swept)
    assert nlp_cache.main(["build", "--experiment", "stress"]) == 2
    error = capsys.readouterr().err
    assert "conf/experiment/stress.yaml: hydra.sweeper.params.planner = None" in error


@pytest.mark.parametrize(
    ("experiment", "reference"), [("baselines", "paper"), ("baselines_stress", "stress")]
)
def test_the_baselines_run_the_reference_grid_with_ssm_and_pfl(
    experiment: str, reference: str
) -> None:
    """ISO/TS 15066's baselines (S13.5) sweep the reference run's grid with the same axes but the
    planner's, so that every trial pairs with the reference run's trial of the same seed (S1.5),
    and nothing else of the config differs (analysis.baselines pairs them)."""
    from pipeline.settings.compose import compose_config

    mine = compose_config([f"experiment={experiment}"], with_hydra=True)
    theirs = compose_config([f"experiment={reference}"], with_hydra=True)
    params, reference_params = (dict(c["hydra"]["sweeper"]["params"]) for c in (mine, theirs))
    assert params.pop("planner") == "ssm,pfl"
    reference_params.pop("planner")
    assert params == reference_params
    for config in (mine, theirs):
        config.pop("hydra")
        config.pop("experiment_name")
    assert mine == theirs
