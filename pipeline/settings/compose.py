"""The one module that composes the project's configs with Hydra's compose API, for code that
runs outside ``python -m pipeline.run`` (the benchmarks, the NLP cache, tests).

``pipeline.run`` gets its composed config from ``@hydra.main``; both end in
:func:`pipeline.settings.config.build_settings`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import yaml
from hydra import compose, initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException, OverrideParseException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from envs2d.files import CONF_DIR, YamlSyntaxError, yaml_error_line
from envs2d.validation import ConfigError, closest
from pipeline.settings.config import TrialSettings, build_settings

#: The paper's planners (conf/planner/): CA and CASI at Omega_max 0.6 and 0.3.
PLANNERS = ("ca", "casi_06", "casi_03")


def compose_config(
    overrides: Sequence[str] = (), conf_dir: Path = CONF_DIR, *, with_hydra: bool = False
) -> dict[str, Any]:
    """The resolved config of one trial as plain data (no ``hydra`` node).

    Parameters
    ----------
    overrides : sequence of str
        Command-line style overrides (``planner=ca``, ``world.noise_sigma=0``).
    conf_dir : Path
        The config folder holding ``config.yaml`` (the project's ``conf/`` by default).
    with_hydra : bool
        Keep the ``hydra`` node, unresolved (its interpolations need Hydra's runtime): the
        whole tree of keys a user can override.
    """
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        cfg = compose(
            config_name="config", overrides=list(overrides), return_hydra_config=with_hydra
        )
    return cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=not with_hydra))


def compose_settings(overrides: list[str]) -> TrialSettings:
    """Settings of one trial from the project's configs and ``overrides``."""
    return build_settings(compose_config(overrides))


# ---------------------------------------------------------------- Hydra's mode probe, reused
#
# ``@hydra.main`` composes the config twice before a job starts: ``Hydra.get_mode`` composes
# it only to read ``hydra.mode``, then ``Hydra.run`` / ``Hydra.multirun`` compose it again
# with ``hydra.mode=RUN`` (or ``MULTIRUN``) appended to the overrides. One composition costs
# 0.15-0.2 s of CPU, a tenth of a single trial's start-up (docs/performance.md).
# :func:`reuse_mode_probe` keeps the probe's composition and hands it, once, to the call that
# follows, with that one override applied by Hydra's own code.


@dataclass
class _Probe:
    """The composition of ``Hydra.get_mode``, kept for the composition that follows it."""

    loader: ConfigLoaderImpl
    context: tuple[Any, ...]
    """:func:`_context`: what a composition reads besides its overrides and files."""
    overrides: tuple[str, ...]
    config: DictConfig


#: The one kept probe (taken, or dropped, by the next composition).
_PROBE: list[_Probe] = []


def _context(config_name: str | None, from_shell: bool) -> tuple[Any, ...]:
    """What a composition reads besides its overrides and config files: the config's name, the
    working directory (``hydra.runtime.cwd``) and the environment (``hydra.job.env_copy``)."""
    return (config_name, from_shell, os.getcwd(), tuple(sorted(os.environ.items())))


def _probe(
    load: Callable[..., DictConfig],
    loader: ConfigLoaderImpl,
    config_name: str | None,
    overrides: list[str],
    from_shell: bool,
) -> DictConfig:
    """``Hydra.get_mode``'s composition, done in RUN mode so that both modes can reuse it.

    The modes compose alike except that MULTIRUN skips a config group left ``???``, where RUN
    fails; so a RUN composition that succeeds is also the MULTIRUN one. When it fails, the
    MULTIRUN composition Hydra asked for is done and nothing is kept.
    """
    _PROBE.clear()
    try:
        config = load(loader, config_name, overrides, RunMode.RUN, from_shell, False)
    except Exception:  # Hydra's own probe then decides (get_mode ignores its failure)
        return load(loader, config_name, overrides, RunMode.MULTIRUN, from_shell, False)
    _PROBE.append(_Probe(loader, _context(config_name, from_shell), tuple(overrides), config))
    return config


def _take_probe(
    loader: ConfigLoaderImpl,
    config_name: str | None,
    overrides: Sequence[str],
    run_mode: RunMode,
    from_shell: bool,
    validate: bool,
) -> DictConfig | None:
    """The kept probe, if this composition is the one ``Hydra.run``/``multirun`` makes after
    it (the same overrides, plus the ``hydra.mode`` that ``_run_app`` appends); else None.
    The probe is given away once: a later composition composes afresh."""
    if not _PROBE:
        return None
    probe = _PROBE.pop()
    mode_override = f"hydra.mode={run_mode.name}"
    unchanged = tuple(overrides) == probe.overrides and probe.config.hydra.mode == run_mode
    appended = tuple(overrides) == (*probe.overrides, mode_override)
    if probe.loader is not loader or probe.context != _context(config_name, from_shell):
        return None
    if not (unchanged or (appended and probe.config.hydra.mode is None)):
        return None
    parsed = OverridesParser.create().parse_overrides(overrides=list(overrides))
    if validate:  # as Hydra validates before composing (a sweep in a single run is refused)
        ConfigLoaderImpl.validate_sweep_overrides_legal(parsed, run_mode, from_shell)
    if appended:
        ConfigLoaderImpl._apply_overrides_to_config([parsed[-1]], probe.config)
        probe.config.hydra.overrides.hydra.append(mode_override)
    return probe.config


def reuse_mode_probe() -> None:
    """Make ``@hydra.main`` compose its config once instead of twice (see above).

    Installed by ``python -m pipeline.run`` (:func:`pipeline.run.cli`); idempotent. Every other
    composition (the sweep's pre-flight, the launchers' jobs) is Hydra's, unchanged.
    """
    if hasattr(ConfigLoaderImpl.load_configuration, "hydra_load"):
        return
    load = ConfigLoaderImpl.load_configuration

    def load_configuration(
        self: ConfigLoaderImpl,
        config_name: str | None,
        overrides: list[str],
        run_mode: RunMode,
        from_shell: bool = True,
        validate_sweep_overrides: bool = True,
    ) -> DictConfig:
        kept = _take_probe(
            self, config_name, overrides, run_mode, from_shell, validate_sweep_overrides
        )
        if kept is not None:
            return kept
        if run_mode == RunMode.MULTIRUN and not validate_sweep_overrides:  # Hydra.get_mode
            return _probe(load, self, config_name, overrides, from_shell)
        return load(self, config_name, overrides, run_mode, from_shell, validate_sweep_overrides)

    load_configuration.hydra_load = load  # type: ignore[attr-defined]  # Hydra's own
    ConfigLoaderImpl.load_configuration = load_configuration  # type: ignore[method-assign]


# ---------------------------------------------------------------- config errors in one line
#
# Shared by ``python -m pipeline.run`` (:func:`pipeline.run.short_error`, which adds the
# campaign's refusals and the sweeper's pre-flight errors) and by the tools that compose configs
# in their own process (``pipeline.tools.nlp_cache``, ``pipeline.tools.bench``): a bad override
# given to ``make nlp-cache`` is the same one line it is to ``pipeline.run``. Here because these
# are Hydra's exceptions, and this is the settings layer's one module that knows Hydra.

#: Config errors of the settings layer whose own text is the line.
CONFIG_REFUSALS: tuple[type[BaseException], ...] = (ConfigError, YamlSyntaxError)


def first_line(text: object) -> str:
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


def config_error_line(error: BaseException) -> str | None:
    """One or two lines for an invalid config file or override; None for any other exception.

    Returns
    -------
    str or None
        ``error: ...`` naming the file (or "command line"), the key and the value.
    """
    if isinstance(error, CONFIG_REFUSALS):
        return f"error: {error}"
    if isinstance(error, yaml.YAMLError):  # a config file that is not plain YAML data
        return f"error: {yaml_problem(error)}"
    if isinstance(error, OverrideParseException):
        return f"error: command line: cannot parse the override {error.override!r}: " + (
            first_line(error.message).removeprefix("LexerNoViableAltException: ")
        )
    if isinstance(error, MissingConfigException):
        options = ", ".join(error.options or ())
        missing = error.missing_cfg_file or first_line(error)
        return f"error: command line: no config {missing!r}" + (
            f" (available: {options})" if options else ""
        )
    syntax = _yaml_error(error)
    if syntax is not None:  # a config file that does not parse, not the command line
        return f"error: {yaml_error_line(syntax)}"
    if isinstance(error, HydraException | OmegaConfBaseException):
        cause = error.__cause__
        detail = f": {first_line(cause)}" if cause is not None else ""
        text = f"error: command line: {first_line(error).rstrip('.')}{detail}"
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
    from hydra.core.global_hydra import GlobalHydra

    try:
        GlobalHydra.instance().clear()
        tree = compose_config(with_hydra=True)
    except Exception:  # best effort, see the docstring
        return None
    return closest_key(tree, key)


def overrides_error(overrides: Sequence[str]) -> str | None:
    """The one-line error of ``overrides`` on the project's configs, or None when a trial's
    settings compose and validate with them (for a tool that composes in its own process, to
    refuse before any compute)."""
    try:
        compose_settings(list(overrides))
    except Exception as error:  # only a config error becomes a line; anything else is raised
        line = config_error_line(error)
        if line is None:
            raise
        return line
    return None
