"""One closed-loop trial (S7) and its record: determinism, consistency, failure handling."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pipeline import record as rec
from pipeline.config import TrialSettings
from pipeline.metrics import judge_step
from pipeline.safety import SafetyParams
from pipeline.trial import TrialOutcome, execute, run_trial

SettingsFor = Callable[..., TrialSettings]


@pytest.fixture(scope="module")
def env1_indep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, TrialOutcome]:
    """The issue's reference trials: env1 / indep / trial 0 under CA and CASI 0.6."""
    from pipeline.config import build_settings
    from tests.pipeline.conftest import compose_plain

    out = {}
    for planner in ("ca", "casi_06"):
        settings = build_settings(
            compose_plain([f"results_dir={tmp_path_factory.mktemp(planner)}", f"planner={planner}"])
        )
        out[planner] = run_trial(settings)
    return out


@pytest.mark.parametrize("planner", ["ca", "casi_06"])
def test_reference_trial_reaches_goal(env1_indep: dict[str, TrialOutcome], planner: str) -> None:
    summary = env1_indep[planner].record["summary"]
    assert summary["reached_goal"] is True
    assert summary["n_itr"] < 50
    assert summary["n_unsafe_collisions"] == 0


@pytest.mark.parametrize("planner", ["ca", "casi_06"])
def test_summary_agrees_with_steps_and_trajectory(
    env1_indep: dict[str, TrialOutcome], planner: str
) -> None:
    outcome = env1_indep[planner]
    record, traj = outcome.record, outcome.trajectory
    steps, summary = record["steps"], record["summary"]
    assert len(steps) == summary["n_itr"] == traj["human_position"].shape[0]
    assert traj["human_position"].shape[1:] == (101, 2)
    collisions = [s["collision"] for s in steps if s["collision"]]
    assert summary["n_collisions"] == len(collisions)
    assert summary["n_safe_collisions"] + summary["n_unsafe_collisions"] == len(collisions)
    # The state recorded at the start of step i+1 is the end of step i's sub-step trajectory.
    for i in range(len(steps) - 1):
        np.testing.assert_array_equal(steps[i + 1]["human_position"], traj["human_position"][i, -1])
        np.testing.assert_array_equal(steps[i + 1]["robot_position"], traj["robot_position"][i, -1])
    # The robot moves exactly as the planner's model predicts (S2.4, S6.2).
    for i, s in enumerate(steps):
        velocity = np.add(s["robot_velocity"], s["control"])
        np.testing.assert_allclose(traj["robot_velocity"][i, 1:], np.tile(velocity, (100, 1)))
        np.testing.assert_allclose(
            traj["robot_position"][i, -1], np.add(s["robot_position"], velocity), atol=1e-12
        )
    goal = np.asarray(record["config"]["robot"]["goal"])
    assert np.linalg.norm(traj["robot_position"][-1, -1] - goal) < 0.1
    assert record["gp"]["n_initial"] == summary["n_initial"] == 45
    # S3: pR never varies in the initial data, so its lengthscales stay at the start value 1.
    lengthscales = np.asarray(record["gp"]["hyperparameters"]["lengthscales"])
    np.testing.assert_array_equal(lengthscales[:, 2:], 1.0)


def test_casi_plans_enter_ellipsoids_ca_does_not(env1_indep: dict[str, TrialOutcome]) -> None:
    """CA keeps every planned position outside its position ellipsoid; CASI may enter (S5)."""

    def inside(step: dict) -> list[bool]:
        out = []
        for p, e in zip(
            step["solver_plan"]["robot_position"], step["ellipsoids"]["position"], strict=True
        ):
            d = np.subtract(p, e["centre"])
            out.append(float(d @ np.linalg.solve(e["shape"], d)) < 1.0)
        return out

    ca_steps = [s for s in env1_indep["ca"].record["steps"] if s["plan_status"] == "feasible"]
    assert ca_steps and not any(any(inside(s)) for s in ca_steps)
    casi_steps = env1_indep["casi_06"].record["steps"]
    assert any(any(inside(s)) for s in casi_steps if s["plan_status"] == "feasible")


def test_same_trial_twice_is_identical(settings_for: SettingsFor) -> None:
    settings = settings_for("human=to_robot", "planner=casi_03", "trial=3", "loop.max_steps=6")
    first, second = run_trial(settings), run_trial(settings)
    assert rec.strip_volatile(first.record) == rec.strip_volatile(second.record)
    for key, value in first.trajectory.items():
        np.testing.assert_array_equal(value, second.trajectory[key])


def test_planners_share_seed_and_initial_data(settings_for: SettingsFor) -> None:
    """S1.5: the seed derives from (env, behaviour, trial), not from the planner."""
    records = [
        run_trial(settings_for(f"planner={p}", "trial=5", "loop.max_steps=1")).record
        for p in ("ca", "casi_06", "casi_03")
    ]
    assert len({r["seed"] for r in records}) == 1
    assert all(r["gp"] == records[0]["gp"] for r in records)
    other = run_trial(settings_for("planner=ca", "trial=6", "loop.max_steps=1")).record
    assert other["seed"] != records[0]["seed"]


def test_record_on_disk_is_strict_json_with_trajectory(settings_for: SettingsFor) -> None:
    settings = settings_for("loop.max_steps=2")
    record = execute(settings)
    key = settings.key
    directory = rec.trial_dir(settings.results_dir, key.env, key.human, key.planner, key.trial)
    on_disk = json.loads((directory / rec.RECORD_FILE).read_text())
    assert on_disk["status"] == "ok"
    assert on_disk["config_hash"] == rec.config_hash(settings.config) == record["config_hash"]
    assert rec.is_done(directory, record["config_hash"])
    assert not rec.is_done(directory, "another-config")
    with np.load(directory / rec.TRAJECTORY_FILE) as data:
        assert data["human_position"].shape == (2, 101, 2)
    assert not [p for p in directory.iterdir() if p.name.endswith(".tmp")]


def test_failing_trial_leaves_failed_record(
    settings_for: SettingsFor, monkeypatch: pytest.MonkeyPatch
) -> None:
    def explode(*args: object, **kwargs: object) -> None:
        raise RuntimeError("planner exploded on purpose")

    monkeypatch.setattr("pipeline.trial.initial_dataset", explode)
    settings = settings_for("trial=2")
    record = execute(settings)
    assert record["status"] == "failed"
    key = settings.key
    directory = rec.trial_dir(settings.results_dir, key.env, key.human, key.planner, key.trial)
    on_disk = json.loads((directory / rec.RECORD_FILE).read_text())
    assert on_disk["status"] == "failed"
    assert "planner exploded on purpose" in on_disk["error"]["traceback"]
    assert on_disk["key"]["trial"] == 2 and "summary" not in on_disk
    assert not rec.is_done(directory, on_disk["config_hash"])


def _straight_line(n: int = 101) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    p_h = np.zeros((n, 2))
    p_r = np.column_stack([0.2 - 0.2 * t, np.zeros(n)])  # robot passes through the human
    v_r = np.tile([-0.2, 0.0], (n, 1))
    return {"time": t, "hp": p_h, "hv": np.zeros((n, 2)), "rp": p_r, "rv": v_r}


def test_judge_step_counts_colliding_substeps_and_impact() -> None:
    s = _straight_line()
    impact = SafetyParams(omega_max=0.3)
    event = judge_step(s["time"], s["hp"], s["hv"], s["rp"], s["rv"], 0.051, impact)
    assert event is not None
    # ||pR - pH|| = 0.2 (1 - t) < 0.051  <=>  t > 0.745: sub-steps 75..100 (no tie at 0.05).
    assert event.n_substeps == 26
    assert event.first_time == pytest.approx(0.75)
    assert event.min_distance == pytest.approx(0.0, abs=1e-12)
    assert event.max_impact_potential == pytest.approx(2.0 / 3.0 * 0.2)
    assert event.safe
    strict = SafetyParams(omega_max=0.1)
    assert not judge_step(s["time"], s["hp"], s["hv"], s["rp"], s["rv"], 0.051, strict).safe


def test_judge_step_ignores_index_zero() -> None:
    """Index 0 is the previous step's last sub-step; it must not be counted twice (S8)."""
    s = _straight_line()
    s["rp"][1:] = [0.5, 0.5]
    assert (
        judge_step(s["time"], s["hp"], s["hv"], s["rp"], s["rv"], 0.05, SafetyParams(0.3)) is None
    )


def test_results_layout(tmp_path: Path) -> None:
    assert rec.trial_dir(tmp_path, "env2", "to_robot", "ca", 7) == (
        tmp_path / "env2" / "to_robot" / "ca" / "trial_07"
    )


def test_resume_without_stored_trajectory(settings_for: SettingsFor) -> None:
    """With loop.store_trajectory=false a finished trial still counts as done, and no stale
    trajectory of an earlier run is left beside its record."""
    stored = settings_for("loop.max_steps=1")
    execute(stored)
    settings = settings_for("loop.max_steps=1", "loop.store_trajectory=false")
    record = execute(settings)
    key = settings.key
    directory = rec.trial_dir(settings.results_dir, key.env, key.human, key.planner, key.trial)
    assert not (directory / rec.TRAJECTORY_FILE).exists()
    assert rec.is_done(directory, record["config_hash"], with_trajectory=False)
    assert not rec.is_done(directory, record["config_hash"], with_trajectory=True)


def test_run_one_skips_done_trials_unless_told(settings_for: SettingsFor) -> None:
    from pipeline.run import run_one

    settings = settings_for("loop.max_steps=1", "trial=4")
    assert run_one(settings)["status"] == "ok"
    assert run_one(settings)["status"] == "skipped"
    assert run_one(settings, skip_done=False)["status"] == "ok"  # hydra.sweeper.skip_done=false
