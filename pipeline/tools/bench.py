"""Benchmark of the planner and of whole trials, on real trials (``make bench``).

Runs real trials (:func:`pipeline.loop.trial.run_trial`, the same code a sweep runs) of every
planner over a spread of environments, behaviours and trial indices in THIS process, with one
:class:`~pipeline.loop.context.TrialContext`, as a sweep worker would, and prints:

* the compiled NLP libraries (:mod:`pipeline.method.codegen`): compiled first, if not cached, and
  timed apart from everything else (``codegen.mode=off``: all interpreted);
* per planner kind: NLP build time (every GP buffer size), first solve of the process,
  median / mean / p90 PlanTime (IPOPT wall time, CasADi ``t_wall_total``, S6.1) and iterations
  over all later solves, share of feasible solves;
* per trial: median / mean / max wall time (data collection, GP fit, every step);
* peak resident memory of the process.

It measures; it asserts nothing. Thread counts are pinned to 1 (as in a sweep worker).
Progress goes to stderr, one line per condition and planner; the figures to stdout.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import numpy as np  # noqa: E402

from pipeline.campaign.progress import progress_text  # noqa: E402
from pipeline.loop.context import TrialContext  # noqa: E402
from pipeline.loop.trial import TrialOutcome, run_trial  # noqa: E402
from pipeline.method.codegen import FunctionLibrary, compile_all  # noqa: E402
from pipeline.settings.compose import (  # noqa: E402
    PLANNERS,
    compose_settings,
    overrides_error,
)
from pipeline.settings.config import build_settings  # noqa: E402
from pipeline.tools.machine import load_average, platform_description  # noqa: E402
from pipeline.tools.nlp_cache import planner_libraries  # noqa: E402

#: (environment, behaviour) conditions benchmarked by default: every env and every behaviour.
CONDITIONS = (
    ("env1", "indep"),
    ("env2", "to_robot"),
    ("env3", "away_robot"),
    ("env4", "indep"),
    ("env5", "to_robot"),
    ("env1", "away_robot"),
)
MS = 1e3
PERCENTILE = 90.0


def _stats(values: list[float], scale: float = 1.0) -> str:
    a = np.asarray(values, dtype=float) * scale
    if a.size == 0:
        return "n=0"
    return (
        f"median {np.median(a):.1f} mean {a.mean():.1f} p{PERCENTILE:.0f} "
        f"{np.percentile(a, PERCENTILE):.1f} max {a.max():.1f} (n={a.size})"
    )


def _compile_progress(label: str, seconds: float | None) -> None:
    if seconds is not None:
        print(f"NLP library {label}: compiled in {seconds:.1f} s", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Compiled:
    """The compiled NLP libraries of the benchmark's config, compiled first (if not cached)."""

    libraries: list[tuple[str, FunctionLibrary]]
    n_compiled: int
    """Libraries compiled now (the others were cached)."""
    wall_s: float
    jobs: int
    """Compilers at once."""


def compile_libraries(overrides: list[str], jobs: int) -> Compiled:
    """Compile the NLP libraries the trials use, timed apart (a no-op when they are cached)."""
    tic = time.perf_counter()
    libraries = planner_libraries(overrides)
    compiled = compile_all(libraries, jobs, _compile_progress)
    wall = time.perf_counter() - tic
    for _, library in libraries:
        library.release()  # the trials build (and load) their own planners
    n_compiled = sum(seconds is not None for _, seconds in compiled)
    return Compiled(libraries, n_compiled, wall, jobs)


@dataclass
class Measurements:
    """What the benchmark's trials measured, per planner kind and per trial."""

    plan_times: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    iterations: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))
    feasible: dict[str, list[bool]] = field(default_factory=lambda: defaultdict(list))
    first_solve: dict[str, float] = field(default_factory=dict)
    """PlanTime of the process's first solve of each planner kind (not in ``plan_times``)."""
    trial_walls: list[float] = field(default_factory=list)
    n_itr: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))

    def add(self, planner: str, outcome: TrialOutcome, wall: float) -> None:
        """Add one trial of ``planner`` that took ``wall`` seconds."""
        self.trial_walls.append(wall)
        self.n_itr[planner].append(outcome.summary.n_itr)
        for k, step in enumerate(outcome.steps):
            if planner not in self.first_solve and k == 0:
                self.first_solve[planner] = step.plan_time
                continue
            self.plan_times[planner].append(step.plan_time)
            self.iterations[planner].append(step.iterations)
            self.feasible[planner].append(step.plan_status == "feasible")


def run_trials(
    n_trials: int, overrides: list[str], context: TrialContext, started: float
) -> Measurements:
    """Run ``n_trials`` trials of every condition and planner in this process, with one
    context (as a sweep worker does), a progress line per trial on stderr."""
    measured = Measurements()
    total = len(CONDITIONS) * len(PLANNERS) * n_trials
    for env, human in CONDITIONS:
        for planner in PLANNERS:
            # One composition per group; the trial index changes nothing else in the config.
            group = compose_settings(
                [f"env={env}", f"human={human}", f"planner={planner}", *overrides]
            )
            for trial in range(n_trials):
                settings = build_settings({**group.config, "trial": trial})
                tic = time.perf_counter()
                outcome = run_trial(settings, context=context)
                measured.add(planner, outcome, time.perf_counter() - tic)
                elapsed = time.perf_counter() - started
                done = progress_text(len(measured.trial_walls), total, elapsed)
                print(
                    f"  {done}: {env} {human} {planner} trial {trial}, "
                    f"{measured.trial_walls[-1]:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
    return measured


def print_libraries(compiled: Compiled, context: TrialContext) -> None:
    """The NLP libraries and the build time of every planner the trials built."""
    libraries = compiled.libraries
    available = [lib for _, lib in libraries if lib.available]
    if available:
        print(
            f"NLP libraries: {len(libraries)}, {compiled.n_compiled} compiled now in "
            f"{compiled.wall_s:.1f} s ({compiled.jobs} at a time), cache "
            f"{available[0].options.resolved_cache_dir()}"
        )
    else:
        print("NLP libraries: none (codegen off or no C compiler): every NLP is interpreted")
    print("NLP build time per planner and GP buffer size (graph, solver, library load):")
    for built in context.built_planners():
        spec = built.spec
        name = f"{spec.safety} {spec.safety_params.omega_max if spec.safety == 'casi' else ''}"
        how = "compiled" if built.compiled else "interpreted"
        print(f"  {name:9s} buffer {spec.gp_max_points:3d}: {built.build_time:.3f} s, {how}")


def print_figures(measured: Measurements) -> None:
    """Per planner kind: first solve, PlanTime, iterations, feasibility, #Itr; trial times."""
    for planner in PLANNERS:
        first = measured.first_solve.get(planner, float("nan"))
        print(
            f"{planner:8s} first solve {first * MS:.1f} ms | "
            f"PlanTime ms {_stats(measured.plan_times[planner], MS)} | "
            f"iterations median {np.median(measured.iterations[planner]):.0f} | "
            f"feasible {np.mean(measured.feasible[planner]):.1%} | "
            f"mean #Itr {np.mean(measured.n_itr[planner]):.1f}"
        )
    print(f"trial wall time s: {_stats(measured.trial_walls)}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its figures (exit status 2 on a config error)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5, help="trial indices per condition")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="compilers at once")
    parser.add_argument("overrides", nargs="*", help="config overrides, e.g. codegen.mode=off")
    args = parser.parse_args(argv)
    problem = overrides_error(args.overrides)
    if problem is not None:  # before any library is compiled or trial run
        print(problem, file=sys.stderr)
        return 2

    compiled = compile_libraries(args.overrides, args.jobs)
    started = time.perf_counter()
    total = len(CONDITIONS) * len(PLANNERS) * args.trials
    print(
        f"bench: {total} real trials ({len(CONDITIONS)} conditions x {len(PLANNERS)} planners x "
        f"{args.trials} trials) in this process; progress on stderr, figures at the end",
        flush=True,
    )
    context = TrialContext()  # the planners and initial models of every trial of the benchmark
    measured = run_trials(args.trials, args.overrides, context, started)

    print(f"machine: {platform_description()}")
    print(f"load average at the end: {load_average()}")
    wall = time.perf_counter() - started
    n_run = len(measured.trial_walls)
    print(f"trials: {n_run} ({args.trials} per condition x planner), wall {wall:.1f} s")
    print_libraries(compiled, context)
    print_figures(measured)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    print(f"peak resident memory of this process: {peak:.0f} MiB")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
