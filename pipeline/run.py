"""Hydra entry point: one trial, or a chunk of trials, per job (S7, S9).

    python -m pipeline.run env=env1 human=indep planner=casi_06 trial=0 results_dir=DIR
    python -m pipeline.run -m experiment=smoke

A trial whose ``ok`` record already exists for the same config (and passes
:func:`records.check_trial`) is skipped (resume); a trial that raises is recorded as ``failed``
and the sweep goes on. A single trial (no ``-m``) holds the results folder's lock
(:mod:`pipeline.campaign.lock`) while it runs and refuses to replace an ``ok`` record computed with
another config unless ``hydra.sweeper.overwrite=true``. The sweeper's jobs name a chunk file
of validated trial configs (``+chunk=PATH``, :mod:`pipeline.campaign.chunks`) and run its trials one
after the other.

A single trial ends with one line: where its record is, #Itr, collisions and status (or that it
was skipped as done). A bad config or override is reported as one or two lines naming the file
(or "command line"), the key and the value, with exit status 2 and nothing run.
"""

from __future__ import annotations

import os

# One BLAS/OpenMP thread per worker process: the parallelism comes from the workers (S9).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import logging  # noqa: E402
import sys  # noqa: E402
from collections.abc import Callable, Mapping  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, cast  # noqa: E402

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from hydra.types import RunMode  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

import records  # noqa: E402
from envs2d.validation import ConfigError  # noqa: E402
from pipeline.campaign import chunks, lock  # noqa: E402
from pipeline.campaign.runner import (  # noqa: E402
    EXIT_CONFIG,
    EXIT_FAILED,
    OverwriteRefused,
    run_chunk,
    run_one,
    run_single,
    trial_line,
)
from pipeline.loop.context import TrialContext  # noqa: E402
from pipeline.settings.compose import (  # noqa: E402
    CONFIG_REFUSALS,
    config_error_line,
    reuse_mode_probe,
)
from pipeline.settings.config import (  # noqa: E402
    TrialSettings,
    blame,
    build_settings,
    group_sources,
    searched_dirs,
)

log = logging.getLogger(__name__)

#: The built planners and initial models of every job this process runs. A launcher's worker
#: process runs many jobs (one chunk of trials each); it builds each planner once (S6.1) and
#: keeps the last initial models (:class:`pipeline.loop.context.TrialContext`).
WORKER_CONTEXT = TrialContext()

#: Refusals before anything runs: one ``error:`` line and exit status 2, never a traceback (the
#: settings layer's own, and the campaign's).
REFUSALS: tuple[type[BaseException], ...] = (
    *CONFIG_REFUSALS,
    lock.ResultsLocked,
    lock.LockRefused,
    OverwriteRefused,
    records.LayoutError,
)


def results_subdir(results_dir: Any, subdir: str) -> str:
    """``RESULTS_DIR/SUBDIR`` for Hydra's own folders (conf/config.yaml); refuses an empty
    ``results_dir`` before Hydra creates anything (it would write to ``/.hydra``)."""
    if not isinstance(results_dir, str) or not results_dir.strip():
        raise ValueError(f"results_dir: expected a folder name (got {results_dir!r})")
    return f"{results_dir}/{subdir}"


OmegaConf.register_new_resolver("results_subdir", results_subdir, replace=True)


def settings_from_hydra(cfg: DictConfig) -> TrialSettings:
    """Resolve the composed config and validate it (errors name the file, key and value).

    An invalid value is blamed on the command line when an override of this job set it
    (:func:`pipeline.settings.config.blame`).
    """
    plain = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True))
    plain.pop("hydra", None)
    choices = HydraConfig.get().runtime.choices if HydraConfig.initialized() else None
    overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []
    search = (
        searched_dirs(OmegaConf.to_container(HydraConfig.get().runtime.config_sources))
        if HydraConfig.initialized()
        else []
    )
    try:
        return build_settings(plain, group_sources(choices, search=search))
    except ConfigError as error:
        raise blame(error, overrides) from error


def sweep_size(params: Mapping[str, Any]) -> int:
    """Trials of an experiment's ``hydra.sweeper.params``: the product of its sweeps."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    size = 1
    for override in parsed:
        size *= len(list(override.sweep_string_iterator())) if override.is_sweep_override() else 1
    return size


def single_experiment_warning(experiment: str, params: Mapping[str, Any] | None) -> str:
    """The warning of ``python -m pipeline.run experiment=smoke`` (a sweep's file, no ``-m``)."""
    size = f"its {sweep_size(params)} trials" if params else "its trials"
    return (
        f"warning: experiment={experiment} without -m runs ONE trial (the values on the command "
        f"line, else the defaults of conf/config.yaml); to run {size}: "
        f"python -m pipeline.run -m experiment={experiment}"
    )


def _experiment_warning() -> str | None:
    """The warning when a single run chose an experiment file, else None."""
    if not _single_run():
        return None
    experiment = HydraConfig.get().runtime.choices.get("experiment")
    if not experiment:
        return None
    params = OmegaConf.select(cast(DictConfig, HydraConfig.get()), "sweeper.params", default=None)
    plain = None if params is None else cast(dict[str, Any], OmegaConf.to_container(params))
    return single_experiment_warning(str(experiment), plain)


def _single_run() -> bool:
    """Whether this process runs one trial (``python -m pipeline.run ...`` without ``-m``)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.RUN


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> dict[str, Any]:
    """Run the trial that ``cfg`` describes."""
    # hydra.sweeper.skip_done=false forces a rerun of finished trials, and
    # hydra.sweeper.overwrite=true lets a trial replace an ok record of another config (the
    # sweeper's options; a sweep checks them itself before any job starts).
    skip_done, overwrite = True, False
    if HydraConfig.initialized():
        hydra_node = cast(DictConfig, HydraConfig.get())
        skip_done = bool(OmegaConf.select(hydra_node, "sweeper.skip_done", default=True))
        overwrite = bool(OmegaConf.select(hydra_node, "sweeper.overwrite", default=False))
    if chunks.CHUNK_KEY in cfg:
        return run_chunk(Path(str(cfg[chunks.CHUNK_KEY])), skip_done, WORKER_CONTEXT)
    try:
        settings = settings_from_hydra(cfg)
    except ConfigError as error:
        if not _single_run():
            raise
        # Raised here, Hydra would first print "Error executing job with overrides: ...".
        print(f"error: {error}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CONFIG) from None
    # Said after the trial, so that a refusal stays one line (the trial takes seconds).
    warning = _experiment_warning()
    if _single_run():
        try:
            result = run_single(settings, skip_done, overwrite)
        except REFUSALS as error:  # as above: no "Error executing job" line from Hydra
            print(f"error: {error}", file=sys.stderr, flush=True)
            raise SystemExit(EXIT_CONFIG) from None
    else:
        result = run_one(settings, skip_done, WORKER_CONTEXT)
    log.info("%s", result)
    if _single_run():
        print(trial_line(result), flush=True)
        if warning is not None:
            print(warning, file=sys.stderr, flush=True)
        if result["status"] not in (records.STATUS_OK, "skipped"):
            raise SystemExit(EXIT_FAILED)
    return result


def short_error(error: BaseException) -> str | None:
    """One or two lines for an invalid config or override, or a refusal (the results folder is
    locked, or would be overwritten); None for any other exception.

    Parameters
    ----------
    error : BaseException
        What the Hydra run raised.

    Returns
    -------
    str or None
        ``error: ...`` naming the file (or "command line"), the key and the value.
    """
    if isinstance(error, REFUSALS):
        return f"error: {error}"
    # The sweeper's pre-flight error (its own text). Matched by name: Hydra's plugin discovery
    # imports the sweeper module itself, so its class is not the one an import here would see.
    if type(error).__name__ == "SweepConfigError":
        return f"error: {error}"
    return config_error_line(error)


def cli(entry: Callable[[], Any] = main) -> int:
    """``python -m pipeline.run``: Hydra's entry point with config errors made short.

    Hydra prints an exception as a trimmed traceback (and chains the sweeper's pre-flight
    errors); here an invalid config or override becomes the whole output, one or two lines on
    stderr, and exit status 2. Any other exception keeps its traceback. With
    ``HYDRA_FULL_ERROR=1`` set by the user, everything is raised as Hydra would. Hydra's
    probe of ``hydra.mode`` is reused (:func:`pipeline.settings.compose.reuse_mode_probe`): the
    config is composed once, not twice, before the job starts.
    """
    reuse_mode_probe()
    user_full = os.environ.get("HYDRA_FULL_ERROR")
    os.environ["HYDRA_FULL_ERROR"] = "1"  # let the exception reach us instead of Hydra's printer
    try:
        entry()
    except Exception as error:
        message = None if user_full == "1" else short_error(error)
        if message is None:
            raise
        print(message, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    finally:
        if user_full is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = user_full
    return 0


if __name__ == "__main__":
    sys.exit(cli())
