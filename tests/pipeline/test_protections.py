"""A results folder that cannot be corrupted, mixed or escaped (issue 13), with real processes.

Every test asserts the refusal or the recovery, and that every trial that had finished keeps
its files byte for byte (``snapshot`` / ``assert_unchanged``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from pipeline.campaign.status import format_status, sweep_status
from pipeline.loop.seeds import trial_seed
from records import (
    LOCK_FILE,
    MANIFEST_FILE,
    RECORD_FILE,
    RUNNING_FILE,
    STATUS_FAILED,
    STATUS_OK,
    TRAJECTORY_FILE,
    pairing_problems,
    read_record,
)
from tests.pipeline.sweeping import (
    SWEEP_TIMEOUT_S,
    TINY_KEYS,
    assert_all_ok,
    assert_unchanged,
    manifest_keys,
    read_records,
    run_command,
    run_sweep,
    snapshot,
    summary,
    sweep_command,
    sweep_env,
    tiny_trial_dir,
    trial_command,
)

OVERRIDE = "hydra.sweeper.overwrite=true"


def _single(results: Path, *overrides: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """One trial of the tiny experiment (no -m), env1/indep/ca/trial_00 unless overridden."""
    return run_command(trial_command(results, "planner=ca", "trial=0", *overrides), cwd)


# ---------------------------------------------------------------------------- the lock


def _wait_for_lock(results: Path, proc: subprocess.Popen[str]) -> dict[str, object]:
    deadline = time.monotonic() + SWEEP_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            holder: dict[str, object] = json.loads((results / LOCK_FILE).read_text())
            return holder
        except (OSError, ValueError):
            pass
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended (exit {proc.returncode}) before locking")
        time.sleep(0.02)
    raise AssertionError("the sweep never took its lock")


#: The first of two concurrent sweeps: six trials of up to 15 steps, one after the other.
FIRST = ("seed=1", "trial=range(0,3)", "loop.max_steps=15")


def test_a_second_sweep_into_a_folder_refuses_naming_the_holder(tmp_path: Path) -> None:
    """Issue 13, item 1: two sweeps into one folder with other seeds and the planners in the
    other order used to leave unpaired trials that passed as a complete grid."""
    results = tmp_path / "results"
    first = subprocess.Popen(
        sweep_command(results, *FIRST, "hydra.launcher.n_jobs=1"),
        cwd=tmp_path,
        env=sweep_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, to pause it with its workers
    )
    try:
        holder = _wait_for_lock(results, first)
        assert holder["pid"] == first.pid
        # Paused (SIGSTOP keeps the flock), so the first sweep cannot finish before the
        # others have tried, however fast the machine: the race is taken out of the test.
        os.killpg(first.pid, signal.SIGSTOP)
        second = run_sweep(
            results, "seed=2", "planner=casi_06,ca", *FIRST[1:], cwd=tmp_path, check=False
        )
        single = _single(results, "seed=2", cwd=tmp_path)
        done_then = snapshot(results)
        assert first.poll() is None, "the first sweep must still hold the folder"
    finally:
        os.killpg(first.pid, signal.SIGCONT)
        _, err = first.communicate(timeout=SWEEP_TIMEOUT_S)
    assert first.returncode == 0, err
    for refused in (second, single):
        assert refused.returncode != 0
        message = refused.stdout + refused.stderr
        assert f"{results} is in use by another sweep or trial (pid {first.pid} on " in message, (
            message
        )
        assert "nothing was run" in message
    assert_unchanged(done_then)
    expected = [("env1", "indep", p, t) for p in ("ca", "casi_06") for t in range(3)]
    records = assert_all_ok(results, expected)
    for (env, human, _, trial), record in records.items():
        assert record["seed"] == trial_seed(1, env, human, trial)  # all from the first sweep
        assert record["config"]["loop"]["max_steps"] == 15
    found = [read_record(p / RECORD_FILE) for p in (results / "env1").glob("*/*/*")]
    assert len(found) == 6 and pairing_problems(found) == []
    assert manifest_keys(results) == expected
    assert not (results / LOCK_FILE).exists()  # released at the end


# ---------------------------------------------------------------------------- overwrite


def test_a_changed_config_refuses_naming_the_keys(finished: Path, tmp_path: Path) -> None:
    """Issue 13, item 2: a rerun with another config replaced finished records silently."""
    before = snapshot(finished)
    manifest = (finished / MANIFEST_FILE).read_bytes()
    for overrides, named in (
        (("loop.max_steps=4",), "loop.max_steps (3 -> 4)"),
        (("seed=2",), "seed (2021 -> 2)"),
        (("experiment=smoke",), "experiment ('tiny' -> 'smoke')"),
    ):
        if overrides == ("experiment=smoke",):
            proc = run_command(sweep_command(finished, "trial=0", experiment="smoke"), tmp_path)
        else:
            proc = run_sweep(finished, *overrides, cwd=tmp_path, check=False)
        output = proc.stdout + proc.stderr
        assert proc.returncode != 0
        assert named in output, output
        assert OVERRIDE in output and "Nothing was run" in output
        assert_unchanged(before)
        assert (finished / MANIFEST_FILE).read_bytes() == manifest


def test_adding_trials_with_the_same_config_keeps_the_finished_ones(
    finished: Path, tmp_path: Path
) -> None:
    before = snapshot(finished)
    proc = run_sweep(finished, "trial=range(0,3)", cwd=tmp_path)
    assert "6 trials (4 already done), 2 to run" in proc.stdout
    assert_unchanged(before)
    assert len(manifest_keys(finished)) == 6
    assert sweep_status(finished).complete


def test_the_override_recomputes_and_replaces(finished: Path, tmp_path: Path) -> None:
    proc = run_sweep(finished, "loop.max_steps=4", OVERRIDE, cwd=tmp_path)
    assert "will replace (hydra.sweeper.overwrite=true)" in proc.stdout
    records = assert_all_ok(finished, list(TINY_KEYS))
    assert {r["config"]["loop"]["max_steps"] for r in records.values()} == {4}


def test_a_single_trial_over_an_ok_record_of_another_config_refuses(
    finished: Path, tmp_path: Path
) -> None:
    before = snapshot(finished)
    refused = _single(finished, "loop.max_steps=4", cwd=tmp_path)
    assert refused.returncode != 0
    assert "env1/indep/ca/trial_00: its ok record was computed with another config: " in (
        refused.stderr
    )
    assert "loop.max_steps (3 -> 4)" in refused.stderr and OVERRIDE in refused.stderr
    assert_unchanged(before)
    same = _single(finished, cwd=tmp_path)  # the same config: done, skipped, untouched
    assert same.returncode == 0, same.stderr
    assert_unchanged(before)
    replaced = _single(finished, "loop.max_steps=4", OVERRIDE, cwd=tmp_path)
    assert replaced.returncode == 0, replaced.stderr
    record = json.loads((tiny_trial_dir(finished, "ca", 0) / RECORD_FILE).read_text())
    assert record["status"] == STATUS_OK and record["config"]["loop"]["max_steps"] == 4
    assert_unchanged(
        {p: b for p, b in before.items() if p.parent != tiny_trial_dir(finished, "ca", 0)}
    )


# ---------------------------------------------------------------------------- names


ESCAPING_BEHAVIOUR = """\
name: ../../../escaped
label: H-Escape
terms:
  - {kind: tracking, weight: 1.0}
  - {kind: control_effort, weight: 1.0e-4}
"""


def test_a_name_that_would_leave_the_results_folder_is_refused(tmp_path: Path) -> None:
    """Issue 13, item 3: a behaviour named ../../../escaped wrote records outside results_dir."""
    conf = tmp_path / "conf"
    (conf / "human").mkdir(parents=True)
    (conf / "human" / "escape.yaml").write_text(ESCAPING_BEHAVIOUR)
    results = tmp_path / "a" / "b" / "results"
    proc = run_sweep(
        results, "human=escape", f"hydra.searchpath=[file://{conf}]", cwd=tmp_path, check=False
    )
    assert proc.returncode != 0
    assert "conf/human/escape.yaml" in proc.stderr and "human.name" in proc.stderr
    assert "'../../../escaped'" in proc.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "escaped").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["conf"]


BLOCKING_ENV = """\
name: blocked
obstacle: {ix: [4, 10], iy: [1, 5]}
human_start: [0.3, 0.4]
human_goal_cell: [8, 12]
"""


def test_an_obstacle_over_a_dataset_start_is_refused_before_any_trial(tmp_path: Path) -> None:
    """Issue 13, item 4: such an environment passed pre-flight, then every trial failed."""
    conf = tmp_path / "conf"
    (conf / "env").mkdir(parents=True)
    (conf / "env" / "blocked.yaml").write_text(BLOCKING_ENV)
    results = tmp_path / "results"
    proc = run_sweep(
        results, "env=blocked", f"hydra.searchpath=[file://{conf}]", cwd=tmp_path, check=False
    )
    assert proc.returncode != 0
    # Issue 20: the file is named where it is (the searchpath), not as conf/env/blocked.yaml.
    blocked = conf / "env" / "blocked.yaml"
    assert f"loop.dataset_starts[0]: inside the obstacle of blocked ({blocked}" in proc.stderr
    assert not results.exists() or not any(results.glob("env*"))


# ---------------------------------------------------------------------------- resume checks


def _tamper(results: Path) -> Path:
    """Three broken trials, temporary files left by a killed write; returns the intact one."""
    garbage, cut, no_summary = (
        tiny_trial_dir(results, "ca", 0),
        tiny_trial_dir(results, "ca", 1),
        tiny_trial_dir(results, "casi_06", 0),
    )
    (garbage / TRAJECTORY_FILE).write_bytes(b"PK\x03\x04 garbage")
    data = json.loads((cut / RECORD_FILE).read_text())
    data["steps"] = data["steps"][:-1]
    (cut / RECORD_FILE).write_text(json.dumps(data))
    data = json.loads((no_summary / RECORD_FILE).read_text())
    del data["summary"]
    (no_summary / RECORD_FILE).write_text(json.dumps(data))
    intact = tiny_trial_dir(results, "casi_06", 1)
    (intact / ".record.json.abc123.tmp").write_text('{"status": "ok", "k')
    (results / ".manifest.json.xyz.tmp").write_text("{")
    return intact


def test_resume_recomputes_records_it_cannot_trust_and_says_why(
    finished: Path, tmp_path: Path
) -> None:
    """Issue 13, item 5: garbage trajectories, cut steps and missing summaries counted as done."""
    intact = _tamper(finished)
    kept = {p: b for p, b in snapshot(finished).items() if p.parent == intact}
    status = sweep_status(finished)
    assert status.counts()["unreadable"] == 3 and status.counts()["ok"] == 1
    text = format_status(status)
    assert "2 temporary file(s) or running marker(s)" in text
    assert "trajectory.npz: cannot be read as .npz" in text

    proc = run_sweep(finished, cwd=tmp_path)
    out = proc.stdout
    assert "recomputing env1/indep/ca/trial_00: " in out and "cannot be read as .npz" in out
    assert "recomputing env1/indep/ca/trial_01: " in out and "summary.n_itr is" in out
    assert "recomputing env1/indep/casi_06/trial_00: " in out and "'summary' is missing" in out
    assert "removed 2 file(s) left by a run that was killed" in out
    assert "4 trials (1 already done), 3 to run" in out
    assert_all_ok(finished, list(TINY_KEYS))
    assert_unchanged(kept)
    assert sweep_status(finished).leftovers == ()


def test_a_record_that_is_a_directory_is_refused_with_its_path(
    finished: Path, tmp_path: Path
) -> None:
    directory = tiny_trial_dir(finished, "ca", 1)
    (directory / RECORD_FILE).unlink()
    (directory / RECORD_FILE).mkdir()
    before = snapshot(finished)
    proc = run_sweep(finished, cwd=tmp_path, check=False)
    assert proc.returncode != 0
    assert f"{directory / RECORD_FILE} is not a file" in proc.stderr
    assert_unchanged(before)
    assert "is a directory, not a file" in format_status(sweep_status(finished))


# ---------------------------------------------------------------------------- killed workers


class WorkerKiller(threading.Thread):
    """SIGKILLs the worker process running one trial, every time that trial starts."""

    def __init__(self, directory: Path) -> None:
        super().__init__(daemon=True)
        self.marker = directory / RUNNING_FILE
        self.killed: list[int] = []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                pid = int(json.loads(self.marker.read_text())["pid"])
            except (OSError, ValueError, KeyError):
                time.sleep(0.005)
                continue
            if pid not in self.killed:
                try:
                    os.kill(pid, signal.SIGKILL)
                    self.killed.append(pid)
                except ProcessLookupError:
                    pass
            time.sleep(0.005)


def test_a_killed_worker_gives_its_trial_a_failed_record_and_the_sweep_goes_on(
    tmp_path: Path,
) -> None:
    """Issue 13, item 6: a worker killed by a signal (as the OOM killer does) ended the sweep
    with TerminatedWorkerError and no summary."""
    results = tmp_path / "results"
    victim = tiny_trial_dir(results, "ca", 1)
    killer = WorkerKiller(victim)
    killer.start()
    try:
        proc = run_sweep(results, "hydra.launcher.n_jobs=2", cwd=tmp_path, check=False)
    finally:
        killer.stop.set()
        killer.join(timeout=10)
    assert killer.killed, "the victim's worker was never seen running"
    assert proc.returncode == 1, proc.stderr  # after the summary
    s = summary(results)
    assert (s["n_ok"], s["n_failed"]) == (3, 1)
    (failure,) = s["failures"]
    assert (failure["planner"], failure["trial"]) == ("ca", 1)
    assert "died: SIGKILL(-9)" in failure["error"]
    records = read_records(results)
    victim_record = records[("env1", "indep", "ca", 1)]
    assert victim_record["status"] == STATUS_FAILED
    assert victim_record["error"]["type"] == "WorkerDied"
    assert f"(pid {killer.killed[-1]} on " in victim_record["error"]["message"]
    assert not (victim / RUNNING_FILE).exists()
    others = [k for k in records if k != ("env1", "indep", "ca", 1)]
    assert all(records[k]["status"] == STATUS_OK for k in others)
    done = snapshot(results)
    done = {p: b for p, b in done.items() if p.parent != victim}

    again = run_sweep(results, "hydra.launcher.n_jobs=2", cwd=tmp_path)  # no killer: retried
    assert "4 trials (3 already done), 1 to run" in again.stdout
    assert_all_ok(results, list(TINY_KEYS))
    assert_unchanged(done)


def test_nonsense_audit_thresholds_are_refused(tiny_sweep: tuple[Path, str]) -> None:
    for value in ("nan", "-1", "0", "inf", "x"):
        proc = subprocess.run(
            [sys.executable, "-m", "analysis.audit", str(tiny_sweep[0]), "--omega-max", value],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert proc.returncode == 2
        assert "argument --omega-max: expected a" in proc.stderr and repr(value) in proc.stderr
