"""A trial's record: run it safely, assemble the record from what it computed, write it.

The record's fields are defined once, in :mod:`records.schema`; this module fills them in
(config, seed, provenance) and writes the trial folder through :mod:`records.files`:
``trajectory.npz`` first, ``record.json`` last, both atomically. The presence of a
``record.json`` that passes :func:`records.check_trial` with the same ``config_hash`` is what
marks a trial done for a resumed sweep.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
import traceback
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import records
from pipeline.campaign.provenance import code_version, environment_info, utc_now
from pipeline.loop.context import TrialContext
from pipeline.loop.seeds import trial_seed
from pipeline.loop.trial import TrialOutcome, run_trial
from pipeline.settings.config import TrialSettings


def provenance(started_at: str, finished_at: str | None, wall: float | None) -> records.Provenance:
    """Code version, environment and timing of a trial."""
    code, env = code_version(), environment_info()
    return records.Provenance(
        git_commit=code["git_commit"],
        git_dirty=code["git_dirty"],
        packages=env["packages"],
        python=env["python"],
        platform=env["platform"],
        machine=env["machine"],
        hostname=env["hostname"],
        started_at=started_at,
        finished_at=finished_at,
        wall_time_s=wall,
    )


def trial_dir(settings: TrialSettings) -> Path:
    """The folder of the trial of ``settings`` (:func:`records.trial_dir`)."""
    return records.trial_dir(settings.results_dir, settings.key)


def ok_record(settings: TrialSettings, outcome: TrialOutcome) -> records.TrialRecord:
    """The ``ok`` record of a finished trial."""
    return records.TrialRecord(
        schema_version=records.SCHEMA_VERSION,
        status=records.STATUS_OK,
        error=None,
        experiment=settings.experiment,
        key=settings.key,
        seed=outcome.seed,
        config=settings.config,
        config_hash=records.config_hash(settings.config),
        provenance=provenance(outcome.started_at, outcome.finished_at, outcome.summary.wall_time_s),
        omega_max_judged=settings.planner_config.omega_max_judged,
        gp=outcome.gp,
        steps=outcome.steps,
        summary=outcome.summary,
        nlp=outcome.nlp,
    )


def failed_record(
    settings: TrialSettings,
    error: BaseException | records.TrialError,
    started_at: str,
    wall: float | None,
) -> records.TrialRecord:
    """The record of a trial that raised (or whose worker died): key, seed, config and why."""
    if isinstance(error, BaseException):
        error = records.TrialError(
            type=type(error).__name__,
            message=str(error),
            traceback="".join(traceback.format_exception(error)),
        )
    key = settings.key
    return records.TrialRecord(
        schema_version=records.SCHEMA_VERSION,
        status=records.STATUS_FAILED,
        error=error,
        experiment=settings.experiment,
        key=key,
        seed=trial_seed(settings.base_seed, key.env, key.human, key.trial),
        config=settings.config,
        config_hash=records.config_hash(settings.config),
        provenance=provenance(started_at, utc_now(), wall),
        omega_max_judged=settings.planner_config.omega_max_judged,
    )


def write_trial(
    settings: TrialSettings,
    record: records.TrialRecord,
    trajectory: records.Trajectory | None = None,
) -> Path:
    """Write a trial's folder: its trajectory first (if stored, ``loop.store_trajectory``),
    then its record; never leaves an earlier run's trajectory beside a new record."""
    directory = trial_dir(settings)
    if trajectory is not None and settings.loop.store_trajectory:
        records.write_trajectory(directory, trajectory)
    else:
        (directory / records.TRAJECTORY_FILE).unlink(missing_ok=True)
    return records.write_record(directory, record)


@contextlib.contextmanager
def running(settings: TrialSettings) -> Iterator[Path]:
    """Mark the trial's folder as being run by this process while the block runs.

    The marker (``.running``: pid, host, start time) is what tells a sweeper whose worker
    died which trials that worker was running; it is removed when the block ends, also on an
    exception, and is left behind only by a process that was killed.
    """
    marker = trial_dir(settings) / records.RUNNING_FILE
    about = {"pid": os.getpid(), "host": socket.gethostname(), "started_at": utc_now()}
    records.write_bytes_atomic(marker, json.dumps(about).encode())
    try:
        yield marker
    finally:
        marker.unlink(missing_ok=True)


def read_running(directory: Path) -> dict[str, Any] | None:
    """The running marker of a trial folder (:func:`running`), or None if it has none."""
    try:
        data = records.read_json(directory / records.RUNNING_FILE)
    except records.RecordError:
        return None
    return data if isinstance(data, dict) else None


#: Record fields that measure time or place, not what the trial computed.
VOLATILE_KEYS = frozenset(
    {"provenance", "plan_time", "plan_time_mean", "wall_time_s", "planner_build_time_s"}
)


def strip_volatile(obj: Any) -> Any:
    """A copy of a record's JSON without timings, timestamps and provenance (determinism)."""
    if isinstance(obj, Mapping):
        return {k: strip_volatile(v) for k, v in obj.items() if k not in VOLATILE_KEYS}
    if isinstance(obj, list | tuple):
        return [strip_volatile(v) for v in obj]
    return obj


def execute(settings: TrialSettings, context: TrialContext | None = None) -> records.TrialRecord:
    """Run and write one trial; a trial that raises is written as ``failed``, never lost.

    Parameters
    ----------
    settings : TrialSettings
        The trial.
    context : TrialContext, optional
        The built planners and initial models it shares with other trials (default: none).

    Returns
    -------
    records.TrialRecord
        The record that was written.
    """
    started_at, started = records.utc_now(), time.perf_counter()
    try:
        outcome = run_trial(settings, context=context)
    except Exception as error:  # a failing trial is recorded, the sweep goes on (S9)
        record = failed_record(settings, error, started_at, time.perf_counter() - started)
        write_trial(settings, record)
        return record
    record = ok_record(settings, outcome)
    write_trial(settings, record, outcome.trajectory)
    return record
