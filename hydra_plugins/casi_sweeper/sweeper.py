"""The study's sweeper: Hydra's basic sweeper plus pre-flight, manifest, resume and progress.

Before any trial starts it composes the config of every job, validates it with
:func:`pipeline.config.build_settings` (a bad override fails here, naming the file, key and
value), writes ``DIR/manifest.json`` and drops the trials whose ``ok`` record already exists for
the same config. The rest go to the configured launcher (local joblib workers by default, or
Ray / Slurm) in batches, with a progress line after each batch and a summary at the end.

Composing 1350 configs one by one costs most of a minute, so jobs that differ only in ``trial``
share one composition: the trial index changes nothing else in the config.
"""

import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobReturn, JobStatus
from omegaconf import OmegaConf

from pipeline import record as rec
from pipeline.config import TrialKey, build_settings, group_sources
from pipeline.manifest import SUMMARY_FILE, write_manifest
from pipeline.provenance import utc_now

log = logging.getLogger(__name__)

#: Target number of progress reports of a sweep (batches) when no batch size is set.
DEFAULT_BATCHES = 20
#: Fewest jobs per worker in one batch, so that batch boundaries cost little idle time.
MIN_JOBS_PER_WORKER = 4


class SweepConfigError(ValueError):
    """A job of the sweep is invalid; raised before any trial starts."""


@dataclass(frozen=True)
class PlannedTrial:
    """One job of the sweep after pre-flight."""

    overrides: tuple[str, ...]
    key: TrialKey
    directory: Path
    done: bool


def _trial_of(overrides: Sequence[str]) -> int | None:
    for o in overrides:
        if o.startswith("trial="):
            return int(o.split("=", 1)[1])
    return None


class TrialSweeper(BasicSweeper):
    """See the module docstring; configured by ``hydra/sweeper=trials``."""

    def __init__(
        self,
        params: dict[str, str] | None = None,
        max_batch_size: int | None = None,
        skip_done: bool = True,
    ) -> None:
        super().__init__(max_batch_size=max_batch_size, params=params)
        self.skip_done = skip_done

    # ------------------------------------------------------------------ pre-flight

    def _compose(self, overrides: Sequence[str]) -> tuple[dict[str, Any], dict[str, str]]:
        assert self.hydra_context is not None and self.config is not None
        try:
            cfg = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
            choices = cast(dict[str, Any], OmegaConf.to_container(cfg.hydra.runtime.choices))
            task = OmegaConf.masked_copy(cfg, [str(k) for k in cfg if k != "hydra"])
            plain = cast(
                dict[str, Any], OmegaConf.to_container(task, resolve=True, throw_on_missing=True)
            )
        except Exception as error:  # composition errors name the override; say which job
            raise SweepConfigError(f"cannot compose job {' '.join(overrides)}: {error}") from error
        return plain, group_sources(choices)

    def plan(self, jobs: Sequence[Sequence[str]]) -> list[PlannedTrial]:
        """Validate every job and find the trials already done; raise before anything runs."""
        composed: dict[tuple[str, ...], tuple[dict[str, Any], dict[str, str]]] = {}
        planned: list[PlannedTrial] = []
        seen: dict[TrialKey, tuple[str, ...]] = {}
        for job in jobs:
            group = tuple(o for o in job if not o.startswith("trial="))
            if group not in composed:
                composed[group] = self._compose(job)
            base, sources = composed[group]
            config = dict(base)
            trial = _trial_of(job)
            if trial is not None:
                config["trial"] = trial
            try:
                settings = build_settings(config, sources)
            except ValueError as error:
                raise SweepConfigError(
                    f"invalid job {' '.join(job)}: {error}\nNo trial was started."
                ) from error
            key = settings.key
            if key in seen:
                raise SweepConfigError(
                    f"jobs {' '.join(seen[key])} and {' '.join(job)} are the same trial {key}"
                )
            seen[key] = tuple(job)
            directory = rec.trial_dir(
                settings.results_dir, key.env, key.human, key.planner, key.trial
            )
            done = self.skip_done and rec.is_done(directory, rec.config_hash(settings.config))
            planned.append(PlannedTrial(tuple(job), key, directory, done))
        return planned

    # ------------------------------------------------------------------ sweep

    def _n_workers(self) -> int:
        assert self.config is not None
        n_jobs = OmegaConf.select(self.config, "hydra.launcher.n_jobs", default=None)
        if isinstance(n_jobs, int) and n_jobs > 0:
            return n_jobs
        return os.cpu_count() or 1

    def sweep(self, arguments: list[str]) -> Any:
        assert self.config is not None and self.launcher is not None
        assert self.hydra_context is not None
        started = time.perf_counter()
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        overrides = parser.parse_overrides([*self._parse_config(), *arguments])
        (jobs,) = self.split_arguments(overrides, None)

        tic = time.perf_counter()
        planned = self.plan(jobs)
        results_dirs = {p.directory.parents[3] for p in planned}
        if len(results_dirs) != 1:
            raise SweepConfigError(f"one sweep must write to one results_dir, got {results_dirs}")
        (results_dir,) = results_dirs
        experiment = planned[0].key.experiment
        write_manifest(results_dir, experiment, [p.key for p in planned])
        pending = [p for p in planned if not p.done]
        log.info(
            "%s: %d trials (%d already done), %d to run on %d workers; pre-flight %.1f s; "
            "results in %s",
            experiment,
            len(planned),
            len(planned) - len(pending),
            len(pending),
            self._n_workers(),
            time.perf_counter() - tic,
            results_dir,
        )

        batch_size = self.max_batch_size or max(
            MIN_JOBS_PER_WORKER * self._n_workers(), math.ceil(len(pending) / DEFAULT_BATCHES)
        )
        returns: list[Sequence[JobReturn]] = []
        n_ok = n_failed = n_skipped = 0
        failures: list[dict[str, Any]] = []
        run_started = time.perf_counter()
        for start in range(0, len(pending), batch_size):
            batch = pending[start : start + batch_size]
            results = self.launcher.launch(
                [list(p.overrides) for p in batch], initial_job_idx=start
            )
            for p, r in zip(batch, results, strict=True):
                value = r.return_value if r.status == JobStatus.COMPLETED else None
                status = value.get("status") if isinstance(value, dict) else "failed"
                if status == rec.STATUS_OK:
                    n_ok += 1
                elif status == "skipped":
                    n_skipped += 1
                else:
                    n_failed += 1
                    error = value.get("error") if isinstance(value, dict) else repr(r._return_value)
                    failures.append({**p.key.as_dict(), "error": error, "dir": str(p.directory)})
            returns.append(results)
            done = start + len(batch)
            elapsed = time.perf_counter() - run_started
            eta = elapsed / done * (len(pending) - done)
            log.info(
                "progress: %d/%d trials (%d ok, %d failed) in %.0f s, ETA %.0f s",
                done,
                len(pending),
                n_ok,
                n_failed,
                elapsed,
                eta,
            )

        wall = time.perf_counter() - started
        summary = {
            "experiment": experiment,
            "finished_at": utc_now(),
            "n_trials": len(planned),
            "n_already_done": len(planned) - len(pending),
            "n_run": len(pending),
            "n_ok": n_ok,
            "n_failed": n_failed,
            "n_skipped_by_job": n_skipped,
            "wall_time_s": wall,
            "workers": self._n_workers(),
            "failures": failures,
        }
        rec.write_bytes_atomic(results_dir / SUMMARY_FILE, rec.to_json_text(summary).encode())
        log.info(
            "%s finished: %d ok, %d failed, %d already done, wall %.1f s",
            experiment,
            n_ok,
            n_failed,
            len(planned) - len(pending),
            wall,
        )
        for f in failures:
            log.warning(
                "FAILED %s/%s/%s/trial_%02d: %s",
                f["env"],
                f["human"],
                f["planner"],
                f["trial"],
                f["error"],
            )
        if failures:
            log.warning("rerun the same command to retry only the failed trials")
        return returns


__all__ = ["PlannedTrial", "SweepConfigError", "TrialSweeper"]
