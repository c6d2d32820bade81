"""Hostile inputs, round two (issue 20): symlinks, signals, unwritable folders and tampered
records never overwrite, orphan or mislead. One test (or more) per item of the issue, each with
the probe of the issue; every one failed on 97bb4c8.
"""

from __future__ import annotations

import errno
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

import records
from pipeline.campaign import lock
from pipeline.campaign import runner as pipeline_run
from pipeline.campaign.provenance import git_state
from pipeline.campaign.status import format_status, sweep_status
from pipeline.settings.config import SettingsError, TrialSettings
from pipeline.tools.bench_sweep import process_stats
from records import (
    LOCK_FILE,
    MANIFEST_FILE,
    RECORD_FILE,
    RUNNING_FILE,
    STATUS_FAILED,
    STATUS_OK,
    trial_dir,
)
from tests.pipeline.sweeping import (
    CONF,
    SWEEP_TIMEOUT_S,
    TINY_KEYS,
    assert_unchanged,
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

#: Longest a reader (status, analysis) may take on one hostile folder before the test fails.
READER_TIMEOUT_S = 60
#: Address space given to a reader subprocess: a reader that reads /dev/zero whole dies of it.
READER_MEMORY = 2 * 2**30


def _one_error_line(proc: subprocess.CompletedProcess[str]) -> str:
    """The refusal's whole stderr: one ``error:`` line, no traceback, no Hydra job line."""
    assert proc.returncode == pipeline_run.EXIT_CONFIG, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr and "Error executing job" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


def _limited_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (READER_MEMORY, READER_MEMORY))


def _reader(*command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """A reader of the project on a hostile folder, bounded in time and memory."""
    return subprocess.run(
        [sys.executable, *command],
        cwd=cwd,
        env=sweep_env(),
        capture_output=True,
        text=True,
        timeout=READER_TIMEOUT_S,
        check=False,
        preexec_fn=_limited_memory,
    )


# ---------------------------------------------------------------------------- 1. the lock


def test_a_symlinked_lock_is_refused_and_its_target_is_untouched(tmp_path: Path) -> None:
    """Item 1: ``ln -s /tmp/victim DIR/sweep.lock`` made any sweep into DIR overwrite the
    victim with the lock's JSON, exit 0."""
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    results = tmp_path / "results"
    results.mkdir()
    (results / LOCK_FILE).symlink_to(victim)
    for command in (sweep_command(results), trial_command(results, "planner=ca", "trial=0")):
        line = _one_error_line(run_command(command, tmp_path))
        assert f"{results / LOCK_FILE} is a symbolic link (to {victim})" in line
        assert "nothing was run" in line
        assert victim.read_text() == "precious\n"
        assert (results / LOCK_FILE).is_symlink()
    assert not (results / "env1").exists() and not (results / MANIFEST_FILE).exists()


def test_a_lock_that_is_a_pipe_or_a_folder_is_refused_at_once(tmp_path: Path) -> None:
    pipe = tmp_path / "pipe"
    pipe.mkdir()
    os.mkfifo(pipe / LOCK_FILE)
    folder = tmp_path / "folder"
    (folder / LOCK_FILE).mkdir(parents=True)
    for results, what in ((pipe, "is a special file"), (folder, "is not a file")):
        with pytest.raises(lock.LockRefused, match=re.escape(f"{results / LOCK_FILE} {what}")):
            lock.acquire(results)


# ---------------------------------------------------------------------------- 2. trial links


def test_a_symlinked_trial_folder_is_refused_and_its_sibling_kept(
    finished: Path, tmp_path: Path
) -> None:
    """Item 2: ``ln -s trial_00 trial_01`` made the sweep write trial 1 into trial_00."""
    sibling, link = tiny_trial_dir(finished, "ca", 0), tiny_trial_dir(finished, "ca", 1)
    shutil.rmtree(link)
    link.symlink_to(sibling.name)
    before = snapshot(finished)
    sweep = run_command(sweep_command(finished), tmp_path)
    assert sweep.returncode == 2, sweep.stderr
    assert f"{link} is a symbolic link (to trial_00)" in sweep.stderr
    assert "no trial was started" in sweep.stderr
    single = _one_error_line(
        run_command(trial_command(finished, "planner=ca", "trial=1"), tmp_path)
    )
    assert f"{link} is a symbolic link (to trial_00)" in single
    assert_unchanged(before)
    assert json.loads((sibling / RECORD_FILE).read_text())["key"]["trial"] == 0
    status = sweep_status(finished)  # status says so instead of reading through the link
    assert status.counts()["unreadable"] == 1
    assert f"{link} is a symbolic link" in format_status(status)


def test_a_trial_link_leading_outside_is_one_line_for_a_single_trial(
    finished: Path, tmp_path: Path
) -> None:
    """Item 9: a single trial into a folder whose trial link leads outside it printed a
    traceback before its error."""
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    link = tiny_trial_dir(finished, "ca", 0)
    shutil.rmtree(link)
    link.symlink_to(outside)
    line = _one_error_line(run_command(trial_command(finished, "planner=ca", "trial=0"), tmp_path))
    assert "lies outside the results folder" in line
    assert list(outside.iterdir()) == []


# ---------------------------------------------------------------------------- 3. signals


def _group_members(pgid: int) -> list[str]:
    """``pid command`` of every live process of process group ``pgid`` (zombies left out)."""
    return [
        f"{pid} {name}"
        for pid, name, fields in process_stats()
        if int(fields[2]) == pgid and fields[0] != "Z"
    ]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_the_sweep_stops_every_process_before_the_lock_is_free(
    tmp_path: Path, signum: signal.Signals
) -> None:
    """Item 3: SIGTERM to a 2-worker sweep's main process left both loky workers (and the
    resource trackers) running under pid 1; they wrote records after the main process died."""
    results = tmp_path / "results"
    sweep = subprocess.Popen(
        sweep_command(results, "trial=range(0,3)", "loop.max_steps=15", "hydra.launcher.n_jobs=2"),
        cwd=tmp_path,
        env=sweep_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: every process it starts is in it
    )
    try:
        deadline = time.monotonic() + SWEEP_TIMEOUT_S
        while not list(results.glob(f"*/*/*/trial_*/{RUNNING_FILE}")):
            assert sweep.poll() is None, sweep.communicate()
            assert time.monotonic() < deadline, "no trial ever started"
            time.sleep(0.05)
        os.kill(sweep.pid, signum)  # the main process only, as `kill PID` does
        out, err = sweep.communicate(timeout=60)
        ended = time.time()
        assert sweep.returncode == 128 + signum, err
        assert f"{signum.name}: the sweep was stopped" in out + err
        assert not (results / LOCK_FILE).exists()  # released, and only after the workers
        time.sleep(5)
        assert _group_members(sweep.pid) == []
        late = [p for p in results.rglob(RECORD_FILE) if p.stat().st_mtime > ended]
        assert late == [], f"written after the main process ended: {late}"
    finally:
        with pytest.raises(ProcessLookupError):  # nothing left to kill (else kill it all)
            os.killpg(sweep.pid, signal.SIGKILL)


# ---------------------------------------------------------------------------- 4. subsets


def test_a_sweep_of_one_planner_and_a_single_trial_can_be_analysed(
    finished: Path, tmp_path: Path
) -> None:
    """Item 4: ``python -m analysis`` on a one-planner sweep (or the README's single trial)
    crashed with 'No objects to concatenate'."""
    one = tmp_path / "one"
    run_sweep(one, "planner=ca", cwd=tmp_path)
    single = tmp_path / "try"  # the README's single trial: one record, no manifest
    shutil.copytree(tiny_trial_dir(finished, "ca", 0), tiny_trial_dir(single, "ca", 0))
    for folder, sentence in (
        (one, "Complete grid: 2 of 2 expected trials ok."),
        (single, "No manifest: analysed the 1 ok trial(s) found"),
    ):
        proc = _reader("-m", "analysis", str(folder), cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        report = (folder / "report" / "REPORT.md").read_text()
        assert sentence in report
        assert "**No comparison can be made**" in report and "(`ca`)" in report
        assert "(a) #UnsafeColl = 0 everywhere" in report
        assert (folder / "report" / "claims.csv").is_file()


# ---------------------------------------------------------------------------- 5. I/O errors


@pytest.fixture
def unwritable(tmp_path: Path) -> Iterator[Callable[[Path], str]]:
    """Makes a folder unwritable (``chattr +i`` as root, who ignores modes; else mode 0555);
    returns the error text writing in it gives. Undone at the end."""
    made: list[Path] = []

    def make(folder: Path) -> str:
        folder.mkdir(parents=True, exist_ok=True)
        if os.geteuid() == 0:
            if shutil.which("chattr") is None:
                pytest.skip("root without chattr cannot make a folder unwritable")
            done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False)
            if done.returncode != 0:
                pytest.skip(f"chattr +i is not supported here: {done.stderr!r}")
        else:
            folder.chmod(0o555)
        made.append(folder)
        try:
            (folder / "probe").write_text("x")
        except OSError as error:
            return str(error.strerror)
        pytest.skip("the folder stayed writable")

    yield make
    for folder in made:
        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(folder)], check=False)
        else:
            folder.chmod(0o755)


def test_an_unwritable_trial_fails_alone_and_the_sweep_goes_on(
    tmp_path: Path, unwritable: Callable[[Path], str]
) -> None:
    """Item 5: an OSError writing one trial escaped execute(), was blamed on the OOM killer, and
    ended the sweep without a summary."""
    results = tmp_path / "results"
    victim = tiny_trial_dir(results, "ca", 1)
    reason = unwritable(victim)
    proc = run_sweep(results, "hydra.launcher.n_jobs=2", cwd=tmp_path, check=False)
    assert proc.returncode == 1, proc.stderr
    s = summary(results)
    assert (s["n_ok"], s["n_failed"]) == (3, 1)
    (failure,) = s["failures"]
    assert (failure["planner"], failure["trial"]) == ("ca", 1)
    assert "cannot write the trial's files" in failure["error"] and reason in failure["error"]
    assert "could not be written either" in failure["error"]
    assert "out-of-memory" not in failure["error"]
    found = read_records(results)
    assert sorted(found) == sorted(k for k in TINY_KEYS if k != ("env1", "indep", "ca", 1))
    assert all(r["status"] == STATUS_OK for r in found.values())
    assert "FAILED env1/indep/ca/trial_01: cannot write the trial's files: [Errno" in (
        proc.stdout + proc.stderr
    )


def _full_disk(monkeypatch: pytest.MonkeyPatch, names: set[str]) -> None:
    """Writing a file named in ``names`` raises ENOSPC, as on a full disk."""
    real = records.files.write_bytes_atomic

    def write(path: Path, data: bytes) -> None:
        if path.name in names:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(records.files, "write_bytes_atomic", write)
    monkeypatch.setattr(records, "write_bytes_atomic", write)


def test_a_full_disk_is_the_trials_failed_record_or_a_named_line(
    settings_for: Callable[..., TrialSettings], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Item 5: ``No space left on device`` writing the trajectory is the trial's failed record;
    where not even that can be written, the result says so (the sweep's summary lists it)."""
    settings = settings_for("experiment=tiny", "planner=ca", "trial=0", "loop.max_steps=1")
    _full_disk(monkeypatch, {records.TRAJECTORY_FILE})
    result = pipeline_run.run_one(settings)
    assert result["status"] == STATUS_FAILED
    assert "No space left on device" in result["error"]
    record = records.read_record(trial_dir(settings.results_dir, settings.key) / RECORD_FILE)
    assert record.status == STATUS_FAILED and record.error is not None
    assert record.error.type == "OSError" and "No space left on device" in record.error.message

    _full_disk(monkeypatch, {records.TRAJECTORY_FILE, RECORD_FILE, RUNNING_FILE})
    again = pipeline_run.run_one(settings, skip_done=False)
    assert again["status"] == STATUS_FAILED
    assert "No space left on device" in again["error"]
    assert (
        "its failed record could not be written either (No space left on device)"
        in (again["error"])
    )


# ---------------------------------------------------------------------------- 6. tampering


def _edit(path: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(records.json_text(data))


def test_records_that_contradict_themselves_are_refused_by_every_reader(
    finished: Path, tmp_path: Path
) -> None:
    """Item 6: a hand-edited summary.reached_goal, an omega_max_judged unlike the record's
    config, and NaN tokens were trusted by status, resume, audit and analysis."""
    reached, judged, nan = (
        tiny_trial_dir(finished, "ca", 0),
        tiny_trial_dir(finished, "ca", 1),
        tiny_trial_dir(finished, "casi_06", 0),
    )
    assert json.loads((reached / RECORD_FILE).read_text())["summary"]["reached_goal"] is False
    _edit(reached / RECORD_FILE, lambda d: d["summary"].update(reached_goal=True))
    _edit(judged / RECORD_FILE, lambda d: d.update(omega_max_judged=0.6))
    text = (nan / RECORD_FILE).read_text()
    text, n = re.subn(r'"plan_time_mean": [-+0-9.eE]+', '"plan_time_mean": NaN', text)
    assert n == 1
    (nan / RECORD_FILE).write_text(text)
    reasons = {
        reached: "summary.reached_goal is true but the robot ends ",
        judged: "omega_max_judged is 0.6 but its config's planner.omega_max_judged is 0.3",
        nan: "NaN is not a JSON number",
    }
    for directory, reason in reasons.items():  # what status and a resumed sweep use
        check = records.check_trial(directory)
        assert check.state == "invalid" and reason in str(check.reason), check.reason
    status = format_status(sweep_status(finished))
    assert all(reason in status for reason in reasons.values()), status
    for command in (("-m", "analysis", str(finished)), ("-m", "analysis.audit", str(finished))):
        proc = _reader(*command, cwd=tmp_path)
        assert proc.returncode == 2, (command, proc.stdout, proc.stderr)
        assert all(reason in proc.stderr for reason in reasons.values()), proc.stderr
    assert not (finished / "report" / "claims.csv").exists()


# ---------------------------------------------------------------------------- 7. not a file


def test_a_record_that_is_a_device_or_a_pipe_is_one_unreadable_record(
    finished: Path, tmp_path: Path
) -> None:
    """Item 7: record.json -> /dev/zero made status eat memory until it died; a named pipe made
    status and analysis hang forever."""
    zero, pipe = (
        tiny_trial_dir(finished, "ca", 0) / RECORD_FILE,
        tiny_trial_dir(finished, "ca", 1) / RECORD_FILE,
    )
    zero.unlink()
    zero.symlink_to("/dev/zero")
    pipe.unlink()
    os.mkfifo(pipe)
    status = _reader("-m", "pipeline.campaign.status", str(finished), cwd=tmp_path)
    assert status.returncode == 0, status.stderr
    assert status.stdout.count("is not a regular file (a pipe, socket or device); not read") == 2
    analysis = _reader("-m", "analysis", str(finished), cwd=tmp_path)
    assert analysis.returncode == 2, analysis.stderr
    assert f"{zero}: is not a regular file" in analysis.stderr
    assert f"{pipe}: is not a regular file" in analysis.stderr


def test_an_oversized_record_is_refused_without_reading_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / RECORD_FILE
    path.write_text(json.dumps({"padding": "x" * 4096}))
    monkeypatch.setattr(records.files, "MAX_JSON_BYTES", 1024)
    with pytest.raises(records.RecordError, match="more than the 1024 read"):
        records.read_json(path)


# ---------------------------------------------------------------------------- 8. provenance


def test_a_sweep_without_git_warns_and_the_report_flags_it(tmp_path: Path) -> None:
    """Item 8: with no git on PATH every record and the manifest got git_commit null, and the
    report printed "git commit `None`" without a word."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "git"
    fake.write_text("#!/bin/sh\necho 'git: command not found' >&2\nexit 127\n")
    fake.chmod(0o755)
    path = f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}"
    results = tmp_path / "results"
    proc = run_sweep(results, "planner=ca", "trial=0", cwd=tmp_path, env={"PATH": path})
    assert "provenance: no git commit for " in proc.stdout + proc.stderr
    (record,) = read_records(results).values()
    assert record["provenance"]["git_commit"] is None
    assert json.loads((results / MANIFEST_FILE).read_text())["git_commit"] is None
    analysis = _reader("-m", "analysis", str(results), cwd=tmp_path)
    assert analysis.returncode == 0, analysis.stderr
    report = (results / "report" / "REPORT.md").read_text()
    assert "git commit `None`" not in report
    assert "**no git commit: the code version is unknown**" in report
    assert "**1 record(s) name no git commit" in report


def test_a_dirty_tree_is_a_warning(tmp_path: Path) -> None:
    from pipeline.campaign.provenance import provenance_warning  # new in issue 20

    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t"}
    env.update(GIT_COMMITTER_EMAIL="t@t", PATH=os.environ.get("PATH", ""))
    (tmp_path / "a.txt").write_text("a")
    for args in (["add", "a.txt"], ["commit", "-q", "-m", "a"]):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, env=env)
    assert provenance_warning(git_state(tmp_path)) is None
    (tmp_path / "b.txt").write_text("b")
    warning = provenance_warning(git_state(tmp_path))
    assert warning is not None and "uncommitted changes" in warning


# ---------------------------------------------------------------------------- 9. smaller


def test_a_searchpath_config_error_names_the_file_it_is_in(tmp_path: Path) -> None:
    """Item 9: errors in configs loaded through hydra.searchpath named conf/<group>/x.yaml."""
    user_conf = tmp_path / "myconf"
    (user_conf / "robot").mkdir(parents=True)
    text = (CONF / "robot" / "default.yaml").read_text()
    text, n = re.subn(r"(?m)^goal_tolerance: [0-9.]+", "goal_tolerance: -1", text)
    assert n == 1
    (user_conf / "robot" / "bad.yaml").write_text(text)
    overrides = ("robot=bad", f"hydra.searchpath=[file://{user_conf}]")
    for command in (
        sweep_command(tmp_path / "results", *overrides),
        trial_command(tmp_path / "results", "planner=ca", "trial=0", *overrides),
    ):
        proc = run_command(command, tmp_path)
        assert proc.returncode == 2, proc.stderr
        assert f"error: {user_conf / 'robot' / 'bad.yaml'}: robot.goal_tolerance" in proc.stderr


def test_a_python_yaml_tag_and_a_locked_folder_are_one_line(tmp_path: Path) -> None:
    """Item 9: a ``!!python`` tag printed a traceback; a single trial into a locked folder
    printed Hydra's "Error executing job with overrides" line first."""
    user_conf = tmp_path / "myconf"
    (user_conf / "robot").mkdir(parents=True)
    text = (CONF / "robot" / "default.yaml").read_text()
    text, n = re.subn(
        r"(?m)^horizon: 4", 'horizon: !!python/object/apply:os.system ["touch pwned"]', text
    )
    assert n == 1
    evil = user_conf / "robot" / "evil.yaml"
    evil.write_text(text)
    overrides = ("robot=evil", f"hydra.searchpath=[file://{user_conf}]")
    results = tmp_path / "results"
    for command in (
        sweep_command(results, *overrides),
        trial_command(results, "planner=ca", "trial=0", *overrides),
    ):
        line = _one_error_line(run_command(command, tmp_path))
        assert line.startswith("error: ") and "evil.yaml:" in line and "YAML tag refused" in line
        assert "python/object/apply:os.system" in line
    assert not (tmp_path / "pwned").exists()
    with lock.holding(results):
        line = _one_error_line(
            run_command(trial_command(results, "planner=ca", "trial=0"), tmp_path)
        )
    assert f"{results} is in use by another sweep or trial (pid {os.getpid()} on " in line


def test_a_planning_horizon_beyond_the_bound_is_refused(
    settings_for: Callable[..., TrialSettings],
) -> None:
    """Item 9: robot.horizon=200 was accepted, and a 2-step trial did not finish in 200 s."""
    with pytest.raises(SettingsError, match=r"robot\.horizon: must be in \[1, 20\] \(got 200\)"):
        settings_for("experiment=tiny", "robot.horizon=200")
    assert settings_for("experiment=tiny", "robot.horizon=20").planner.robot.horizon == 20


def test_records_outside_the_manifest_are_not_a_complete_grid(
    finished: Path, tmp_path: Path
) -> None:
    """Item 9: the report said "Complete grid" with records outside the manifest."""
    extra = tiny_trial_dir(finished, "ca", 7)
    shutil.copytree(tiny_trial_dir(finished, "ca", 1), extra)
    _edit(extra / RECORD_FILE, lambda d: d["key"].update(trial=7))
    proc = _reader("-m", "analysis", str(finished), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = (finished / "report" / "REPORT.md").read_text()
    assert "Complete grid" not in report
    assert (
        "NOT the manifest's grid: 4 of 4 expected trials ok; 1 record(s) not in the manifest"
        in (report)
    )
