"""One closed-loop trial (S7) and its record: determinism, consistency, failure handling."""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
import pytest

import records
from pipeline.campaign import record as rec
from pipeline.campaign.record import execute
from pipeline.loop import context as context_module
from pipeline.loop.context import TrialContext
from pipeline.loop.initial import compute_initial_model, initial_model_key
from pipeline.loop.trial import TrialOutcome, run_trial
from pipeline.method.metrics import judge_step
from pipeline.method.safety import SafetyParams
from pipeline.settings.config import TrialSettings

SettingsFor = Callable[..., TrialSettings]


@pytest.fixture(scope="module")
def env1_indep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, TrialOutcome]:
    """The issue's reference trials: env1 / indep / trial 0 under CA and CASI 0.6."""
    from pipeline.settings.config import build_settings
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
    summary = env1_indep[planner].summary
    assert summary.reached_goal is True
    assert summary.n_itr < 50
    assert summary.n_unsafe_collisions == 0


@pytest.mark.parametrize("planner", ["ca", "casi_06"])
def test_summary_agrees_with_steps_and_trajectory(
    env1_indep: dict[str, TrialOutcome], planner: str
) -> None:
    outcome = env1_indep[planner]
    steps, summary, traj = outcome.steps, outcome.summary, outcome.trajectory
    assert len(steps) == summary.n_itr == traj.n_steps
    assert traj.human_position.shape[1:] == (101, 2)
    collisions = [s.collision for s in steps if s.collision]
    assert summary.n_collisions == len(collisions)
    assert summary.n_safe_collisions + summary.n_unsafe_collisions == len(collisions)
    # The state recorded at the start of step i+1 is the end of step i's sub-step trajectory.
    for i in range(len(steps) - 1):
        np.testing.assert_array_equal(steps[i + 1].human_position, traj.human_position[i, -1])
        np.testing.assert_array_equal(steps[i + 1].robot_position, traj.robot_position[i, -1])
    # The robot moves exactly as the planner's model predicts (S2.4, S6.2).
    for i, s in enumerate(steps):
        velocity = s.robot_velocity + s.control
        np.testing.assert_allclose(traj.robot_velocity[i, 1:], np.tile(velocity, (100, 1)))
        np.testing.assert_allclose(
            traj.robot_position[i, -1], s.robot_position + velocity, atol=1e-12
        )
    goal = np.asarray((0.2, 0.5))  # conf/robot/default.yaml
    assert np.linalg.norm(traj.robot_position[-1, -1] - goal) < 0.1
    assert outcome.gp.n_initial == summary.n_initial == 45
    # S3: pR never varies in the initial data, so its lengthscales stay at the start value 1.
    np.testing.assert_array_equal(outcome.gp.hyperparameters.lengthscales[:, 2:], 1.0)


def test_casi_plans_enter_ellipsoids_ca_does_not(env1_indep: dict[str, TrialOutcome]) -> None:
    """CA keeps every planned position outside its position ellipsoid; CASI may enter (S5).

    Outside up to the feasibility tolerance of S6.1 (``C_CA = d - 1 >= -1e-6``): CA's plans often
    lie on the ellipsoid's boundary, where the last bits decide the side.
    """

    def inside(step: records.Step) -> list[bool]:
        assert step.solver_plan is not None
        return [
            e.normalised_distance(p) < 1.0 - 1e-6
            for p, e in zip(step.solver_plan.robot_position, step.ellipsoids.position, strict=True)
        ]

    ca_steps = [s for s in env1_indep["ca"].steps if s.plan_status == "feasible"]
    assert ca_steps and not any(any(inside(s)) for s in ca_steps)
    casi_steps = env1_indep["casi_06"].steps
    assert any(any(inside(s)) for s in casi_steps if s.plan_status == "feasible")


def test_same_trial_twice_is_identical(settings_for: SettingsFor) -> None:
    settings = settings_for("human=to_robot", "planner=casi_03", "trial=3", "loop.max_steps=6")
    first, second = run_trial(settings), run_trial(settings)
    assert rec.strip_volatile(rec.ok_record(settings, first).to_json()) == rec.strip_volatile(
        rec.ok_record(settings, second).to_json()
    )
    for key, value in first.trajectory.arrays.items():
        np.testing.assert_array_equal(value, second.trajectory.arrays[key])


@pytest.mark.parametrize("warm", [False, True])
def test_warm_start_starts_each_solve_from_the_shifted_stored_plan(
    settings_for: SettingsFor, monkeypatch: pytest.MonkeyPatch, warm: bool
) -> None:
    """S6.1: ``solver.warm_start`` (off by default) starts every solve after the first from the
    stored plan shifted by one with u = 0 appended; off, every solve starts from the QP."""
    from pipeline.method.planner import Planner

    guesses: list[np.ndarray | None] = []
    controls: list[np.ndarray] = []
    solve = Planner.solve

    def spy(self: Planner, *args: object, initial_guess: np.ndarray | None = None) -> object:
        guesses.append(None if initial_guess is None else np.array(initial_guess))
        result = solve(self, *args, initial_guess=initial_guess)  # type: ignore[arg-type]
        controls.append(np.array(result.control))
        return result

    monkeypatch.setattr(Planner, "solve", spy)
    outcome = run_trial(
        settings_for("planner=ca", "trial=2", "loop.max_steps=5", f"solver.warm_start={warm}")
    )
    statuses = [s.plan_status for s in outcome.steps]
    assert len(guesses) == len(statuses) >= 3
    assert guesses[0] is None  # the first solve has no earlier plan: the human-free QP
    if not warm:
        assert all(g is None for g in guesses)
        return
    stored = np.zeros((4, 2))  # the RecedingHorizon's plan, replayed from the solves
    for k in range(len(guesses) - 1):
        if statuses[k] == "feasible":
            stored = controls[k]
        else:
            stored = np.vstack([stored[1:], np.zeros((1, 2))])
        expected = np.vstack([stored[1:], np.zeros((1, 2))]).ravel()
        np.testing.assert_array_equal(guesses[k + 1], expected)
    assert not np.array_equal(guesses[1], np.zeros(8))


def test_planners_share_seed_and_initial_data(settings_for: SettingsFor) -> None:
    """S1.5: the seed derives from (env, behaviour, trial), not from the planner."""
    outcomes = [
        run_trial(settings_for(f"planner={p}", "trial=5", "loop.max_steps=1"))
        for p in ("ca", "casi_06", "casi_03")
    ]
    assert len({o.seed for o in outcomes}) == 1
    assert len({o.gp.dataset_sha256 for o in outcomes}) == 1
    fits = {records.json_text(records.codec.encode(o.gp.hyperparameters)) for o in outcomes}
    assert len(fits) == 1
    # The initial dataset's GP inputs are in the record (Fig. 4 draws them): 45 pairs
    # [pH, pR] with the robot parked at pR0, the same for every planner.
    inputs = [o.gp.initial_inputs for o in outcomes]
    assert all(x is not None and x.shape == (45, 4) for x in inputs)
    assert all(np.array_equal(x, inputs[0]) for x in inputs)
    assert np.allclose(inputs[0][:, 2:], [0.4, 0.0])  # S2.5: the robot parked at pR0
    assert np.allclose(inputs[0][[0, 15, 30], :2], [[0.3, 0.0], [0.25, 0.0], [0.35, 0.0]])
    other = run_trial(settings_for("planner=ca", "trial=6", "loop.max_steps=1"))
    assert other.seed != outcomes[0].seed
    assert other.gp.dataset_sha256 != outcomes[0].gp.dataset_sha256


def test_initial_model_is_shared_by_the_planners_and_identical(settings_for: SettingsFor) -> None:
    """S1.5: one dataset and fit per (env, behaviour, trial), identical to a recomputation."""
    ca, casi = (
        settings_for(f"planner={p}", "human=away_robot", "trial=4") for p in ("ca", "casi_03")
    )
    context = TrialContext()
    first = context.initial_model(ca)
    assert context.initial_model(casi) is first
    assert TrialContext().initial_model(casi) is not first  # each context has its own
    fresh = compute_initial_model(casi)
    for cached, computed in zip(first.data, fresh.data, strict=True):
        np.testing.assert_array_equal(cached, computed)
    assert first.hyperparameters.to_dict() == fresh.hyperparameters.to_dict()
    assert not first.data.inputs.flags.writeable  # shared: nobody may modify it in place
    # Anything else that differs gives another model: trial, behaviour, a world or GP setting.
    keys = {
        initial_model_key(settings_for(*overrides))
        for overrides in (
            ("planner=ca", "human=away_robot", "trial=4"),
            ("planner=ca", "human=away_robot", "trial=5"),
            ("planner=ca", "human=indep", "trial=4"),
            ("planner=ca", "human=away_robot", "trial=4", "world.noise_sigma=0.01"),
            ("planner=ca", "human=away_robot", "trial=4", "gp.noise_jitter=1e-4"),
            ("planner=ca", "human=away_robot", "trial=4", "seed=7"),
        )
    }
    assert len(keys) == 6


def test_context_keeps_a_bounded_number_of_initial_models(
    settings_for: SettingsFor, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A context keeps the last INITIAL_MODELS_KEPT initial models, the least recent dropped."""
    monkeypatch.setattr(context_module, "INITIAL_MODELS_KEPT", 2)
    monkeypatch.setattr(context_module, "compute_initial_model", lambda settings, policy: object())
    context = TrialContext()
    a, b, c = (settings_for("planner=ca", f"trial={t}") for t in (1, 2, 3))
    first = context.initial_model(a)
    context.initial_model(b)
    assert context.initial_model(a) is first  # a is now the most recent
    context.initial_model(c)  # drops b
    assert context.n_initial_models == 2
    assert context.initial_model(a) is first


def test_trial_with_a_shared_context_equals_a_fresh_one(settings_for: SettingsFor) -> None:
    """Sharing a context (its planners and the initial model) changes no number."""
    ca, casi = (
        settings_for(f"planner={p}", "trial=7", "loop.max_steps=4") for p in ("ca", "casi_06")
    )
    context = TrialContext()
    run_trial(ca, context=context)
    shared = run_trial(casi, context=context)  # reuses the dataset and fit of the CA trial
    fresh = run_trial(casi)  # a fresh context
    assert rec.strip_volatile(rec.ok_record(casi, shared).to_json()) == rec.strip_volatile(
        rec.ok_record(casi, fresh).to_json()
    )
    for key, value in shared.trajectory.arrays.items():
        np.testing.assert_array_equal(value, fresh.trajectory.arrays[key])


def test_record_on_disk_is_strict_json_with_trajectory(settings_for: SettingsFor) -> None:
    settings = settings_for("loop.max_steps=2")
    record = execute(settings)
    directory = rec.trial_dir(settings)
    on_disk = json.loads((directory / records.RECORD_FILE).read_text())
    assert on_disk["status"] == "ok"
    assert on_disk["config_hash"] == records.config_hash(settings.config) == record.config_hash
    assert on_disk == json.loads(records.json_text(record.to_json()))
    assert records.check_trial(directory, settings.key).state == "ok"
    # The analysis finds the initial GP inputs that Fig. 4 draws at step 0.
    from analysis.__main__ import initial_gp_inputs
    from analysis.records import load_record

    drawn = initial_gp_inputs(load_record(directory / records.RECORD_FILE))
    assert drawn is not None and drawn.shape == (45, 2)
    with np.load(directory / records.TRAJECTORY_FILE) as data:
        assert data["human_position"].shape == (2, 101, 2)
    assert not [p for p in directory.iterdir() if p.name.endswith(".tmp")]


def test_failing_trial_leaves_failed_record(
    settings_for: SettingsFor, monkeypatch: pytest.MonkeyPatch
) -> None:
    def explode(*args: object, **kwargs: object) -> None:
        raise RuntimeError("planner exploded on purpose")

    monkeypatch.setattr("pipeline.loop.initial.initial_dataset", explode)
    settings = settings_for("trial=2")
    record = execute(settings)
    assert record.status == "failed"
    directory = rec.trial_dir(settings)
    on_disk = json.loads((directory / records.RECORD_FILE).read_text())
    assert on_disk["status"] == "failed"
    assert "planner exploded on purpose" in on_disk["error"]["traceback"]
    assert on_disk["key"]["trial"] == 2 and "summary" not in on_disk
    assert records.check_trial(directory, settings.key).state == "failed"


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


def test_resume_without_stored_trajectory(settings_for: SettingsFor) -> None:
    """With loop.store_trajectory=false a finished trial still counts as done, and no stale
    trajectory of an earlier run is left beside its record."""
    stored = settings_for("loop.max_steps=1")
    execute(stored)
    settings = settings_for("loop.max_steps=1", "loop.store_trajectory=false")
    record = execute(settings)
    directory = rec.trial_dir(settings)
    assert not (directory / records.TRAJECTORY_FILE).exists()
    assert records.check_trial(directory, settings.key).state == "ok"
    assert record.config["loop"]["store_trajectory"] is False


def test_run_one_skips_done_trials_unless_told(settings_for: SettingsFor) -> None:
    from pipeline.campaign.runner import run_one

    settings = settings_for("loop.max_steps=1", "trial=4")
    assert run_one(settings)["status"] == "ok"
    assert run_one(settings)["status"] == "skipped"
    assert run_one(settings, skip_done=False)["status"] == "ok"  # hydra.sweeper.skip_done=false
