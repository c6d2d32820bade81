"""The study's sweeper: Hydra's basic sweeper plus pre-flight, lock, manifest, resume, recovery.

Before any trial starts it composes the config of every job and validates it with
:func:`pipeline.settings.config.build_settings` (a bad override fails here, naming the file, key and
value), and checks the launch options. Then, holding the results folder's lock
(:mod:`pipeline.campaign.lock`: a second sweep into the folder refuses at once, naming the holder),
it

* refuses, naming the differing keys, a sweep whose config differs from the folder's manifest
  (other than by the trials it adds) or that would replace an ``ok`` record computed with
  another config, unless ``hydra.sweeper.overwrite=true``;
* checks every trial that has a record (:func:`records.check_trial`): an ``ok`` record of the
  same config that passes is done; one that does not is recomputed, with the reason printed;
* removes the temporary files and running markers that a killed run left behind, and says so;
* writes ``DIR/manifest.json`` (the folder's whole grid: the earlier trials and the new ones).

The rest go to the configured launcher (local joblib workers by default, or Ray / Slurm,
docs/cluster.md) in batches, with a summary in ``DIR/sweep_summary.json`` at the end.
``hydra.sweeper.dry_run=true`` stops after the pre-flight and the manifest and prints what would
run.

Composing 1350 configs one by one costs most of a minute, so jobs that differ only in ``trial``
share one composition: the trial index changes nothing else in the config.

The launcher gets one job per *chunk* of trials (:mod:`pipeline.campaign.chunks`): the three
planners
of an (environment, behaviour, trial) run back to back in one process and share the initial
dataset and GP fit, and a job's set-up is paid once per chunk instead of once per trial. The
chunks' trial configs are the ones composed here; each trial still writes its own record.
Progress is reported while the jobs run, from the records that appear.

A worker process that dies (SIGKILL, out of memory) ends the launcher's batch: the trials that
finished keep their records, the one whose worker died gets a ``failed`` record naming the
signal (its running marker, :func:`pipeline.campaign.record.running`, says which it was), and the
sweep
goes on. A sweep with any failed trial exits 1 after its summary.
"""

import contextlib
import dataclasses
import logging
import multiprocessing
import os
import re
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.config_loader import ConfigLoader
from hydra.core.object_type import ObjectType
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobStatus, configure_log
from omegaconf import OmegaConf

import records
from envs2d.validation import ConfigError
from pipeline.campaign import chunks, lock
from pipeline.campaign import record as rec
from pipeline.campaign.manifest import manifest_conflicts, merged, new_manifest, shared_config
from pipeline.campaign.progress import progress_text
from pipeline.campaign.provenance import code_version, provenance_warning, utc_now
from pipeline.campaign.runner import OVERWRITE_OPTION, overwrite_problem
from pipeline.settings.config import (
    AT_LEAST_ONE,
    POSITIVE,
    Range,
    SettingsError,
    TrialSettings,
    blame,
    build_settings,
    group_sources,
    searched_dirs,
)
from records import TrialKey

log = logging.getLogger(__name__)

#: Seconds between two looks at the records while the jobs run (progress lines).
PROGRESS_POLL_S = 2.0
#: A progress line at least every this many seconds, and whenever another tenth is done.
PROGRESS_EVERY_S = 30.0
PROGRESS_STEPS = 10
#: Chunk files of a sweep, under its Hydra sweep folder.
CHUNK_DIR = "chunks"
#: Config groups per pre-flight process: fewer groups are composed in the sweep's process.
PARALLEL_PREFLIGHT_GROUPS = 8
#: Jobs listed one by one by a dry run (``hydra.sweeper.dry_run=true``).
DRY_RUN_SHOWN = 10
#: Refusals listed one by one before the rest are counted.
LISTED = 10
#: Where launch options come from, for error messages.
LAUNCH_SOURCE = "the sweep's launch options (a command-line override or conf/hydra/launcher)"
#: Launch options that are counts of jobs, workers or CPUs, and their ranges. joblib's n_jobs
#: also takes its default -1, "one worker per core".
LAUNCH_RANGES: dict[str, tuple[Range, bool]] = {
    "hydra.sweeper.max_batch_size": (AT_LEAST_ONE, True),
    "hydra.launcher.n_jobs": (AT_LEAST_ONE, True),
    "hydra.launcher.array_parallelism": (AT_LEAST_ONE, True),
    "hydra.launcher.num_cpus": (POSITIVE, False),
}
"""Key -> (range, whether the value must be an integer)."""


class SweepInterrupted(KeyboardInterrupt):
    """SIGTERM or SIGINT reached the sweep's main process.

    A KeyboardInterrupt, so that joblib's ``Parallel`` aborts the way it does on Ctrl-C: it
    kills its loky workers before the exception leaves it. The default SIGTERM action ended
    the main process at once and left the workers running under pid 1, still writing records
    into a folder whose lock was free again.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, frame: Any) -> None:
    raise SweepInterrupted(signum)


@contextlib.contextmanager
def _signals_end_the_sweep() -> Any:
    """SIGTERM and SIGINT raise :class:`SweepInterrupted` in the main thread while the block
    runs (Python runs signal handlers there only); the previous handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _interrupt) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def stop_local_workers() -> None:
    """Kill the worker processes of joblib's reusable loky executor, if this process has one,
    and wait for them (idle workers would otherwise outlive the sweep for loky's idle timeout).
    Ray and Slurm workers belong to their cluster and are left alone."""
    loky = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(loky, "_executor", None) if loky is not None else None
    if executor is not None:
        with contextlib.suppress(Exception):
            executor.shutdown(wait=True, kill_workers=True)


class SweepConfigError(ValueError):
    """A job of the sweep is invalid, or the sweep would overwrite results; raised before any
    trial starts."""


#: A validated job: its overrides, settings and config-file sources.
_Validated = tuple[tuple[str, ...], TrialSettings, dict[str, str]]
#: A group of jobs: ``(number, overrides)`` with the job's 1-based number in the sweep.
_Group = Sequence[tuple[int, Sequence[str]]]
#: Validates one group (given the sweep's job count); raises SweepConfigError.
_Validate = Callable[[_Group, int], list[Any]]
#: What forked pre-flight processes call (set only around the pool).
_PREFLIGHT_VALIDATE: _Validate | None = None


def _default_signals() -> None:
    """A pre-flight process's initializer: SIGTERM and SIGINT back to their default actions.

    The fork inherits :func:`_interrupt` from the sweep; the pool ends its idle processes
    with SIGTERM when the pre-flight is done, and each one printed a SweepInterrupted
    traceback on its way out."""
    for number in (signal.SIGTERM, signal.SIGINT):
        signal.signal(number, signal.SIG_DFL)


def _validate_in_child(group: _Group, total: int) -> list[Any] | str:
    """Validate one group in a forked pre-flight process; an error comes back as its message."""
    assert _PREFLIGHT_VALIDATE is not None
    try:
        return _PREFLIGHT_VALIDATE(group, total)
    except SweepConfigError as error:  # not every config error pickles: send the message
        return str(error)


def validate_groups(validate: _Validate, groups: Sequence[_Group], total: int) -> list[list[Any]]:
    """``validate`` every group, in forked processes when there are many; results in order.

    Composition is the pre-flight's cost (~0.2 s of CPU per group); the submitting machine's
    cores do it in parallel while the workers have not started yet. With fewer than
    :data:`PARALLEL_PREFLIGHT_GROUPS` groups per process, or without ``fork``, everything runs
    here. Either way the first invalid job (in group order) is the one reported.
    """
    processes = min(os.cpu_count() or 1, len(groups) // PARALLEL_PREFLIGHT_GROUPS)
    if processes < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [validate(g, total) for g in groups]
    global _PREFLIGHT_VALIDATE
    _PREFLIGHT_VALIDATE = validate
    try:
        with multiprocessing.get_context("fork").Pool(processes, _default_signals) as pool:
            outcomes = pool.starmap(_validate_in_child, [(g, total) for g in groups], chunksize=1)
    finally:
        _PREFLIGHT_VALIDATE = None
    out = []
    for outcome in outcomes:
        if isinstance(outcome, str):
            raise SweepConfigError(outcome)
        out.append(outcome)
    return out


@dataclass(frozen=True)
class PlannedTrial:
    """One job of the sweep after pre-flight."""

    overrides: tuple[str, ...]
    settings: TrialSettings
    directory: Path
    done: bool
    sources: dict[str, str]
    """Config group -> file, for error messages (the job's chunk file holds them)."""

    @property
    def key(self) -> TrialKey:
        """The trial's place in the grid."""
        return self.settings.key


@dataclass(frozen=True)
class JobOutcome:
    """How one trial of the sweep ended."""

    trial: PlannedTrial
    status: str
    """``ok``, ``failed`` or ``skipped`` (the job found the trial done)."""
    error: str | None = None
    interpreted: bool = False
    """Some of the trial's solves evaluated the NLP interpreted (its PlanTime is slower)."""


class _SearchPathGlobLoader:
    """Hydra's config loader, with ``glob(...)`` also listing the run's ``hydra.searchpath``.

    Hydra 1.3 evaluates a sweep such as ``human=glob(*)`` against the primary config's search
    path only, so a behaviour added in a user's own config directory
    (``hydra.searchpath=[file://DIR]``, S9) would be silently left out of the sweep. Everything
    else is delegated unchanged.
    """

    def __init__(self, loader: Any, config_name: str | None, overrides: Sequence[str]) -> None:
        self._loader = loader
        self._config_name = config_name
        self._overrides = list(overrides)

    def get_group_options(
        self,
        group_name: str,
        results_filter: ObjectType | None = ObjectType.CONFIG,
        config_name: str | None = None,
        overrides: list[str] | None = None,
    ) -> list[str]:
        options: list[str] = self._loader.get_group_options(
            group_name,
            results_filter=results_filter,
            config_name=config_name or self._config_name,
            overrides=[*self._overrides, *(overrides or [])],
        )
        return options

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loader, name)


def _trial_of(overrides: Sequence[str]) -> int | None:
    for o in overrides:
        if o.startswith("trial="):
            return int(o.split("=", 1)[1])
    return None


def _listed(lines: Sequence[str]) -> str:
    shown = [f"  {line}" for line in lines[:LISTED]]
    if len(lines) > LISTED:
        shown.append(f"  ... and {len(lines) - LISTED} more")
    return "\n".join(shown)


def death_of(error: BaseException) -> str:
    """The signal or exit code that ended a worker, as the launcher reported it."""
    text = str(error)
    signals = sorted(set(re.findall(r"SIG[A-Z0-9]+(?:\(-?\d+\))?", text)))
    if signals:
        return ", ".join(signals)
    first = text.strip().splitlines()[0] if text.strip() else ""
    return f"{type(error).__name__}: {first}" if first else type(error).__name__


@dataclass
class _Tally:
    """How the trials a sweep ran ended, counted as their jobs return."""

    n_ok: int = 0
    n_failed: int = 0
    n_skipped: int = 0
    """Trials a job found done (a concurrent sweep wrote them)."""
    n_interpreted: int = 0
    """Trials that solved (some of) their NLPs interpreted."""
    failures: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    """Per failed trial: its key's fields, ``error`` and ``dir``."""

    def add(self, outcome: JobOutcome) -> None:
        """Count one trial's outcome."""
        self.n_interpreted += outcome.interpreted
        if outcome.status == records.STATUS_OK:
            self.n_ok += 1
        elif outcome.status == "skipped":
            self.n_skipped += 1
        else:
            self.n_failed += 1
            self.failures.append(
                {
                    **dataclasses.asdict(outcome.trial.key),
                    "error": outcome.error,
                    "dir": str(outcome.trial.directory),
                }
            )

    def batch_line(self, done: int, total: int, run_started: float) -> str:
        """:func:`batch_line` after ``done`` of ``total`` trials, timed from ``run_started``."""
        elapsed = time.perf_counter() - run_started
        return batch_line(done, total, elapsed, self.n_ok, self.n_failed, self.n_interpreted)

    def summary(
        self, experiment: str, n_trials: int, n_run: int, wall: float, workers: int, n_jobs: int
    ) -> dict[str, Any]:
        """The sweep's summary (``sweep_summary.json``)."""
        return {
            "experiment": experiment,
            "finished_at": utc_now(),
            "n_trials": n_trials,
            "n_already_done": n_trials - n_run,
            "n_run": n_run,
            "n_ok": self.n_ok,
            "n_failed": self.n_failed,
            "n_skipped_by_job": self.n_skipped,
            "wall_time_s": wall,
            "workers": workers,
            "n_jobs": n_jobs,
            "failures": self.failures,
        }

    def report(self, experiment: str, n_trials: int, wall: float) -> None:
        """Log the sweep's last line and every failed trial."""
        log.info(
            "%s",
            finished_line(experiment, n_trials, self.n_ok, self.n_failed, self.n_skipped, wall),
        )
        for f in self.failures:
            log.warning(
                "FAILED %s/%s/%s/trial_%02d: %s",
                f["env"],
                f["human"],
                f["planner"],
                f["trial"],
                f["error"],
            )
        if self.failures:
            log.error(
                "%d trial(s) failed; rerun the same command to retry only the failed trials",
                len(self.failures),
            )


class TrialSweeper(BasicSweeper):
    """See the module docstring; configured by ``hydra/sweeper=trials``."""

    def __init__(
        self,
        params: dict[str, str] | None = None,
        max_batch_size: int | None = None,
        skip_done: bool = True,
        dry_run: bool = False,
        chunking: bool = True,
        overwrite: bool = False,
    ) -> None:
        super().__init__(max_batch_size=max_batch_size, params=params)
        self.skip_done = skip_done
        self.dry_run = dry_run
        self.chunking = chunking
        self.overwrite = overwrite
        self._n_jobs = 0
        """Launcher jobs of this sweep so far (their numbers and chunk file names)."""
        self._chunk_path: Path | None = None
        self.command_line: list[str] = []
        """The overrides given on the command line (an invalid value is blamed on them)."""

    # ------------------------------------------------------------------ pre-flight

    def _compose(self, overrides: Sequence[str]) -> tuple[dict[str, Any], dict[str, str]]:
        assert self.hydra_context is not None and self.config is not None
        try:
            cfg = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
            choices = cast(dict[str, Any], OmegaConf.to_container(cfg.hydra.runtime.choices))
            search = searched_dirs(OmegaConf.to_container(cfg.hydra.runtime.config_sources))
            task = OmegaConf.masked_copy(cfg, [str(k) for k in cfg if k != "hydra"])
            plain = cast(
                dict[str, Any], OmegaConf.to_container(task, resolve=True, throw_on_missing=True)
            )
        except Exception as error:  # composition errors name the override; say which job
            first = next((x.strip() for x in str(error).splitlines() if x.strip()), repr(error))
            raise SweepConfigError(
                f"cannot compose job {' '.join(overrides)}: {first}; no trial was started"
            ) from error
        return plain, group_sources(choices, search=search)

    def _validate_group(self, jobs: _Group, total: int) -> list[_Validated]:
        """Compose the first job of a group once and build every job's settings from it.

        ``jobs`` are ``(number, overrides)`` with the job's 1-based number among ``total``.
        """
        base, sources = self._compose(jobs[0][1])
        out = []
        for number, job in jobs:
            config = dict(base)
            trial = _trial_of(job)
            if trial is not None:
                config["trial"] = trial
            try:
                settings = build_settings(config, sources)
            except ConfigError as error:
                own = [o for o in job if o not in self.command_line]
                raise SweepConfigError(
                    f"{blame(error, self.command_line)}\n  in job {number} of {total} "
                    f"({' '.join(own)}); no trial was started"
                ) from error
            except ValueError as error:
                raise SweepConfigError(
                    f"invalid job {number} of {total} ({' '.join(job)}): {error}; "
                    "no trial was started"
                ) from error
            out.append((tuple(job), settings, sources))
        return out

    def plan(self, jobs: Sequence[Sequence[str]]) -> list[PlannedTrial]:
        """Validate every job; raise before anything runs (reads and writes no results)."""
        groups: dict[tuple[str, ...], list[tuple[int, Sequence[str]]]] = {}
        for number, job in enumerate(jobs, start=1):
            group = tuple(o for o in job if not o.startswith("trial="))
            groups.setdefault(group, []).append((number, job))
        validated = {
            job: (settings, sources)
            for group in validate_groups(self._validate_group, list(groups.values()), len(jobs))
            for job, settings, sources in group
        }
        planned: list[PlannedTrial] = []
        seen: dict[TrialKey, tuple[str, ...]] = {}
        for job in jobs:
            settings, sources = validated[tuple(job)]
            key = settings.key
            if key in seen:
                raise SweepConfigError(
                    f"jobs {' '.join(seen[key])} and {' '.join(job)} are the same trial {key}"
                )
            seen[key] = tuple(job)
            try:
                directory = records.trial_dir(settings.results_dir, key)
            except records.LayoutError as error:
                raise SweepConfigError(
                    f"job {' '.join(job)}: {error}; no trial was started"
                ) from error
            planned.append(PlannedTrial(tuple(job), settings, directory, False, sources))
        return planned

    def check_launch_options(self) -> None:
        """Batch size and counts of workers and CPUs in range (:data:`LAUNCH_RANGES`)."""
        assert self.config is not None
        for key, (allowed, integer) in LAUNCH_RANGES.items():
            value = OmegaConf.select(self.config, key, default=None)
            if value is None or (key == "hydra.launcher.n_jobs" and value == -1):
                continue
            kind = int if integer else int | float
            if isinstance(value, bool) or not isinstance(value, kind) or not allowed.admits(value):
                wanted = f"{'an integer' if integer else 'a number'} {allowed}"
                if key == "hydra.launcher.n_jobs":
                    wanted += " or -1 (one worker per core)"
                raise SettingsError(LAUNCH_SOURCE, key, value, f"expected {wanted}")

    # ------------------------------------------------------------------ sweep

    def _n_workers(self) -> int:
        """Trials the launcher runs at once: sizes the batches and goes into the summary."""
        assert self.config is not None
        n_jobs = OmegaConf.select(self.config, "hydra.launcher.n_jobs", default=None)
        if isinstance(n_jobs, int) and n_jobs > 0:  # joblib
            return n_jobs
        ask = getattr(self.launcher, "n_workers", None)  # ray_cluster: the cluster's CPUs
        if callable(ask):
            return int(ask())
        parallelism = OmegaConf.select(
            self.config, "hydra.launcher.array_parallelism", default=None
        )
        if isinstance(parallelism, int) and parallelism > 0:  # submitit_slurm
            return parallelism
        return os.cpu_count() or 1

    # ------------------------------------------------------------------ under the lock

    def _remove_leftovers(self, results_dir: Path) -> None:
        """Temporary files and running markers: nobody else writes here while we hold the lock."""
        leftovers = records.leftover_files(results_dir)
        for path in leftovers:
            path.unlink(missing_ok=True)
        if leftovers:
            log.warning(
                "removed %d file(s) left by a run that was killed mid-write or mid-trial:\n%s",
                len(leftovers),
                _listed([str(p) for p in leftovers]),
            )

    def resume(self, planned: Sequence[PlannedTrial]) -> list[PlannedTrial]:
        """Mark the trials that are done; say why a record is recomputed; refuse overwrites.

        Raises
        ------
        SweepConfigError
            A trial's ``record.json`` is not a file (it cannot be replaced), or (without
            ``overwrite``) an ``ok`` record was computed with another config.
        """
        out: list[PlannedTrial] = []
        blocked: list[str] = []
        conflicts: list[str] = []
        untrusted: list[str] = []
        for p in planned:
            path = p.directory / records.RECORD_FILE
            if path.is_symlink() or (path.exists() and not path.is_file()):
                blocked.append(f"{path} is not a file")
                continue
            found = records.check_trial(p.directory, p.key)
            problem = overwrite_problem(p.settings, found)
            if problem is not None:
                conflicts.append(problem)
            elif found.state == "invalid":
                untrusted.append(f"{p.key}: {found.reason}")
            done = self.skip_done and found.state == "ok" and problem is None
            out.append(dataclasses.replace(p, done=done))
        if blocked:
            raise SweepConfigError(
                f"{len(blocked)} trial record(s) cannot be written; nothing was run; "
                f"remove them:\n{_listed(blocked)}"
            )
        if conflicts and not self.overwrite:
            raise SweepConfigError(
                f"{len(conflicts)} ok record(s) were computed with another config; nothing was "
                f"run. Pass {OVERWRITE_OPTION} to recompute and replace them, or write to "
                f"another results_dir:\n{_listed(conflicts)}"
            )
        for line in conflicts:
            log.warning("will replace (%s): %s", OVERWRITE_OPTION, line)
        for line in untrusted:
            log.warning("recomputing %s", line)
        return out

    def manifest_for(
        self, results_dir: Path, experiment: str, planned: Sequence[PlannedTrial]
    ) -> records.Manifest:
        """The manifest to write: this sweep's, extended by the folder's earlier trials.

        Raises
        ------
        SweepConfigError
            (without ``overwrite``) The folder holds another experiment or another shared
            config; the message names the differing keys.
        """
        new = new_manifest(
            experiment,
            [p.key for p in planned],
            shared_config([p.settings.config for p in planned]),
        )
        old = records.read_manifest(results_dir)
        if old is None:
            return new
        conflicts = manifest_conflicts(old, new)
        if not conflicts:
            return merged(old, new)
        where = results_dir / records.MANIFEST_FILE
        if not self.overwrite:
            raise SweepConfigError(
                f"{where} describes another sweep; this one differs in "
                f"{'; '.join(conflicts)}. Nothing was run. Pass {OVERWRITE_OPTION} to replace "
                "the manifest (and recompute the trials whose config changed), or write to "
                "another results_dir."
            )
        log.warning("replacing %s (%s): %s", where, OVERWRITE_OPTION, "; ".join(conflicts))
        return new

    # ------------------------------------------------------------------ running

    def _jobs(self, trials: Sequence[PlannedTrial], workers: int) -> list[list[PlannedTrial]]:
        """The launcher jobs of a batch: chunks of whole units (or one trial each, unchunked).

        Trials of one unit differ only in the planner: they share the initial model.
        """
        if not self.chunking:
            return [[p] for p in trials]
        keys = [tuple(o for o in p.overrides if not o.startswith("planner=")) for p in trials]
        return chunks.chunks(trials, keys, workers)

    def _chunk_dir(self) -> Path:
        """A new folder for this sweep's chunk files (absolute: cluster workers read it)."""
        assert self.config is not None
        sweep_dir = Path(str(OmegaConf.select(self.config, "hydra.sweep.dir"))).resolve()
        stamp = utc_now().replace(":", "").replace("-", "").replace(".", "")
        return sweep_dir / CHUNK_DIR / f"{stamp}_{os.getpid()}"

    def _outcome_on_disk(self, p: PlannedTrial, since: float) -> JobOutcome | None:
        """The outcome a job wrote to its trial folder at or after ``since`` (None if none)."""
        path = p.directory / records.RECORD_FILE
        try:
            if path.stat().st_mtime < since:
                return None
        except OSError:
            return None
        found = records.check_trial(p.directory, p.key)
        if found.state == "ok":
            return JobOutcome(p, records.STATUS_OK)
        if found.state == "failed" and found.record is not None and found.record.error:
            return JobOutcome(p, records.STATUS_FAILED, found.record.error.message)
        return None

    def _worker_died(self, p: PlannedTrial, error: BaseException) -> JobOutcome:
        """Write the ``failed`` record of a trial whose worker process died while running it."""
        marker = rec.read_running(p.directory) or {}
        if isinstance(error, OSError):  # the job itself raised it: no process died
            kind = "OSError"
            message = f"the job running this trial could not read or write a file: {error}"
        else:
            kind = "WorkerDied"
            message = (
                f"the worker process running this trial (pid {marker.get('pid', '?')} on "
                f"{marker.get('host', '?')}) died: {death_of(error)}. A kill by the "
                "out-of-memory killer or a crash in native code ends a worker this way; rerun "
                "the sweep to retry it"
            )
        cause = records.TrialError(
            type=kind, message=message, traceback=f"{type(error).__name__}: {error}"
        )
        started = str(marker.get("started_at") or utc_now())
        try:
            rec.write_trial(p.settings, rec.failed_record(p.settings, cause, started, None))
            (p.directory / records.RUNNING_FILE).unlink(missing_ok=True)
        except OSError as unwritable:  # the summary names it instead (it lists every failure)
            message += f"; its failed record could not be written ({unwritable})"
        log.error("%s: %s", p.key, message)
        return JobOutcome(p, records.STATUS_FAILED, message)

    def _launch(self, trials: Sequence[PlannedTrial], workers: int) -> list[JobOutcome]:
        """Run some trials as chunk jobs; if a worker dies, recover (:meth:`_recover`)."""
        assert self.launcher is not None and self.config is not None
        assert self._chunk_path is not None
        jobs = self._jobs(trials, workers)
        job_overrides = []
        for number, chunk in enumerate(jobs, start=self._n_jobs):
            path = self._chunk_path / f"chunk_{number:05d}.json"
            chunks.write_chunk(path, [(p.settings.config, p.sources) for p in chunk])
            job_overrides.append([*chunk[0].overrides, chunks.chunk_override(path)])
        for p in trials:  # a marker left by an earlier death in this sweep
            (p.directory / records.RUNNING_FILE).unlink(missing_ok=True)
        since = time.time()
        first = self._n_jobs
        self._n_jobs += len(jobs)
        try:
            results = self.launcher.launch(job_overrides, initial_job_idx=first)
        except Exception as died:  # a worker died: joblib's TerminatedWorkerError, Ray's ...
            return self._recover(trials, died, since, workers)
        finally:
            # A launcher that runs jobs in this process (joblib with n_jobs=1) applies each
            # job's logging config (WARNING and up) to the root logger; restore the sweep's,
            # so the progress lines are not swallowed.
            configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        outcomes: list[JobOutcome] = []
        for chunk, r in zip(jobs, results, strict=True):
            value = r.return_value if r.status == JobStatus.COMPLETED else None
            per_trial = value.get("trials") if isinstance(value, dict) else None
            if not (isinstance(per_trial, list) and len(per_trial) == len(chunk)):
                # The job raised or its worker died (a Ray crash ends the task, not the batch).
                error = r._return_value
                if not isinstance(error, BaseException):
                    error = RuntimeError(repr(error))
                outcomes += self._recover(chunk, error, since, workers)
                continue
            for p, result in zip(chunk, per_trial, strict=True):
                status = result.get("status")
                if status in (records.STATUS_OK, "skipped"):
                    nlp = result.get("nlp") or {}
                    interpreted = bool(nlp.get("interpreted_steps"))
                    outcomes.append(JobOutcome(p, str(status), interpreted=interpreted))
                else:
                    outcomes.append(JobOutcome(p, records.STATUS_FAILED, str(result.get("error"))))
        # The JobReturns (each holding a full composed config) are dropped here: kept for
        # 1350 jobs they grew the sweep's main process by ~300 MB.
        del results
        return outcomes

    def _recover(
        self, trials: Sequence[PlannedTrial], error: BaseException, since: float, workers: int
    ) -> list[JobOutcome]:
        """A worker died and the launcher gave up the trials: keep what finished, find the
        trial(s) that were running (their markers, :func:`pipeline.campaign.record.running`), go on.

        One trial given, or one trial running: that trial's worker died; it gets a ``failed``
        record naming the signal. Several running (a dying worker takes the batch's other
        workers with it), or none identified: each unfinished trial runs again alone, so that a
        second death is attributed exactly. The trials not started run again together.
        """
        log.warning(
            "a worker process died while running %d trial(s) (%s); recovering",
            len(trials),
            death_of(error),
        )
        outcomes: dict[TrialKey, JobOutcome] = {}
        running: list[PlannedTrial] = []
        waiting: list[PlannedTrial] = []
        for p in trials:
            finished = self._outcome_on_disk(p, since)
            if finished is not None:  # its record is written last: the trial completed
                (p.directory / records.RUNNING_FILE).unlink(missing_ok=True)
                outcomes[p.key] = finished
            elif (p.directory / records.RUNNING_FILE).exists():
                running.append(p)
            else:
                waiting.append(p)
        rerun: list[list[PlannedTrial]]
        if len(trials) == 1 or len(running) == 1:
            for p in trials if len(trials) == 1 else running:
                outcomes[p.key] = self._worker_died(p, error)
            rerun = [waiting] if waiting and len(trials) > 1 else []
        elif running:
            rerun = [*([p] for p in running), *([waiting] if waiting else [])]
        else:
            rerun = [[p] for p in waiting]
        for group in rerun:
            for outcome in self._launch(group, workers):
                outcomes[outcome.trial.key] = outcome
        return [outcomes[p.key] for p in trials]

    # ------------------------------------------------------------------ sweep

    def _report_dry_run(self, experiment: str, planned: Sequence[PlannedTrial]) -> None:
        pending = [p for p in planned if not p.done]
        per_planner: dict[str, list[int]] = {}
        for p in planned:
            counts = per_planner.setdefault(p.key.planner, [0, 0])
            counts[0] += 1
            counts[1] += not p.done
        log.info(
            "dry run of %s: all %d jobs are valid; %d would run, %d are done",
            experiment,
            len(planned),
            len(pending),
            len(planned) - len(pending),
        )
        for planner, (total, to_run) in per_planner.items():
            log.info("  %s: %d trials, %d would run", planner, total, to_run)
        for p in pending[:DRY_RUN_SHOWN]:
            log.info("  would run: %s", " ".join(p.overrides))
        if len(pending) > DRY_RUN_SHOWN:
            log.info("  ... and %d more", len(pending) - DRY_RUN_SHOWN)

    def sweep(self, arguments: list[str]) -> Any:
        """Pre-flight, then the trials under the folder's lock (module docstring).

        SIGTERM or SIGINT stops the workers (:func:`stop_local_workers`) before the lock is
        released, and ends the sweep with exit status 128 + the signal's number.
        """
        try:
            with _signals_end_the_sweep():
                return self._sweep(arguments)
        except SweepInterrupted as stopped:
            stop_local_workers()
            log.error(
                "%s: the sweep was stopped; its workers are stopped, the trials that finished "
                "keep their records; rerun the same command to go on",
                signal.Signals(stopped.signum).name,
            )
            raise SystemExit(128 + stopped.signum) from None

    def _sweep(self, arguments: list[str]) -> Any:
        assert self.config is not None and self.launcher is not None
        assert self.hydra_context is not None
        started = time.perf_counter()
        hydra_overrides = OmegaConf.select(self.config, "hydra.overrides.hydra", default=[])
        loader = _SearchPathGlobLoader(
            self.hydra_context.config_loader,
            OmegaConf.select(self.config, "hydra.job.config_name", default=None),
            [str(o) for o in hydra_overrides if str(o).startswith("hydra.searchpath")],
        )
        self.command_line = [str(a) for a in arguments]
        parser = OverridesParser.create(config_loader=cast(ConfigLoader, loader))
        overrides = parser.parse_overrides([*self._parse_config(), *arguments])
        (jobs,) = self.split_arguments(overrides, None)

        tic = time.perf_counter()
        try:
            self.check_launch_options()
        except ConfigError as error:
            raise blame(error, [str(o) for o in hydra_overrides]) from None
        planned = self.plan(jobs)
        results_dirs = {p.settings.results_dir for p in planned}
        if len(results_dirs) != 1:
            raise SweepConfigError(f"one sweep must write to one results_dir, got {results_dirs}")
        (results_dir,) = results_dirs
        experiment = planned[0].settings.experiment
        with lock.holding(results_dir) as held:
            if held.stale is not None:
                log.warning(
                    "took over the stale lock of %s (that process is gone)", held.stale.describe()
                )
            unknown = provenance_warning(code_version())
            if unknown is not None:
                log.warning("%s", unknown)
            manifest = self.manifest_for(results_dir, experiment, planned)
            planned = self.resume(planned)
            self._remove_leftovers(results_dir)
            records.write_manifest(results_dir, manifest)
            try:
                summary = self._run(
                    results_dir, experiment, planned, started, time.perf_counter() - tic
                )
            except SweepInterrupted:
                stop_local_workers()  # before the lock is released: nobody writes after it
                raise
        if summary and summary["n_failed"]:
            raise SystemExit(1)
        return summary

    def _run(
        self,
        results_dir: Path,
        experiment: str,
        planned: Sequence[PlannedTrial],
        started: float,
        preflight: float,
    ) -> dict[str, Any]:
        """Run the pending trials in batches, then write and log the sweep's summary (or, for a
        dry run, only say what would run)."""
        pending = [p for p in planned if not p.done]
        if self.dry_run:
            log.info("pre-flight %.1f s; manifest in %s", preflight, results_dir)
            self._report_dry_run(experiment, planned)
            return {}
        workers = self._n_workers()
        log.info(
            "%s: %d trials (%d already done), %d to run on %d workers; pre-flight %.1f s; "
            "results in %s",
            experiment,
            len(planned),
            len(planned) - len(pending),
            len(pending),
            workers,
            preflight,
            results_dir,
        )
        tally = self._run_batches(pending, workers)
        wall = time.perf_counter() - started
        summary = tally.summary(experiment, len(planned), len(pending), wall, workers, self._n_jobs)
        records.write_bytes_atomic(
            results_dir / records.SUMMARY_FILE, records.json_text(summary).encode()
        )
        tally.report(experiment, len(planned), wall)
        return summary

    def _run_batches(self, pending: Sequence[PlannedTrial], workers: int) -> _Tally:
        """Launch ``pending`` in batches of ``max_batch_size`` trials (default: all at once),
        a progress line after each; the chunk files are removed at the end."""
        self._chunk_path = self._chunk_dir()
        self._n_jobs = 0
        batch_size = self.max_batch_size or max(len(pending), 1)
        tally = _Tally()
        run_started = time.perf_counter()
        progress = _Progress(pending)
        progress.start()
        try:
            for start in range(0, len(pending), batch_size):
                for outcome in self._launch(pending[start : start + batch_size], workers):
                    tally.add(outcome)
                done = min(start + batch_size, len(pending))
                log.info("%s", tally.batch_line(done, len(pending), run_started))
        finally:
            progress.stop()
            shutil.rmtree(self._chunk_path, ignore_errors=True)
            with contextlib.suppress(OSError):
                self._chunk_path.parent.rmdir()  # only if no other sweep's chunks are there
        return tally


def batch_line(
    done: int, total: int, elapsed_s: float, n_ok: int, n_failed: int, n_interpreted: int = 0
) -> str:
    """``progress: trials 4/4 (100%) in 9 s (4 ok, 0 failed, 4 solved interpreted)``.

    Trials that solved (some of) their NLPs interpreted are counted: their PlanTime is several
    times a compiled solve's (each record's ``nlp`` says why, docs/records.md).
    """
    interpreted = f", {n_interpreted} solved interpreted" if n_interpreted else ""
    return (
        f"progress: trials {progress_text(done, total, elapsed_s)} "
        f"({n_ok} ok, {n_failed} failed{interpreted})"
    )


def written_line(written: int, total: int, elapsed_s: float) -> str:
    """``progress: trials 2/4 (50%) in 10 s, ETA 10 s (records written while the batch runs)``.

    The count comes from the records on disk; said after the ETA, not inside it ("ETA 1 min
    20 s written" read as if the ETA were written).
    """
    text = progress_text(written, total, elapsed_s)
    return f"progress: trials {text} (records written while the batch runs)"


class _Progress(threading.Thread):
    """Logs how many of the pending trials have written their record, while the jobs run."""

    def __init__(self, trials: Sequence[PlannedTrial]) -> None:
        super().__init__(daemon=True, name="sweep-progress")
        self._records = [p.directory / records.RECORD_FILE for p in trials]
        self._since = time.time()
        self._stopped = threading.Event()

    def _written(self) -> int:
        n = 0
        for path in self._records:
            try:
                n += path.stat().st_mtime >= self._since
            except OSError:
                pass
        return n

    def run(self) -> None:
        started = time.perf_counter()
        total = len(self._records)
        step = max(1, total // PROGRESS_STEPS)
        reported, last = 0, started
        while not self._stopped.wait(PROGRESS_POLL_S):
            written = self._written()
            now = time.perf_counter()
            if written >= total or (written - reported < step and now - last < PROGRESS_EVERY_S):
                continue
            log.info("%s", written_line(written, total, now - started))
            reported, last = written, now

    def stop(self) -> None:
        self._stopped.set()
        self.join()


def finished_line(
    experiment: str, n_trials: int, n_ok: int, n_failed: int, n_skipped: int, wall: float
) -> str:
    """The sweep's last line, in words that fit what happened.

    Parameters
    ----------
    experiment
        The experiment's name.
    n_trials
        Trials of the sweep (the manifest).
    n_ok, n_failed
        Trials run in this sweep that ended ok / failed.
    n_skipped
        Trials a job found done after the pre-flight (a concurrent sweep wrote them).
    wall
        Wall time of the sweep in s.

    Returns
    -------
    str
        For example ``smoke: all 18 trials were already done; nothing ran (0.4 s)`` or
        ``smoke finished in 52.0 s: ran 6 trials (6 ok, 0 failed); 12 were already done``.
    """
    ran = n_ok + n_failed
    done_before = n_trials - ran - n_skipped
    if ran == 0:
        return (
            f"{experiment}: all {n_trials} trials were already done; nothing ran ({wall:.1f} s; "
            "hydra.sweeper.skip_done=false reruns them)"
        )
    text = (
        f"{experiment} finished in {wall:.1f} s: ran {ran} trial{'' if ran == 1 else 's'} "
        f"({n_ok} ok, {n_failed} failed)"
    )
    if done_before:
        text += f"; {done_before} {'was' if done_before == 1 else 'were'} already done"
    if n_skipped:
        text += f"; {n_skipped} found done when their job started"
    return text


__all__ = [
    "JobOutcome",
    "PlannedTrial",
    "SweepConfigError",
    "TrialSweeper",
    "death_of",
    "finished_line",
]
