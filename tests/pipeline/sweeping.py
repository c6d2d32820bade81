"""Helpers of the sweep tests: run a real sweep in a subprocess and read what it wrote."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from records import (
    MANIFEST_FILE,
    STATUS_OK,
    SUMMARY_FILE,
    TRAJECTORY_FILE,
    TrialKey,
    record_paths,
    trial_dir,
)

REPO = Path(__file__).resolve().parents[2]
CONF = REPO / "conf"
#: The tiny experiment's grid (conf/experiment/tiny.yaml): env1 x indep x {ca, casi_06} x 2.
TINY_KEYS = tuple(
    ("env1", "indep", planner, trial) for planner in ("ca", "casi_06") for trial in (0, 1)
)


def tiny_trial_dir(results: Path, planner: str, trial: int) -> Path:
    """The folder of one trial of the tiny experiment (env1, indep) under ``results``."""
    return trial_dir(results, TrialKey("env1", "indep", planner, trial))


#: Longest a tiny sweep may take before the test fails instead of hanging.
SWEEP_TIMEOUT_S = 240

Key = tuple[str, str, str, int]


def sweep_env(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment of a sweep subprocess: single-threaded BLAS, no user Hydra settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("HYDRA_")}
    env.update({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    env.update(extra or {})
    return env


#: The local launcher's worker count in a test's sweep that names no launcher setting: one
#: worker runs the jobs in the sweep's own process (joblib's sequential backend), which spares
#: every sweep of the suite the start-up of a worker per core (imports, planner builds). Tests
#: of parallel workers, kills and signals ask for ``hydra.launcher.n_jobs=2`` themselves.
TEST_WORKERS = "hydra.launcher.n_jobs=1"


def sweep_command(results_dir: Path, *overrides: str, experiment: str = "tiny") -> list[str]:
    """``python -m pipeline.run -m experiment=... results_dir=... OVERRIDES`` (on one worker
    unless an override names the launcher: :data:`TEST_WORKERS`)."""
    workers = [] if any("launcher" in o for o in overrides) else [TEST_WORKERS]
    return [
        sys.executable,
        "-m",
        "pipeline.run",
        "-m",
        f"experiment={experiment}",
        f"results_dir={results_dir}",
        *workers,
        *overrides,
    ]


def run_command(
    command: Sequence[str], cwd: Path, env: Mapping[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run a command of the project to the end (sweep environment, output captured)."""
    return subprocess.run(
        list(command),
        cwd=cwd,
        env=sweep_env(env),
        capture_output=True,
        text=True,
        timeout=SWEEP_TIMEOUT_S,
        check=False,
    )


def trial_command(results_dir: Path, *overrides: str) -> list[str]:
    """``python -m pipeline.run experiment=tiny results_dir=... OVERRIDES``: one trial, no -m."""
    return [
        sys.executable,
        "-m",
        "pipeline.run",
        "experiment=tiny",
        f"results_dir={results_dir}",
        *overrides,
    ]


def run_sweep(
    results_dir: Path,
    *overrides: str,
    cwd: Path,
    env: Mapping[str, str] | None = None,
    check: bool = True,
) -> subprocess.CompletedProcess[str]:
    """Run a sweep to the end; with ``check``, fail the test on a non-zero exit with its output."""
    proc = run_command(sweep_command(results_dir, *overrides), cwd, env)
    if check and proc.returncode != 0:
        raise AssertionError(
            f"sweep exited {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
        )
    return proc


def read_records(results_dir: Path) -> dict[Key, dict[str, Any]]:
    """All records by (env, human, planner, trial); every file must be valid JSON."""
    out: dict[Key, dict[str, Any]] = {}
    for path in record_paths(results_dir):
        record = json.loads(path.read_text())  # raises on a torn or corrupt file
        k = record["key"]
        key = (k["env"], k["human"], k["planner"], int(k["trial"]))
        assert key not in out, f"two records of {key}"
        assert path.parent == trial_dir(results_dir, TrialKey(*key)), f"{path} holds {key}"
        out[key] = record
    return out


def manifest_keys(results_dir: Path) -> list[Key]:
    """The trials ``manifest.json`` expects, in its order."""
    manifest = json.loads((results_dir / MANIFEST_FILE).read_text())
    return [(t["env"], t["human"], t["planner"], int(t["trial"])) for t in manifest["trials"]]


def summary(results_dir: Path) -> dict[str, Any]:
    """``sweep_summary.json``."""
    data: dict[str, Any] = json.loads((results_dir / SUMMARY_FILE).read_text())
    return data


def assert_all_ok(results_dir: Path, keys: Sequence[Key]) -> dict[Key, dict[str, Any]]:
    """Exactly one ``ok`` record per expected trial, with its trajectory, and nothing else."""
    records = read_records(results_dir)
    assert sorted(records) == sorted(keys), f"records {sorted(records)} != expected {sorted(keys)}"
    for key, record in records.items():
        assert record["status"] == STATUS_OK, (key, record.get("error"))
        assert (trial_dir(results_dir, TrialKey(*key)) / TRAJECTORY_FILE).is_file()
    return records


def snapshot(results_dir: Path) -> dict[Path, bytes]:
    """The bytes of every finished trial's files (``record.json``, ``trajectory.npz``)."""
    out = {}
    for path in record_paths(results_dir):
        for name in (path.name, TRAJECTORY_FILE):
            if (path.parent / name).is_file():
                out[path.parent / name] = (path.parent / name).read_bytes()
    return out


def assert_unchanged(before: dict[Path, bytes]) -> None:
    """Every file of ``before`` still holds the same bytes."""
    changed = [p for p, data in before.items() if not p.is_file() or p.read_bytes() != data]
    assert changed == [], f"finished trial files changed: {changed}"
