"""Running trials as a campaign does: resume (skip a trial whose ``ok`` record of the same config
exists), never replace an ``ok`` record of another config unsilently, a trial whose files cannot
be written recorded as failed, and the one line that ends a single trial.

``pipeline.run`` (the Hydra entry point) and the sweeper (``hydra_plugins/casi_sweeper``) call
these; nothing here knows Hydra.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import records
from pipeline.campaign import chunks, lock
from pipeline.campaign import record as rec
from pipeline.campaign.provenance import utc_now
from pipeline.campaign.record import execute
from pipeline.loop.context import TrialContext
from pipeline.settings.config import TrialSettings, build_settings

log = logging.getLogger(__name__)

#: Exit status of a command whose config or overrides are invalid (nothing was run).
EXIT_CONFIG = 2
#: Exit status of a single trial that was recorded as failed.
EXIT_FAILED = 1

OVERWRITE_OPTION = "hydra.sweeper.overwrite=true"
"""The override that lets a sweep or a trial replace results computed with another config."""


class OverwriteRefused(RuntimeError):
    """Running would replace results computed with another config; nothing was run."""


def overwrite_problem(settings: TrialSettings, found: records.TrialCheck) -> str | None:
    """Why running ``settings`` would replace an ``ok`` record of another config (or None)."""
    record = found.record
    if found.state != "ok" or record is None:
        return None
    if record.config_hash == records.config_hash(settings.config):
        return None
    differences = records.config_differences(
        record.config, settings.config, ignore=records.BOOKKEEPING_KEYS
    )
    what = records.describe_differences(differences) if differences else "its config_hash"
    return f"{record.key}: its ok record was computed with another config: {what}"


def run_one(
    settings: TrialSettings,
    skip_done: bool = True,
    context: TrialContext | None = None,
    found: records.TrialCheck | None = None,
) -> dict[str, Any]:
    """Run a trial unless an ``ok`` record of the same config exists (and ``skip_done``).

    ``context`` holds the planners and initial models the trial shares with the other trials
    of its owner (:class:`pipeline.loop.context.TrialContext`; default: a fresh one).
    ``found`` is the trial folder's check when the caller has just made it (default: made
    here).
    """
    directory = rec.trial_dir(settings)
    if skip_done:
        if found is None:
            found = records.check_trial(directory, settings.key)
        if found.state == "ok" and overwrite_problem(settings, found) is None:
            return {"status": "skipped", "dir": str(directory)}
    started_at, started = utc_now(), time.perf_counter()
    try:
        with rec.running(settings):
            record = execute(settings, context)
    except OSError as error:  # its folder cannot be written: this trial fails, not the sweep
        return write_failure(settings, error, started_at, time.perf_counter() - started)
    out: dict[str, Any] = {"status": record.status, "dir": str(directory)}
    if record.summary is not None:
        out.update(dataclasses.asdict(record.summary))
    if record.nlp is not None:
        out["nlp"] = dataclasses.asdict(record.nlp)
    elif record.error is not None:
        out["error"] = record.error.message
    return out


def write_failure(
    settings: TrialSettings, error: OSError, started_at: str, wall: float
) -> dict[str, Any]:
    """The result of a trial whose files could not be written (a full disk, a folder made
    read-only): its ``failed`` record, naming the error, if that can be written; else only the
    result, whose error names the folder (the sweep's summary lists it).

    Parameters
    ----------
    settings : TrialSettings
        The trial.
    error : OSError
        What writing raised (``[Errno 28] No space left on device: ...``).
    started_at : str
        When the trial started (UTC).
    wall : float
        Seconds since then.

    Returns
    -------
    dict
        ``{"status": "failed", "dir": ..., "error": ...}``.
    """
    directory = rec.trial_dir(settings)
    message = f"cannot write the trial's files: {error}"
    log.error("%s: %s", settings.key, message)
    try:
        rec.write_trial(settings, rec.failed_record(settings, error, started_at, wall))
    except OSError as again:
        message += f"; its failed record could not be written either ({again.strerror})"
    return {"status": records.STATUS_FAILED, "dir": str(directory), "error": message}


def run_single(settings: TrialSettings, skip_done: bool, overwrite: bool) -> dict[str, Any]:
    """One trial outside a sweep: under the results folder's lock, never replacing an ``ok``
    record of another config unless ``overwrite``.

    Raises
    ------
    pipeline.campaign.lock.ResultsLocked
        A sweep or another trial is writing to the folder.
    OverwriteRefused
        The trial has an ok record computed with another config.
    """
    with lock.holding(settings.results_dir) as held:
        if held.stale is not None:
            log.warning(
                "took over the stale lock of %s (that process is gone)", held.stale.describe()
            )
        directory = rec.trial_dir(settings)
        for leftover in records.leftover_files(settings.results_dir):
            if leftover.parent == directory:
                log.warning("removing %s, left by a process that was killed", leftover)
                leftover.unlink(missing_ok=True)
        found = records.check_trial(directory, settings.key)
        problem = overwrite_problem(settings, found)
        if problem is not None and not overwrite:
            raise OverwriteRefused(
                f"{problem}. Nothing was run: pass {OVERWRITE_OPTION} to replace it, "
                "or write to another results_dir."
            )
        if found.state == "invalid":
            log.warning("recomputing %s: %s", settings.key, found.reason)
        return run_one(settings, skip_done, found=found)


def trial_line(result: Mapping[str, Any]) -> str:
    """The one line that ends a single trial: record path, outcome, #Itr, collisions.

    Parameters
    ----------
    result : Mapping
        What :func:`run_one` returned.

    Returns
    -------
    str
        For example ``results/try/env1/indep/ca/trial_00/record.json: ok, #Itr 11 (goal
        reached), 2 collisions (2 safe, 0 unsafe), PlanTime 0.018 s``.
    """
    path = f"{result['dir']}/{records.RECORD_FILE}"
    status = result["status"]
    if status == "skipped":
        return (
            f"{path}: skipped, an ok record of this config is already there "
            "(hydra.sweeper.skip_done=false reruns it)"
        )
    if status != records.STATUS_OK:
        return f"{path}: FAILED: {result.get('error', '')}".splitlines()[0]
    n_itr = result["n_itr"]
    reached = "goal reached" if result["reached_goal"] else f"goal not reached in {n_itr} steps"
    n = result["n_collisions"]
    return (
        f"{path}: ok, #Itr {n_itr} ({reached}), {n} collision{'' if n == 1 else 's'} "
        f"({result['n_safe_collisions']} safe, {result['n_unsafe_collisions']} unsafe), "
        f"PlanTime {result['plan_time_mean']:.3g} s{interpreted_text(result.get('nlp'))}"
    )


def interpreted_text(nlp: Mapping[str, Any] | None) -> str:
    """``" (NLP interpreted in 12 of 12 solves: ...)"`` after the PlanTime, or ``""``.

    An interpreted solve's PlanTime is several times a compiled one's (same numbers otherwise),
    so the line says so, with the reason (a background compiler still running after the
    command returns included).
    """
    if not nlp or not nlp["interpreted_steps"]:
        return ""
    total = nlp["interpreted_steps"] + nlp["compiled_steps"]
    reason = f": {nlp['reason']}" if nlp.get("reason") else ""
    return f" (NLP interpreted in {nlp['interpreted_steps']} of {total} solves{reason})"


def run_chunk(
    path: Path, skip_done: bool = True, context: TrialContext | None = None
) -> dict[str, Any]:
    """Run every trial of a chunk file in order; one result per trial (``trials``).

    The trials share one :class:`pipeline.loop.context.TrialContext` (``context``, or a new one
    for this chunk): the planners of a unit get one initial model, and each planner is built
    once.
    """
    shared = TrialContext() if context is None else context
    results = []
    for config, sources in chunks.read_chunk(path):
        results.append(run_one(build_settings(config, sources), skip_done, shared))
    return {"status": "chunk", "trials": results}
