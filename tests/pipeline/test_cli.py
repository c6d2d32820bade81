"""What a user sees at the command line: short config errors, one line per trial, progress."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from envs2d.behaviour import BehaviourError
from envs2d.validation import ConfigError
from hydra_plugins.casi_sweeper.sweeper import batch_line, finished_line, written_line
from pipeline.campaign.progress import duration_text, progress_text
from pipeline.campaign.runner import interpreted_text
from pipeline.settings.config import COMMAND_LINE, SettingsError, blame, group_sources
from tests.pipeline.sweeping import REPO, run_sweep, sweep_env

TIMEOUT_S = 240


def run_single(*overrides: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python -m pipeline.run OVERRIDES`` (one trial) in a subprocess."""
    return subprocess.run(
        [sys.executable, "-m", "pipeline.run", *overrides],
        cwd=cwd,
        env=sweep_env({"PYTHONPATH": str(REPO)}),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )


def assert_short_error(proc: subprocess.CompletedProcess[str], *named: str) -> list[str]:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert 1 <= len(lines) <= 3, proc.stderr
    assert "Traceback" not in proc.stderr and "Error executing job" not in proc.stderr
    for text in named:
        assert text in proc.stderr, (text, proc.stderr)
    return lines


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("trial=99", ("command line: trial:", "99")),
        ("planner.omega_max=-1", ("command line: planner.omega_max:", "must be > 0", "-1")),
        ("human.terms.0.weight=-5", ("command line: human.terms[0].weight", "-5")),
        ("loop.max_steps=abc", ("command line: loop.max_steps", "'abc'")),
        ("env=nope", ("env/nope", "env1")),
        ("planner.omega_maxx=1", ("planner.omega_maxx", "not in struct")),
        # Issue 17: a key the config does not have suggests the closest one.
        ("planer=ca", ("'planer'", "(did you mean 'planner'?)")),
        ("loop.max_step=5", ("'loop.max_step'", "(did you mean 'loop.max_steps'?)")),
        ("trial=30", ("command line: trial:", "0..29", "n_trials = 30")),
        ("planner.omega_max=[1", ("cannot parse", "planner.omega_max=[1")),
    ],
)
def test_a_bad_override_of_a_single_trial_is_one_short_error(
    tmp_path: Path, override: str, named: tuple[str, ...]
) -> None:
    proc = run_single(override, f"results_dir={tmp_path / 'r'}", cwd=tmp_path)
    assert_short_error(proc, *named)
    assert proc.stdout == ""
    assert not (tmp_path / "r" / "env1").exists()  # nothing ran


def test_a_bad_value_in_a_user_file_names_the_file_not_the_command_line(tmp_path: Path) -> None:
    conf = tmp_path / "myconf" / "human"
    conf.mkdir(parents=True)
    (conf / "bad.yaml").write_text(
        "name: bad\nlabel: H-Bad\nterms:\n  - {kind: tracking, weight: -1.0}\n"
        "  - {kind: control_effort, weight: 1.0e-4}\n"
    )
    proc = run_single(
        "human=bad",
        f"hydra.searchpath=[file://{tmp_path / 'myconf'}]",
        f"results_dir={tmp_path / 'r'}",
        cwd=tmp_path,
    )
    lines = assert_short_error(proc, "human/bad.yaml", "human.terms[0].weight", "-1.0")
    assert "command line" not in lines[0] and "or a command-line override" not in lines[0]


def test_a_single_trial_ends_with_one_line_and_says_when_it_was_skipped(tmp_path: Path) -> None:
    overrides = ("env=env1", "human=indep", "planner=ca", "trial=1", "loop.max_steps=2")
    results = f"results_dir={tmp_path / 'r'}"
    first = run_single(*overrides, results, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    (line,) = first.stdout.strip().splitlines()
    record = tmp_path / "r" / "env1" / "indep" / "ca" / "trial_01" / "record.json"
    assert line.startswith(f"{record}: ok, #Itr 2 (goal not reached in 2 steps), ")
    assert "collision" in line and "PlanTime" in line
    again = run_single(*overrides, results, cwd=tmp_path)
    (line,) = again.stdout.strip().splitlines()
    assert line.startswith(f"{record}: skipped, an ok record of this config is already there")


def test_a_sweep_on_one_worker_shows_progress_and_says_what_it_did(tmp_path: Path) -> None:
    results = tmp_path / "results"
    proc = run_sweep(
        results, "hydra.launcher.n_jobs=1", "hydra.sweeper.max_batch_size=2", cwd=tmp_path
    )
    assert "progress: trials 2/4 (50%) in " in proc.stdout and ", ETA " in proc.stdout
    assert "progress: trials 4/4 (100%)" in proc.stdout
    assert ": ran 4 trials (4 ok, 0 failed)" in proc.stdout
    again = run_sweep(results, "hydra.launcher.n_jobs=1", cwd=tmp_path)
    assert "tiny: all 4 trials were already done; nothing ran" in again.stdout
    assert "0 ok" not in again.stdout


def test_blame_names_the_command_line_only_for_the_keys_it_set() -> None:
    sources = group_sources({"planner": "ca", "human": "indep"})
    error = SettingsError(sources["planner"], "planner.omega_max", -1, "must be > 0")
    assert blame(error, ["planner.omega_max=-1"]).source == COMMAND_LINE
    kept = blame(error, ["planner=ca", "trial=3"])
    assert kept.source == "conf/planner/ca.yaml"
    behaviour = BehaviourError(sources["human"], "terms[0].weight", -5.0, "must be >= 0")
    blamed = blame(behaviour, ["human.terms.0.weight=-5"])
    assert isinstance(blamed, BehaviourError) and blamed.source == COMMAND_LINE
    assert blamed.key == "human.terms[0].weight"
    # Choosing the file on the command line does not make its content the command line's.
    assert blame(behaviour, ["human=indep"]).source == "conf/human/indep.yaml"
    # A whole block set on the command line covers the keys below it.
    assert blame(error, ["planner={safety: ca}"]).source == "conf/planner/ca.yaml"
    assert blame(error, ["+planner.omega_max=-1"]).source == COMMAND_LINE
    top = ConfigError("conf/config.yaml (or a command-line override)", "trial", 99, "0..29")
    assert str(blame(top, ["trial=99"])) == "command line: trial: 0..29 (got 99)"


def test_finished_line_wording() -> None:
    assert finished_line("smoke", 18, 0, 0, 0, 0.4) == (
        "smoke: all 18 trials were already done; nothing ran (0.4 s; "
        "hydra.sweeper.skip_done=false reruns them)"
    )
    assert finished_line("smoke", 18, 5, 1, 0, 52.0) == (
        "smoke finished in 52.0 s: ran 6 trials (5 ok, 1 failed); 12 were already done"
    )
    assert finished_line("tiny", 4, 1, 0, 0, 1.0).endswith(
        "ran 1 trial (1 ok, 0 failed); 3 were already done"
    )


def test_progress_text() -> None:
    assert progress_text(0, 90, 3.0) == "0/90 (0%) in 3 s"
    assert progress_text(30, 90, 60.0) == "30/90 (33%) in 1 min 00 s, ETA 2 min 00 s"
    assert progress_text(90, 90, 60.0) == "90/90 (100%) in 1 min 00 s"
    assert duration_text(3725) == "1 h 02 min"


def test_a_yaml_syntax_error_is_one_line_with_file_line_and_column(tmp_path: Path) -> None:
    """Issue 17: not PyYAML's traceback through Hydra (110 lines)."""
    (tmp_path / "extra" / "human").mkdir(parents=True)
    broken = tmp_path / "extra" / "human" / "broken.yaml"
    broken.write_text("name: broken\nlabel: B\nterms:\n  - {kind: tracking, weight: 1.0\n")
    proc = run_single(
        "human=broken",
        f"hydra.searchpath=[file://{tmp_path / 'extra'}]",
        f"results_dir={tmp_path / 'r'}",
        cwd=tmp_path,
    )
    (line,) = assert_short_error(proc, "YAML syntax error")
    assert line.startswith("error: extra/human/broken.yaml:5:1: YAML syntax error: "), line


def test_an_experiment_without_multirun_warns_that_it_runs_one_trial(tmp_path: Path) -> None:
    proc = run_single("experiment=tiny", f"results_dir={tmp_path / 'r'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    warning = (
        "warning: experiment=tiny without -m runs ONE trial (the values on the command line, "
        "else the defaults of conf/config.yaml); to run its 4 trials: "
        "python -m pipeline.run -m experiment=tiny"
    )
    assert proc.stderr.count(warning) == 1, proc.stderr  # after its line (a refusal stays one line)
    (path,) = (tmp_path / "r").glob("**/record.json")
    # Issue 17: an interpreted solve (the tests run with CASI_NLP_CODEGEN=off) says so, in the
    # trial line and in the record.
    assert "PlanTime" in proc.stdout
    assert "(NLP interpreted in 3 of 3 solves: codegen.mode=off)" in proc.stdout, proc.stdout
    nlp = json.loads(path.read_text())["nlp"]
    assert nlp == {"compiled_steps": 0, "interpreted_steps": 3, "reason": "codegen.mode=off"}


def test_interpreted_solves_and_a_running_compiler_reach_the_trial_line() -> None:
    assert (
        interpreted_text(None) == ""
        and interpreted_text({"compiled_steps": 5, "interpreted_steps": 0, "reason": ""}) == ""
    )
    text = interpreted_text(
        {
            "compiled_steps": 2,
            "interpreted_steps": 9,
            "reason": "compiled NLP not in the cache C; a background compiler (pid 7) is still "
            "building it",
        }
    )
    assert text == (
        " (NLP interpreted in 9 of 11 solves: compiled NLP not in the cache C; a background "
        "compiler (pid 7) is still building it)"
    )
    assert batch_line(4, 4, 9.0, 4, 0, 3) == (
        "progress: trials 4/4 (100%) in 9 s (4 ok, 0 failed, 3 solved interpreted)"
    )
    assert batch_line(4, 4, 9.0, 4, 0) == "progress: trials 4/4 (100%) in 9 s (4 ok, 0 failed)"


def test_the_progress_line_of_records_written_reads_as_a_sentence() -> None:
    """Issue 17: it read "ETA 1 min 20 s written"."""
    line = written_line(2, 6, 40.0)
    assert line == (
        "progress: trials 2/6 (33%) in 40 s, ETA 1 min 20 s (records written while the batch runs)"
    )
