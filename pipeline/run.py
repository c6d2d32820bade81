"""Hydra entry point: one trial, or a chunk of trials, per job (S7, S9).

    python -m pipeline.run env=env1 human=indep planner=casi_06 trial=0 results_dir=DIR
    python -m pipeline.run -m experiment=smoke

A trial whose ``ok`` record already exists for the same config (and passes
:func:`records.check_trial`) is skipped (resume); a trial that raises is recorded as ``failed``
and the sweep goes on. A single trial (no ``-m``) holds the results folder's lock
(:mod:`pipeline.lock`) while it runs and refuses to replace an ``ok`` record computed with
another config unless ``hydra.sweeper.overwrite=true``. The sweeper's jobs name a chunk file
of validated trial configs (``+chunk=PATH``, :mod:`pipeline.chunks`) and run its trials one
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

import dataclasses  # noqa: E402
import logging  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Mapping  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, cast  # noqa: E402

import hydra  # noqa: E402
import yaml  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from hydra.errors import (  # noqa: E402
    HydraException,
    MissingConfigException,
    OverrideParseException,
)
from hydra.types import RunMode  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402
from omegaconf.errors import OmegaConfBaseException  # noqa: E402

import records  # noqa: E402
from envs2d.files import CONF_DIR, YamlSyntaxError, yaml_error_line  # noqa: E402
from envs2d.validation import ConfigError, closest  # noqa: E402
from pipeline import chunks, lock  # noqa: E402
from pipeline import record as rec  # noqa: E402
from pipeline.config import (  # noqa: E402
    TrialSettings,
    blame,
    build_settings,
    group_sources,
    searched_dirs,
)
from pipeline.provenance import utc_now  # noqa: E402
from pipeline.trial import execute  # noqa: E402

#: Exit status of a command whose config or overrides are invalid (nothing was run).
EXIT_CONFIG = 2
#: Exit status of a single trial that was recorded as failed.
EXIT_FAILED = 1

OVERWRITE_OPTION = "hydra.sweeper.overwrite=true"
"""The override that lets a sweep or a trial replace results computed with another config."""

log = logging.getLogger(__name__)


class OverwriteRefused(RuntimeError):
    """Running would replace results computed with another config; nothing was run."""


#: Refusals before anything runs: one ``error:`` line and exit status 2, never a traceback.
REFUSALS: tuple[type[BaseException], ...] = (
    ConfigError,
    lock.ResultsLocked,
    lock.LockRefused,
    OverwriteRefused,
    records.LayoutError,
    YamlSyntaxError,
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
    (:func:`pipeline.config.blame`).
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


def run_one(settings: TrialSettings, skip_done: bool = True) -> dict[str, Any]:
    """Run a trial unless an ``ok`` record of the same config exists (and ``skip_done``)."""
    directory = rec.trial_dir(settings)
    if skip_done:
        found = records.check_trial(directory, settings.key)
        if found.state == "ok" and overwrite_problem(settings, found) is None:
            return {"status": "skipped", "dir": str(directory)}
    started_at, started = utc_now(), time.perf_counter()
    try:
        with rec.running(settings):
            record = execute(settings)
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
    pipeline.lock.ResultsLocked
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
        return run_one(settings, skip_done)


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
        return run_chunk(Path(str(cfg[chunks.CHUNK_KEY])), skip_done)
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
        result = run_one(settings, skip_done)
    log.info("%s", result)
    if _single_run():
        print(trial_line(result), flush=True)
        if warning is not None:
            print(warning, file=sys.stderr, flush=True)
        if result["status"] not in (records.STATUS_OK, "skipped"):
            raise SystemExit(EXIT_FAILED)
    return result


def run_chunk(path: Path, skip_done: bool = True) -> dict[str, Any]:
    """Run every trial of a chunk file in order; one result per trial (``trials``)."""
    results = []
    for config, sources in chunks.read_chunk(path):
        results.append(run_one(build_settings(config, sources), skip_done))
    return {"status": "chunk", "trials": results}


def _first_line(text: object) -> str:
    return next((line.strip() for line in str(text).splitlines() if line.strip()), "")


def yaml_problem(error: yaml.YAMLError) -> str:
    """``FILE:LINE:COLUMN: PROBLEM`` of a YAML error (bad syntax, or a ``!!python`` tag).

    Configs are plain YAML data: OmegaConf's loader constructs no Python object, so a tag
    such as ``!!python/object/apply:os.system`` is refused; this names where it is.
    """
    line = yaml_error_line(error)
    if isinstance(error, yaml.constructor.ConstructorError):
        line += " (configs are plain YAML data; no tag constructs an object)"
    return line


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
    if isinstance(error, yaml.YAMLError):  # a config file that is not plain YAML data
        return f"error: {yaml_problem(error)}"
    # The sweeper's pre-flight error (its own text). Matched by name: Hydra's plugin discovery
    # imports the sweeper module itself, so its class is not the one an import here would see.
    if type(error).__name__ == "SweepConfigError":
        return f"error: {error}"
    if isinstance(error, OverrideParseException):
        return f"error: command line: cannot parse the override {error.override!r}: " + (
            _first_line(error.message).removeprefix("LexerNoViableAltException: ")
        )
    if isinstance(error, MissingConfigException):
        options = ", ".join(error.options or ())
        missing = error.missing_cfg_file or _first_line(error)
        return f"error: command line: no config {missing!r}" + (
            f" (available: {options})" if options else ""
        )
    syntax = _yaml_error(error)
    if syntax is not None:  # a config file that does not parse, not the command line
        return f"error: {yaml_error_line(syntax)}"
    if isinstance(error, HydraException | OmegaConfBaseException):
        cause = error.__cause__
        detail = f": {_first_line(cause)}" if cause is not None else ""
        text = f"error: command line: {_first_line(error).rstrip('.')}{detail}"
        found = _NOT_IN_CONFIG.search(str(error))
        guess = suggest_key(found.group(1)) if found else None
        return text + (f" (did you mean {guess!r}?)" if guess else "")
    return None


#: Hydra's words for an override of a key that the config does not have.
_NOT_IN_CONFIG = re.compile(r"Could not override '([^']+)'")


def _yaml_error(error: BaseException) -> yaml.YAMLError | None:
    """The YAML syntax error behind ``error`` (Hydra wraps it), or None."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, yaml.YAMLError):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


def config_keys(node: Any, dotted: str) -> list[str] | None:
    """The keys of the mapping at ``dotted`` in plain config data (None if there is none)."""
    for part in [p for p in dotted.split(".") if p]:
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return [str(k) for k in node] if isinstance(node, Mapping) else None


def closest_key(tree: Mapping[str, Any], key: str) -> str | None:
    """The existing dotted key closest to ``key`` (``loop.max_step`` -> ``loop.max_steps``).

    Walks ``key`` part by part; the first part that is not there is replaced by the closest key
    at its level (:func:`envs2d.validation.closest`), and the walk goes on below it.

    Parameters
    ----------
    tree : Mapping
        The composed config as plain data (``hydra`` included).
    key : str
        The dotted key of an override, ``+``/``~`` prefixes removed.

    Returns
    -------
    str or None
        The suggestion, or None when no part has a close match (or nothing is wrong).
    """
    parts = key.lstrip("+~").split(".")
    node: Any = tree
    out: list[str] = []
    changed = False
    for part in parts:
        if not isinstance(node, Mapping):
            return None
        if part not in node:
            guess = closest(part, [str(k) for k in node])
            if guess is None:
                return None
            part, changed = guess, True
        out.append(part)
        node = node[part]
    return ".".join(out) if changed else None


def suggest_key(key: str) -> str | None:
    """:func:`closest_key` in the default config composed from ``conf/`` (None on any failure:
    a suggestion must never hide the error it decorates)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    try:
        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="config", return_hydra_config=True)
        tree = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=False))
    except Exception:  # best effort, see the docstring
        return None
    return closest_key(tree, key)


def cli(entry: Callable[[], Any] = main) -> int:
    """``python -m pipeline.run``: Hydra's entry point with config errors made short.

    Hydra prints an exception as a trimmed traceback (and chains the sweeper's pre-flight
    errors); here an invalid config or override becomes the whole output, one or two lines on
    stderr, and exit status 2. Any other exception keeps its traceback. With
    ``HYDRA_FULL_ERROR=1`` set by the user, everything is raised as Hydra would.
    """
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
