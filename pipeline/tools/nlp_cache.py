"""Fill the on-disk NLP cache for a config: every planner kind and GP buffer size it uses,
compiled in parallel (``make nlp-cache``; docs/performance.md).

    python -m pipeline.tools.nlp_cache build --jobs 2 [--experiment NAME | --planners P ...]
        [OVERRIDES]

By default the paper's planners (``PLANNERS``: CA, CASI (0.6), CASI (0.3)). ``--planners`` names
others (``conf/planner/*.yaml``), such as the extensions' ``none``, ``pfl`` or ``ssm`` (whose NLP
is ``none``'s: same library). ``--experiment`` takes the planners of that experiment's sweep
(``hydra.sweeper.params.planner`` of ``conf/experiment/NAME.yaml``, e.g. ``omega_curve``: one
library per Omega_max and GP buffer size, since Omega_max is a constant of the compiled NLP, S5),
composed with ``experiment=NAME``, whose config may change the NLP too (``robot.control_bound``
is baked into it, S6.1: ``experiment=stress_fast`` needs its own libraries).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections.abc import Sequence

from envs2d.files import CONF_DIR
from pipeline.method.codegen import FunctionLibrary, compile_all
from pipeline.method.planner import Planner
from pipeline.settings.compose import PLANNERS, compose_config, compose_settings, overrides_error


class ExperimentError(ValueError):
    """An experiment whose sweep names no planner."""


def experiment_planners(experiment: str) -> tuple[str, ...]:
    """The planners an experiment sweeps (``hydra.sweeper.params.planner`` of its file).

    Raises
    ------
    ExperimentError
        If ``conf/experiment/<experiment>.yaml`` does not exist or sweeps no ``planner`` axis.
    """
    if not (CONF_DIR / "experiment" / f"{experiment}.yaml").is_file():
        raise ExperimentError(
            f"--experiment {experiment}: conf/experiment/{experiment}.yaml does not exist"
        )
    config = compose_config([f"experiment={experiment}"], with_hydra=True)
    params = config.get("hydra", {}).get("sweeper", {}).get("params") or {}
    value = params.get("planner")
    if not isinstance(value, str) or not value.strip():
        raise ExperimentError(
            f"conf/experiment/{experiment}.yaml: hydra.sweeper.params.planner = {value!r}: "
            "expected a comma-separated list of planners"
        )
    return tuple(name.strip() for name in value.split(","))


def planner_libraries(
    overrides: Sequence[str], planners: Sequence[str] = PLANNERS
) -> list[tuple[str, FunctionLibrary]]:
    """The library of every planner and GP buffer size a config uses (the trial's NLPs).

    Empty when the config turns code generation off.

    Parameters
    ----------
    overrides : sequence of str
        Config overrides (``fidelity=original``).
    planners : sequence of str
        The planners (``conf/planner/*.yaml``); default the paper's three.
    """
    out = []
    for name in planners:
        settings = compose_settings([f"planner={name}", *overrides])
        if not settings.codegen.enabled:
            return []
        for size in (*settings.gp.buffer_sizes, settings.gp.max_points):
            spec = dataclasses.replace(settings.planner, gp_max_points=size)
            functions = Planner(spec).compilable_functions()
            out.append((f"{name} buffer {size}", FunctionLibrary(functions, settings.codegen)))
    return out


def build(planners: Sequence[str], overrides: Sequence[str], jobs: int) -> int:
    """Compile the libraries of ``planners`` under ``overrides`` that the cache lacks."""
    started = time.perf_counter()
    libraries = planner_libraries(overrides, planners)
    if not any(library.available for _, library in libraries):
        print("codegen is off or no C compiler was found: nothing to compile")
        return 0
    unique: dict[object, tuple[str, FunctionLibrary]] = {}
    for label, library in libraries:  # planners that share an NLP (ssm, none) share a library
        unique.setdefault(library.path, (label, library))
    libraries = list(unique.values())
    missing = [(label, lib) for label, lib in libraries if not lib.cached]
    directory = libraries[0][1].options.resolved_cache_dir()
    print(
        f"{len(libraries)} NLP libraries in {directory}: {len(libraries) - len(missing)} cached, "
        f"{len(missing)} to compile, {jobs} at a time",
        flush=True,
    )

    def report(label: str, seconds: float | None) -> None:
        print(f"  {label}: {'cached' if seconds is None else f'{seconds:.1f} s'}", flush=True)

    compile_all(missing, jobs, report)
    failed = [label for label, lib in libraries if not lib.cached]
    wall = time.perf_counter() - started
    print(f"done in {wall:.1f} s" + (f"; not compiled: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    """``build [OVERRIDES]``: compile every NLP the planners of a config use into the cache."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    one = commands.add_parser("build", help="compile every NLP the planners of a config use")
    one.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="compilers at once")
    choice = one.add_mutually_exclusive_group()
    choice.add_argument(
        "--experiment",
        default=None,
        help="build the planners this conf/experiment file sweeps (default: the paper's three)",
    )
    choice.add_argument(
        "--planners",
        nargs="+",
        default=list(PLANNERS),
        help=f"planners whose NLPs to compile (default: {' '.join(PLANNERS)})",
    )
    one.add_argument(
        "overrides",
        nargs="*",
        help='config overrides, e.g. \'codegen.flags=["-O1","-ffp-contract=off"]\'',
    )
    args = parser.parse_args(argv)
    planners: Sequence[str] = args.planners
    overrides: list[str] = list(args.overrides)
    try:
        if args.experiment is not None:  # names its file when there is none
            planners = experiment_planners(args.experiment)
            overrides = [f"experiment={args.experiment}", *overrides]
        problem = overrides_error(overrides)
        if problem is not None:  # before any planner is built
            print(problem, file=sys.stderr)
            return 2
        return build(planners, overrides, args.jobs)
    except ExperimentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
