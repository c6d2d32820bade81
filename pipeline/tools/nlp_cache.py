"""Fill the on-disk NLP cache for a config: every planner kind and GP buffer size it uses,
compiled in parallel (``make nlp-cache``; docs/performance.md).

    python -m pipeline.tools.nlp_cache build --jobs 2 [--experiment NAME] [OVERRIDES]

Without ``--experiment``: the paper's planners (CA, CASI (0.6), CASI (0.3)). With it: the
planners the experiment sweeps, composed with the experiment, whose config may change the NLP
(``robot.control_bound`` is baked into it, S6.1: experiment=stress_fast needs its own libraries).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections.abc import Sequence

from pipeline.method.codegen import FunctionLibrary, compile_all
from pipeline.method.planner import Planner
from pipeline.settings.compose import PLANNERS, compose_config, compose_settings


def experiment_planners(experiment: str) -> list[str]:
    """The planners ``conf/experiment/<experiment>.yaml`` sweeps (``hydra.sweeper.params.planner``).

    Raises
    ------
    ValueError
        If the experiment sweeps no planner list.
    """
    config = compose_config([f"experiment={experiment}"], with_hydra=True)
    value = config["hydra"]["sweeper"].get("params", {}).get("planner")
    if not isinstance(value, str) or not value.strip():
        raise ValueError(
            f"conf/experiment/{experiment}.yaml: hydra.sweeper.params.planner = {value!r}: "
            "expected a comma-separated list of planners"
        )
    return [name.strip() for name in value.split(",")]


def planner_libraries(
    overrides: Sequence[str], planners: Sequence[str] = PLANNERS
) -> list[tuple[str, FunctionLibrary]]:
    """The library of every planner kind and GP buffer size a config uses (the trial's NLPs).

    Empty when the config turns code generation off.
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


def build(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    if args.experiment is None:
        libraries = planner_libraries(args.overrides)
    else:
        try:
            planners = experiment_planners(args.experiment)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        overrides = [f"experiment={args.experiment}", *args.overrides]
        libraries = planner_libraries(overrides, planners)
    if not any(library.available for _, library in libraries):
        print("codegen is off or no C compiler was found: nothing to compile")
        return 0
    missing = [(label, lib) for label, lib in libraries if not lib.cached]
    directory = libraries[0][1].options.resolved_cache_dir()
    print(
        f"{len(libraries)} NLP libraries in {directory}: {len(libraries) - len(missing)} cached, "
        f"{len(missing)} to compile, {args.jobs} at a time",
        flush=True,
    )

    def report(label: str, seconds: float | None) -> None:
        print(f"  {label}: {'cached' if seconds is None else f'{seconds:.1f} s'}", flush=True)

    compile_all(missing, args.jobs, report)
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
    one.add_argument(
        "--experiment", default=None, help="the planners an experiment sweeps, under its config"
    )
    one.add_argument("overrides", nargs="*", help="config overrides, e.g. codegen.flags=[-O1]")
    return build(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
