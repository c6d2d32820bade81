"""Trusting a record (records.checks): summary from steps and trajectory, trial folders, pairing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import records
from records import (
    Collision,
    Ellipsoid,
    Ellipsoids,
    Plan,
    Step,
    Summary,
    TrialKey,
    TrialRecord,
)
from tests.analysis import synthetic

KEY = ("env1", "indep", "casi_06", 2)


def _record(key: synthetic.Key = KEY) -> TrialRecord:
    data, _ = synthetic.make_trial(key)
    return TrialRecord.from_json(data, Path("r.json"))


def _step(i: int, status: str, time: float, inside: tuple[bool, bool], safe: bool | None) -> Step:
    """A step built field by field; ``safe`` None: no collision in it."""
    zero = np.zeros(2)
    collision = None
    if safe is not None:
        collision = Collision(
            n_substeps=3,
            first_time=0.4,
            min_distance=0.02,
            max_impact_potential=0.1 if safe else 0.9,
            max_relative_speed=0.3,
            safe=safe,
        )
    return Step(
        i=i,
        robot_position=zero,
        robot_velocity=zero,
        human_position=zero,
        human_velocity=zero,
        plan_status=status,
        solver_status="Solve_Succeeded",
        plan_time=time,
        iterations=12,
        violated=(),
        control=zero,
        plan=Plan(robot_position=np.zeros((1, 2))),
        ellipsoids=Ellipsoids(position=(Ellipsoid(zero, np.eye(2)),)),
        contained_position=inside[0],
        contained_velocity=inside[1],
        collision=collision,
    )


def test_summary_of_known_steps() -> None:
    """An oracle: four steps built here, the summary worked out by hand (S8)."""
    steps = [
        _step(0, "feasible", 0.125, (True, False), None),
        _step(1, "shifted", 0.25, (True, True), True),
        _step(2, "feasible", 0.5, (False, False), False),
        _step(3, "stop", 0.125, (True, False), False),
    ]
    summary = records.summarise(steps, 4, True, 45, 0.03, 12.5)
    assert summary == Summary(
        n_itr=4,
        reached_goal=True,
        n_collisions=3,  # steps 1, 2 and 3
        n_safe_collisions=1,  # step 1
        n_unsafe_collisions=2,
        plan_time_mean=0.25,  # (0.125 + 0.25 + 0.5 + 0.125) / 4
        feasible_share=0.5,  # steps 0 and 2; "shifted" and "stop" are not feasible
        min_distance=0.03,
        containment_position_rate=0.75,
        containment_velocity_rate=0.25,
        n_initial=45,
        wall_time_s=12.5,
    )
    empty = records.summarise([], 50, False, 45, math.nan, 1.0)
    assert (empty.n_itr, empty.reached_goal, empty.n_initial, empty.wall_time_s) == (
        50,
        False,
        45,
        1.0,
    )
    assert (empty.n_collisions, empty.n_safe_collisions, empty.n_unsafe_collisions) == (0, 0, 0)
    assert math.isnan(empty.min_distance)
    assert math.isnan(empty.plan_time_mean) and math.isnan(empty.feasible_share)
    assert math.isnan(empty.containment_position_rate)


def test_a_written_record_agrees_with_its_steps() -> None:
    assert records.record_problems(_record()) == []


N = synthetic.n_itr(*KEY)


def test_cut_steps_and_edited_summaries_are_named() -> None:
    data, _ = synthetic.make_trial(KEY)
    data["steps"] = data["steps"][:-1]
    cut = TrialRecord.from_json(data, Path("r.json"))
    assert f"summary.n_itr is {N} but the record has {N - 1} steps" in records.record_problems(cut)
    data, _ = synthetic.make_trial(KEY)
    data["summary"]["n_unsafe_collisions"] = 1
    edited = TrialRecord.from_json(data, Path("r.json"))
    assert records.record_problems(edited) == [
        "summary.n_unsafe_collisions is 1 but the steps give 0"
    ]


def _write(root: Path, key: synthetic.Key = KEY) -> Path:
    return synthetic.write_trial(root, key).parent


def test_check_trial_states(tmp_path: Path) -> None:
    key = TrialKey(*KEY)
    assert records.check_trial(tmp_path / "none", key).state == "absent"
    directory = _write(tmp_path)
    found = records.check_trial(directory, key)
    assert found.state == "ok" and found.record is not None and found.reason is None
    other = records.check_trial(directory, TrialKey("env1", "indep", "ca", 2))
    assert other.state == "invalid" and "holds the record of env1/indep/casi_06/trial_02" in str(
        other.reason
    )
    failed = tmp_path / "failed"
    failed.mkdir()
    (failed / "record.json").write_text(json.dumps(synthetic.failed_record(KEY)))
    assert records.check_trial(failed, key).state == "failed"


def _broken(tmp_path: Path, how: str) -> Path:
    directory = _write(tmp_path)
    record, trajectory = directory / "record.json", directory / "trajectory.npz"
    if how == "garbage trajectory":
        trajectory.write_bytes(b"\x00garbage")
    elif how == "no trajectory":
        trajectory.unlink()
    elif how == "short trajectory":
        with np.load(trajectory) as npz:
            arrays = {k: npz[k][:-1] if npz[k].ndim == 3 else npz[k] for k in npz.files}
        np.savez(trajectory, **arrays)  # type: ignore[arg-type]
    elif how == "moved trajectory":
        with np.load(trajectory) as npz:
            arrays = {k: npz[k] for k in npz.files}
        arrays["robot_position"] = arrays["robot_position"] + 0.01
        np.savez(trajectory, **arrays)  # type: ignore[arg-type]
    elif how == "cut steps":
        data = json.loads(record.read_text())
        data["steps"] = data["steps"][:-3]
        record.write_text(json.dumps(data))
    elif how == "no summary":
        data = json.loads(record.read_text())
        del data["summary"]
        record.write_text(json.dumps(data))
    elif how == "record is a directory":
        record.unlink()
        record.mkdir()
    elif how == "torn record":
        record.write_text(record.read_text()[:100])
    return directory


@pytest.mark.parametrize(
    ("how", "reason"),
    [
        ("garbage trajectory", "trajectory.npz: cannot be read as .npz"),
        ("no trajectory", "trajectory.npz: is missing"),
        ("short trajectory", f"trajectory.npz has {N - 1} steps, the record {N}"),
        ("moved trajectory", "robot_position[0, 0] is not steps[0].robot_position"),
        ("cut steps", f"summary.n_itr is {N} but the record has {N - 3} steps"),
        ("no summary", "key 'summary' is missing in an ok record"),
        ("record is a directory", "record.json: is a directory, not a file"),
        ("torn record", "record.json: is not valid JSON"),
    ],
)
def test_check_trial_says_why_a_record_is_not_trusted(
    tmp_path: Path, how: str, reason: str
) -> None:
    found = records.check_trial(_broken(tmp_path, how), TrialKey(*KEY))
    assert found.state == "invalid"
    assert reason in str(found.reason)
    assert str(tmp_path) in str(found.reason)


def test_a_trial_without_stored_trajectory_needs_none(tmp_path: Path) -> None:
    directory = _write(tmp_path)
    data = json.loads((directory / "record.json").read_text())
    data["config"]["loop"] = {"store_trajectory": False}
    (directory / "record.json").write_text(json.dumps(data))
    (directory / "trajectory.npz").unlink()
    assert records.check_trial(directory, TrialKey(*KEY)).state == "ok"


def test_pairing_of_the_planners_of_a_trial() -> None:
    paired = [_record(("env1", "indep", p, 2)) for p in ("ca", "casi_06", "casi_03")]
    assert records.pairing_problems(paired) == []
    other_seed = [
        *paired[:2],
        TrialRecord.from_json(
            {**synthetic.make_trial(("env1", "indep", "casi_03", 2))[0], "seed": 99}, Path("r.json")
        ),
    ]
    (problem,) = records.pairing_problems(other_seed)
    assert problem.message == (
        "env1/indep/trial_02: planners differ in seed (ca: 2, casi_03: 99, casi_06: 2)"
    )
    assert problem.keys == tuple(sorted(r.key for r in other_seed))


def test_pairing_by_dataset_digest_and_by_the_gp_fit() -> None:
    def with_gp(planner: str, digest: str | None, signal: float) -> TrialRecord:
        data, _ = synthetic.make_trial(("env1", "indep", planner, 2))
        data["gp"]["hyperparameters"]["signal_variance"] = [signal, 1.0]
        if digest is not None:
            data["gp"]["dataset_sha256"] = digest
        return TrialRecord.from_json(data, Path("r.json"))

    same = [with_gp("ca", "a" * 64, 1.0), with_gp("casi_06", "a" * 64, 2.0)]
    assert records.pairing_problems(same) == []  # the digest decides when all have one
    (problem,) = records.pairing_problems(
        [with_gp("ca", "a" * 64, 1.0), with_gp("casi_06", "b" * 64, 1.0)]
    )
    assert "differ in their gp.dataset_sha256" in problem.message
    (problem,) = records.pairing_problems([with_gp("ca", None, 1.0), with_gp("casi_06", None, 2.0)])
    assert "differ in their initial dataset (GP fit)" in problem.message


def test_config_differences_name_the_keys() -> None:
    a = {"loop": {"max_steps": 50}, "seed": 1, "results_dir": "x", "env": {"name": "env1"}}
    b = {"loop": {"max_steps": 4}, "seed": 1, "results_dir": "y", "extra": True}
    diff = records.config_differences(a, b, ignore={"results_dir"})
    assert [k for k, _, _ in diff] == ["env.name", "extra", "loop.max_steps"]
    assert records.describe_differences(diff) == (
        'env.name ("env1" -> absent), extra (absent -> true), loop.max_steps (50 -> 4)'
    )
    assert records.config_hash(a) == records.config_hash({**a, "results_dir": "elsewhere"})
    assert records.config_hash(a) != records.config_hash(b)
