"""Tests of the safe MPC (S6.1) and its receding-horizon fallback (S6.2)."""

from __future__ import annotations

import re
from functools import cache

import numpy as np
import pytest

from pipeline.method.ellipsoids import contains
from pipeline.method.gp import GPHyperparameters, GPPosterior
from pipeline.method.planner import (
    DIM,
    Planner,
    PlannerSpec,
    PlanResult,
    RecedingHorizon,
    rollout,
)
from pipeline.method.safety import (
    SafetyParams,
    ca_constraint,
    impact_potential,
    si_constraints,
    surrogate_constraints,
)

TOL = 1e-6  # S6.1 feasibility tolerance
ROBOT_START = np.array([0.3, 0.2])
HUMAN_START = np.array([0.3, 0.3])
N_SAMPLES = 400  # samples per ellipsoid in the Lemma 2 check
# A posterior of a human standing still near HUMAN_START (synthetic, no world needed).
HYPERPARAMETERS = GPHyperparameters(
    signal_variance=np.array([1e-2, 1e-2]),
    lengthscales=np.array([[0.2, 0.2, 1.0, 1.0], [0.2, 0.2, 1.0, 1.0]]),
    noise_variance=np.array([1e-3, 1e-3]),
)


def _posterior(n_points: int = 45, seed: int = 0, offset: float = 0.0) -> GPPosterior:
    rng = np.random.default_rng(seed)
    human = HUMAN_START + rng.uniform(-0.1, 0.1, (n_points, DIM))
    robot = ROBOT_START + rng.uniform(-0.05, 0.05, (n_points, DIM))
    outputs = offset + rng.normal(0.0, 0.003, (n_points, DIM))
    return GPPosterior(np.hstack([human, robot]), outputs, HYPERPARAMETERS)


@cache
def _planner(kind: str) -> Planner:
    safety = "ca" if kind == "ca" else "casi"
    omega_max = 0.6 if kind == "casi_06" else 0.3
    return Planner(PlannerSpec(safety, SafetyParams(omega_max)))


def _solve(kind: str, posterior: GPPosterior | None = None, human=HUMAN_START) -> PlanResult:
    planner = _planner(kind)
    gp = planner.gp.pack(posterior if posterior is not None else _posterior())
    return planner.solve(ROBOT_START, np.zeros(DIM), np.asarray(human), gp)


def test_constraint_names_unique_and_complete() -> None:
    horizon = 4
    for kind, n_human in (("ca", horizon), ("casi_06", 4 * horizon)):
        names = _planner(kind).constraint_names
        assert len(names) == len(set(names))
        expected = {f"position[t={t},{a}]" for t in range(1, 5) for a in "xy"}
        expected |= {f"velocity[t={t},{a}]" for t in range(1, 5) for a in "xy"}
        expected |= {"terminal_rest[x]", "terminal_rest[y]"}
        expected |= {f"workspace[t={t},i={i}]" for t in range(1, 5) for i in range(1, 5)}
        if kind == "ca":
            expected |= {f"ca[t={t}]" for t in range(1, 5)}
        else:
            expected |= {f"si[t={t},i={i}]" for t in range(1, 5) for i in range(1, 5)}
        assert set(names) == expected
        assert sum(bool(re.match(r"(ca|si)\[", n)) for n in names) == n_human


def _check_robot_constraints(result: PlanResult) -> None:
    assert np.all(np.abs(result.control) <= 0.03 + TOL)
    assert np.all((result.robot_position >= -0.1 - TOL) & (result.robot_position <= 0.6 + TOL))
    np.testing.assert_allclose(result.robot_velocity[-1], 0.0, atol=TOL)  # terminal rest
    positions, velocities = rollout(ROBOT_START, np.zeros(DIM), list(result.control), 1.0)
    np.testing.assert_allclose(result.robot_position, positions)
    np.testing.assert_allclose(result.robot_velocity, velocities)


def test_ca_solution_outside_every_position_ellipsoid() -> None:
    result = _solve("ca")
    assert result.feasible, result.violated
    _check_robot_constraints(result)
    for p, e_p in zip(result.robot_position, result.position_ellipsoids, strict=True):
        assert float(ca_constraint(p, e_p)) >= -TOL
        assert not contains(e_p, p, tol=-1e-6)


@pytest.mark.parametrize("kind", ["casi_06", "casi_03"])
def test_casi_solution_satisfies_surrogate_and_lemma2(kind: str) -> None:
    result = _solve(kind)
    assert result.feasible, result.violated
    _check_robot_constraints(result)
    safety = _planner(kind).spec.safety_params
    rng = np.random.default_rng(1)
    for p, v, e_p, e_v in zip(
        result.robot_position,
        result.robot_velocity,
        result.position_ellipsoids,
        result.velocity_ellipsoids,
        strict=True,
    ):
        si = si_constraints(v, e_v, safety.rho)
        values = np.asarray(surrogate_constraints(si, ca_constraint(p, e_p))).ravel()
        assert np.all(values <= TOL)
        if contains(e_p, p):
            # Lemma 2: inside E_p, every vH in E_v gives a safe impact.
            direction = rng.normal(size=(N_SAMPLES, DIM))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            radius = np.sqrt(rng.uniform(size=(N_SAMPLES, 1)))
            root = np.linalg.cholesky(e_v.shape)
            samples = e_v.centre + (radius * direction) @ root.T
            omega = impact_potential(np.broadcast_to(v, samples.shape), samples)
            assert np.all(omega <= safety.omega_max + TOL)


def test_casi_enters_an_ellipsoid_that_ca_avoids() -> None:
    ca_plan = _solve("ca")
    casi_plan = _solve("casi_06")
    assert ca_plan.feasible and casi_plan.feasible
    inside = [
        contains(e, p)
        for p, e in zip(casi_plan.robot_position, casi_plan.position_ellipsoids, strict=True)
    ]
    assert any(inside)
    assert casi_plan.objective < ca_plan.objective


def test_infeasibility_is_detected_and_named() -> None:
    # The human on top of the robot, and a GP that knows nothing there (std = signal std).
    far = GPPosterior(
        np.array([[5.0, 5.0, 5.0, 5.0]]),
        np.zeros((1, DIM)),
        GPHyperparameters(
            signal_variance=np.array([1.0, 1.0]),
            lengthscales=np.full((DIM, 4), 0.1),
            noise_variance=np.array([1e-4, 1e-4]),
        ),
    )
    result = _solve("ca", far, human=ROBOT_START)
    assert not result.feasible
    assert "ca[t=1]" in result.violated
    assert result.max_violation > TOL
    assert set(result.violated) <= set(_planner("ca").constraint_names) | {
        f"control[t={t},{a}]" for t in range(1, 5) for a in "xy"
    }


def test_gp_update_changes_only_parameter_values() -> None:
    planner = _planner("ca")
    build_time = planner.build_time
    first = _solve("ca", _posterior(seed=0))
    second = _solve("ca", _posterior(n_points=60, seed=2, offset=0.02))
    assert planner is _planner("ca") and planner.build_time == build_time
    assert not np.allclose(
        first.position_ellipsoids[1].centre, second.position_ellipsoids[1].centre
    )
    assert not np.allclose(first.control, second.control)


def test_determinism_bit_identical() -> None:
    first = _solve("casi_03")
    second = _solve("casi_03")
    assert np.array_equal(first.control, second.control)
    assert first.iterations == second.iterations
    for a, b in zip(first.position_ellipsoids, second.position_ellipsoids, strict=True):
        assert np.array_equal(a.shape, b.shape) and np.array_equal(a.centre, b.centre)


def _fake(feasible: bool, control: np.ndarray) -> PlanResult:
    positions, velocities = rollout(np.zeros(DIM), np.zeros(DIM), list(control), 1.0)
    return PlanResult(
        feasible=feasible,
        solver_status="test",
        iterations=0,
        plan_time=0.0,
        control=control,
        robot_velocity=np.array(velocities),
        robot_position=np.array(positions),
        position_ellipsoids=(),
        velocity_ellipsoids=(),
        violated=() if feasible else ("ca[t=1]",),
        max_violation=0.0 if feasible else 1.0,
    )


def test_receding_horizon_shift_and_stop() -> None:
    horizon = RecedingHorizon(4)
    junk = np.full((4, DIM), 0.5)
    control, status = horizon.step(_fake(False, junk))
    assert status == "stop" and np.array_equal(control, np.zeros(DIM))  # never the junk (S11.4)
    plan = np.array([[0.03, 0.01], [0.02, -0.01], [-0.02, 0.0], [-0.03, 0.0]])  # sums to 0
    control, status = horizon.step(_fake(True, plan))
    assert status == "feasible" and np.array_equal(control, plan[0])
    velocity = np.zeros(DIM) + control
    for k in range(1, 4):
        control, status = horizon.step(_fake(False, junk))
        assert status == "shifted" and np.array_equal(control, plan[k])
        velocity = velocity + control
        assert np.array_equal(horizon.plan[-k:], np.zeros((k, DIM)))
    np.testing.assert_allclose(velocity, 0.0, atol=1e-15)  # at rest after 3 shifts
    control, status = horizon.step(_fake(False, junk))
    assert status == "stop" and np.array_equal(control, np.zeros(DIM))
    assert np.array_equal(horizon.plan, np.zeros((4, DIM)))


def test_receding_horizon_real_plan_comes_to_rest() -> None:
    result = _solve("ca")
    horizon = RecedingHorizon(4)
    horizon.step(result)
    executed = [horizon.plan[0]]
    for _ in range(3):
        executed.append(horizon.step(_fake(False, np.zeros((4, DIM))))[0])
    _, velocities = rollout(ROBOT_START, np.zeros(DIM), executed, 1.0)
    np.testing.assert_allclose(velocities[-1], 0.0, atol=TOL)
