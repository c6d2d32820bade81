"""The sweep end to end (S1.5, S9): real Hydra multiruns of the tiny experiment in subprocesses.

The tiny experiment (conf/experiment/tiny.yaml) is env1 x indep x {ca, casi_06} x 2 trials of
3 closed-loop steps each: real trials, only short.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from envs2d.dataset import initial_dataset
from envs2d.grid import Grid
from envs2d.mdp import solve_policy
from pipeline.campaign import record as rec
from pipeline.campaign.status import sweep_status
from pipeline.loop.context import TrialContext
from pipeline.loop.seeds import trial_generators, trial_seed
from pipeline.loop.trial import run_trial
from pipeline.settings.config import TrialSettings, build_settings
from records import (
    BOOKKEEPING_KEYS,
    LOCK_FILE,
    RECORD_FILE,
    RUNNING_FILE,
    STATUS_FAILED,
    STATUS_OK,
    TrialKey,
    json_text,
    trial_dir,
)
from tests.pipeline.conftest import CONF_DIR, compose_plain
from tests.pipeline.sweeping import (
    SWEEP_TIMEOUT_S,
    TINY_KEYS,
    assert_all_ok,
    manifest_keys,
    read_records,
    record_paths,
    run_command,
    run_sweep,
    summary,
    sweep_command,
    sweep_env,
    trial_command,
)

BASE_SEED = 2021  # conf/config.yaml


def _identity(path: Path) -> tuple[int, int, str]:
    """What changes if a record is rewritten: inode, mtime and the trial's start time."""
    stat = path.stat()
    return stat.st_ino, stat.st_mtime_ns, json.loads(path.read_text())["provenance"]["started_at"]


def _compose_settings(*overrides: str) -> TrialSettings:
    """Settings of one trial of the tiny experiment, as ``hydra.compose`` builds them."""
    return build_settings(compose_plain(["experiment=tiny", *overrides]))


# ---------------------------------------------------------------------------- end to end


def test_tiny_sweep_writes_one_ok_record_per_trial(tiny_sweep: tuple[Path, str]) -> None:
    results, _ = tiny_sweep
    records = assert_all_ok(results, TINY_KEYS)
    assert sorted(manifest_keys(results)) == sorted(TINY_KEYS)
    s = summary(results)
    assert (s["n_trials"], s["n_ok"], s["n_failed"], s["n_run"]) == (4, 4, 0, 4)
    assert s["failures"] == []
    for record in records.values():
        assert record["key"]["experiment"] == "tiny"
        assert record["summary"]["n_itr"] <= 3  # loop.max_steps of the tiny experiment
        assert len(record["steps"]) == record["summary"]["n_itr"]


def test_sweep_prints_progress_but_not_the_launchers_per_job_lines(
    tiny_sweep: tuple[Path, str],
) -> None:
    _, stdout = tiny_sweep
    assert "tiny: 4 trials (0 already done), 4 to run on 2 workers" in stdout
    assert "progress: trials 4/4 (100%) in " in stdout
    assert "(4 ok, 0 failed)" in stdout
    assert "tiny finished in " in stdout and ": ran 4 trials (4 ok, 0 failed)" in stdout
    # The joblib launcher's INFO lines ("Joblib.Parallel(...)", "#0 : env=...") are silenced
    # by conf/hydra/hydra_logging/sweep.yaml.
    assert "Joblib.Parallel" not in stdout
    assert "#0 :" not in stdout


def test_status_of_a_finished_sweep(tiny_sweep: tuple[Path, str]) -> None:
    results, _ = tiny_sweep
    proc = subprocess.run(
        [sys.executable, "-m", "pipeline.campaign.status", str(results), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    data = json.loads(proc.stdout)
    assert data["finished"] is True
    assert data["total"] == {"ok": 4, "failed": 0, "pending": 0, "missing": 0, "unreadable": 0}
    assert data["per_planner"]["ca"]["ok"] == data["per_planner"]["casi_06"]["ok"] == 2


def test_rerun_of_a_complete_sweep_recomputes_nothing(
    tiny_sweep: tuple[Path, str], tmp_path: Path
) -> None:
    results, _ = tiny_sweep
    copy = tmp_path / "results"
    # Work on a copy: the module's sweep stays read only for the other tests.
    shutil.copytree(results, copy)
    before = {p.relative_to(results): _identity(p)[2] for p in record_paths(results)}
    proc = run_sweep(copy, cwd=tmp_path)
    s = summary(copy)
    assert (s["n_already_done"], s["n_run"]) == (4, 0), proc.stdout
    after = {p.relative_to(copy): _identity(p)[2] for p in record_paths(copy)}
    assert after == before


# ---------------------------------------------------------------------------- kill and resume


def _wait_for_records(results: Path, proc: subprocess.Popen[bytes], at_least: int) -> int:
    deadline = time.monotonic() + SWEEP_TIMEOUT_S
    while time.monotonic() < deadline:
        n = len(record_paths(results))
        if n >= at_least:
            return n
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended (exit {proc.returncode}) with {n} records")
        time.sleep(0.02)
    raise AssertionError("no records appeared in time")


def test_kill_and_resume(tmp_path: Path) -> None:
    results = tmp_path / "results"
    # Six trials of 10 steps on two workers, one job per batch: seconds of work in all.
    overrides = (
        "trial=range(0,3)",
        "loop.max_steps=10",
        "hydra.launcher.n_jobs=2",
        "hydra.sweeper.max_batch_size=2",
    )
    expected = [("env1", "indep", p, t) for p in ("ca", "casi_06") for t in range(3)]
    proc = subprocess.Popen(
        sweep_command(results, *overrides),
        cwd=tmp_path,
        env=sweep_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own process group: the kill takes the workers too
    )
    try:
        _wait_for_records(results, proc, at_least=2)
        running = sweep_status(results)  # read while the sweep runs
        assert not running.finished
        assert running.counts()["failed"] == 0
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    done_at_kill = {p: _identity(p) for p in record_paths(results)}
    n_done = len(done_at_kill)
    assert 0 < n_done < len(expected), "the kill must land mid-sweep"
    for path in done_at_kill:  # none corrupt: every record present is complete
        assert json.loads(path.read_text())["status"] == STATUS_OK

    interrupted = sweep_status(results)
    assert interrupted.counts()["ok"] == n_done
    assert interrupted.counts()["pending"] == len(expected) - n_done
    # The killed sweep's lock file still names it, but nobody holds the lock any more; the
    # trials it was running (if the kill came mid-batch) left their markers.
    assert json.loads((results / LOCK_FILE).read_text())["pid"] == proc.pid
    left = interrupted.leftovers
    assert all(p.name == RUNNING_FILE or p.name.endswith(".tmp") for p in left), left

    again = run_sweep(results, *overrides, cwd=tmp_path)
    assert f"took over the stale lock of pid {proc.pid} on " in again.stdout
    assert (f"removed {len(left)} file(s) left by a run that was killed" in again.stdout) == bool(
        left
    )
    assert not (results / LOCK_FILE).exists()
    assert sweep_status(results).leftovers == ()
    assert_all_ok(results, expected)
    s = summary(results)
    assert (s["n_already_done"], s["n_run"], s["n_ok"]) == (
        n_done,
        len(expected) - n_done,
        len(expected) - n_done,
    )
    for path, identity in done_at_kill.items():  # finished trials were not recomputed
        assert _identity(path) == identity
    assert sweep_status(results).complete


# ---------------------------------------------------------------------------- failures


BROKEN_PLANNER = """\
# @package _global_
# CA with an option IPOPT rejects when the solver is built: passes pre-flight, fails at run time.
planner:
  name: ca_badsolver
  label: CA (bad solver)
  safety: ca
  omega_max: null
  omega_max_judged: 0.3
solver:
  ipopt:
    not_an_ipopt_option: 1
"""


def test_failing_trial_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    conf = tmp_path / "conf"
    (conf / "planner").mkdir(parents=True)
    planner_file = conf / "planner" / "ca_badsolver.yaml"
    planner_file.write_text(BROKEN_PLANNER)
    results = tmp_path / "results"
    overrides = ("planner=ca,ca_badsolver", f"hydra.searchpath=[file://{conf}]")
    proc = run_sweep(results, *overrides, cwd=tmp_path, check=False)
    assert proc.returncode == 1, proc.stderr  # any failed trial: non-zero, after the summary
    assert "FAILED env1/indep/ca_badsolver/trial_00" in proc.stdout
    assert "2 trial(s) failed; rerun the same command" in proc.stdout

    records = read_records(results)
    assert len(records) == 4
    for t in (0, 1):
        assert records[("env1", "indep", "ca", t)]["status"] == STATUS_OK
        failed = records[("env1", "indep", "ca_badsolver", t)]
        assert failed["status"] == STATUS_FAILED
        assert "not_an_ipopt_option" in failed["error"]["message"]
        assert failed["error"]["traceback"].startswith("Traceback (most recent call last)")
        assert "summary" not in failed
    s = summary(results)
    assert (s["n_ok"], s["n_failed"]) == (2, 2)
    assert sorted((f["planner"], f["trial"]) for f in s["failures"]) == [
        ("ca_badsolver", 0),
        ("ca_badsolver", 1),
    ]
    status = sweep_status(results)
    assert [t.label for t in status.failures] == [
        "env1/indep/ca_badsolver/trial_00",
        "env1/indep/ca_badsolver/trial_01",
    ]
    ok_before = {
        t: _identity(trial_dir(results, TrialKey("env1", "indep", "ca", t)) / RECORD_FILE)
        for t in (0, 1)
    }

    # Fix the file and rerun the same command: only the failed trials run again.
    planner_file.write_text(BROKEN_PLANNER.replace("    not_an_ipopt_option: 1\n", "    {}\n"))
    run_sweep(results, *overrides, cwd=tmp_path)
    s = summary(results)
    assert (s["n_already_done"], s["n_run"], s["n_ok"], s["n_failed"]) == (2, 2, 2, 0)
    assert all(r["status"] == STATUS_OK for r in read_records(results).values())
    for t, identity in ok_before.items():
        assert _identity(trial_dir(results, TrialKey("env1", "indep", "ca", t)) / RECORD_FILE) == (
            identity
        )


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("env=nope", "nope"),
        ("planner=nope", "nope"),
        ("human=nope", "nope"),
        ("planner.omega_max=-1", "omega_max"),
        ("trial=30", "trial"),
        ("loop.max_steps=-5", "loop.max_steps"),
        ("loop.max_steps=0", "loop.max_steps"),
        ("results_dir=", "results_dir"),
        ("hydra.sweeper.max_batch_size=-1", "hydra.sweeper.max_batch_size"),
        ("hydra.sweeper.max_batch_size=0", "hydra.sweeper.max_batch_size"),
        ("hydra.launcher.n_jobs=0", "hydra.launcher.n_jobs"),
        ("planner.name=/some/absolute/path", "planner.name"),
        ("env.name=../../../escaped", "env.name"),
        ("experiment_name=a/b", "experiment_name"),
    ],
)
def test_bad_override_fails_before_any_trial(tmp_path: Path, override: str, named: str) -> None:
    results = tmp_path / "results"
    proc = run_sweep(results, override, cwd=tmp_path, check=False)
    # The message is the whole error output: at most 3 lines, exit 2, naming key and value,
    # and blaming the command line, where the value came from.
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert 1 <= len(lines) <= 3, proc.stderr
    assert lines[0].startswith("error: command line")
    assert "Traceback" not in proc.stderr
    assert named in proc.stderr
    value = override.split("=", 1)[1]
    assert value in proc.stderr
    # No trial started: no trial directory, no manifest (pre-flight comes first), and nothing
    # anywhere else: the test's folder holds only what it held.
    assert not results.exists() or sorted(p.name for p in results.iterdir()) in ([], [".hydra"])
    assert sorted(p.name for p in tmp_path.iterdir()) in ([], ["results"])


def test_dry_run_validates_and_writes_the_manifest_only(tmp_path: Path) -> None:
    results = tmp_path / "results"
    proc = run_sweep(results, "hydra.sweeper.dry_run=true", cwd=tmp_path)
    assert "dry run of tiny: all 4 jobs are valid; 4 would run, 0 are done" in proc.stdout
    assert sorted(manifest_keys(results)) == sorted(TINY_KEYS)
    assert not any(results.glob("env*"))
    assert sweep_status(results).counts()["pending"] == 4


# ---------------------------------------------------------------------------- no state leaks


def _comparable(record: dict[str, Any]) -> Any:
    """A record without timings, provenance and where it was written (``results_dir``)."""
    plain = rec.strip_volatile(json.loads(json_text(record)))
    plain["config"] = {k: v for k, v in plain["config"].items() if k not in BOOKKEEPING_KEYS}
    return plain


def test_no_state_leaks_between_trials_of_one_process(tmp_path: Path) -> None:
    a = _compose_settings("planner=casi_06", "trial=0", f"results_dir={tmp_path}")
    b = _compose_settings("planner=ca", "trial=1", "human=to_robot", f"results_dir={tmp_path}")
    context = TrialContext()  # as a worker's: planners and initial models shared
    first = run_trial(a, context=context)
    run_trial(b, context=context)
    again = run_trial(a, context=context)
    assert _comparable(rec.ok_record(a, first).to_json()) == _comparable(
        rec.ok_record(a, again).to_json()
    )
    for k, array in first.trajectory.arrays.items():
        np.testing.assert_array_equal(array, again.trajectory.arrays[k])


def test_record_of_a_reused_worker_equals_a_fresh_process(
    tiny_sweep: tuple[Path, str], tmp_path: Path
) -> None:
    results, _ = tiny_sweep
    records = read_records(results)
    # Two workers, four jobs: the last job to start ran in a worker that had run another one.
    key = max(records, key=lambda k: records[k]["provenance"]["started_at"])
    fresh = tmp_path / "fresh"
    env, human, planner, trial = key
    proc = run_command(
        trial_command(
            fresh, f"env={env}", f"human={human}", f"planner={planner}", f"trial={trial}"
        ),
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    single = read_records(fresh)[key]
    assert _comparable(single) == _comparable(records[key])


# ---------------------------------------------------------------------------- paired seeds


def test_planners_of_a_condition_are_paired(tiny_sweep: tuple[Path, str]) -> None:
    results, _ = tiny_sweep
    records = read_records(results)
    for trial in (0, 1):
        ca = records[("env1", "indep", "ca", trial)]
        casi = records[("env1", "indep", "casi_06", trial)]
        assert ca["seed"] == casi["seed"] == trial_seed(BASE_SEED, "env1", "indep", trial)
        assert ca["gp"] == casi["gp"]  # same initial dataset -> same fitted hyper-parameters
    assert (
        records[("env1", "indep", "ca", 0)]["seed"] != records[("env1", "indep", "ca", 1)]["seed"]
    )


def test_initial_dataset_is_shared_by_the_planners() -> None:
    datasets = []
    for planner in ("ca", "casi_06", "casi_03"):
        s = _compose_settings(f"planner={planner}", "trial=1")
        seed = trial_seed(s.base_seed, s.key.env, s.key.human, s.key.trial)
        policy = solve_policy(Grid(s.world.grid), s.environment, s.world.mdp)
        data = initial_dataset(
            s.environment,
            s.behaviour,
            trial_generators(seed).dataset,
            s.dataset,
            s.world,
            policy,
        )
        datasets.append((data.inputs, data.outputs))
    for inputs, outputs in datasets[1:]:
        np.testing.assert_array_equal(inputs, datasets[0][0])
        np.testing.assert_array_equal(outputs, datasets[0][1])


def test_records_do_not_depend_on_job_order(tiny_sweep: tuple[Path, str], tmp_path: Path) -> None:
    results, _ = tiny_sweep
    reversed_results = tmp_path / "reversed"
    # Other job numbers, other order, one worker: the same trials must come out.
    run_sweep(
        reversed_results,
        "planner=casi_06,ca",
        "trial=1,0",
        "hydra.launcher.n_jobs=1",
        cwd=tmp_path,
    )
    assert manifest_keys(reversed_results) != manifest_keys(results)
    a, b = read_records(results), read_records(reversed_results)
    assert a.keys() == b.keys()
    for key in a:
        assert _comparable(a[key]) == _comparable(b[key]), key


# ---------------------------------------------------------------------------- user configs


MY_BEHAVIOUR = """\
# A behaviour a user adds without touching code (S1.3, S9): mildly drawn toward the robot.
name: mine
label: H-Mine
description: Tracks the MDP path and is drawn a little toward the robot.
terms:
  - {kind: tracking, weight: 1.0}
  - {kind: control_effort, weight: 1.0e-4}
  - {kind: robot_distance, weight: 0.05}
"""


def test_user_added_behaviour_is_swept_without_code_change(tmp_path: Path) -> None:
    conf = tmp_path / "conf"
    (conf / "human").mkdir(parents=True)
    (conf / "human" / "mine.yaml").write_text(MY_BEHAVIOUR)
    results = tmp_path / "results"
    run_sweep(
        results,
        "human=glob(*)",
        "planner=ca",
        "trial=0",
        f"hydra.searchpath=[file://{conf}]",
        cwd=tmp_path,
    )
    shipped = {path.stem for path in (CONF_DIR / "human").glob("*.yaml")}  # paper's + lunge
    humans = {*shipped, "mine"}
    records = assert_all_ok(results, [("env1", h, "ca", 0) for h in sorted(humans)])
    mine = records[("env1", "mine", "ca", 0)]
    assert mine["config"]["human"]["name"] == "mine"
    assert mine["seed"] == trial_seed(BASE_SEED, "env1", "mine", 0)
