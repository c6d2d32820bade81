"""Benchmark of the planner and of whole trials, on real trials (``make bench``).

Runs real trials (:func:`pipeline.loop.trial.run_trial`, the same code a sweep runs) of every
planner
over a spread of environments, behaviours and trial indices in THIS process, as a sweep worker
would, and prints:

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

import numpy as np  # noqa: E402

from pipeline.campaign.progress import progress_text  # noqa: E402
from pipeline.campaign.provenance import environment_info  # noqa: E402
from pipeline.loop.context import TrialContext  # noqa: E402
from pipeline.loop.trial import run_trial  # noqa: E402
from pipeline.method.codegen import compile_all  # noqa: E402
from pipeline.settings.compose import PLANNERS, compose_settings  # noqa: E402
from pipeline.settings.config import build_settings  # noqa: E402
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


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5, help="trial indices per condition")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="compilers at once")
    parser.add_argument("overrides", nargs="*", help="config overrides, e.g. codegen.mode=off")
    args = parser.parse_args(argv)

    # Compiled NLP libraries first, timed apart (a no-op when they are cached).
    tic = time.perf_counter()
    libraries = planner_libraries(args.overrides)
    compiled = compile_all(libraries, args.jobs, _compile_progress)
    compile_wall = time.perf_counter() - tic
    for _, library in libraries:
        library.release()  # the trials build (and load) their own planners
    n_compiled = sum(seconds is not None for _, seconds in compiled)

    plan_times: dict[str, list[float]] = defaultdict(list)
    iterations: dict[str, list[int]] = defaultdict(list)
    feasible: dict[str, list[bool]] = defaultdict(list)
    first_solve: dict[str, float] = {}
    trial_walls: list[float] = []
    n_itr: dict[str, list[int]] = defaultdict(list)
    context = TrialContext()  # the planners and initial models of every trial of the benchmark
    started = time.perf_counter()
    total = len(CONDITIONS) * len(PLANNERS) * args.trials
    print(
        f"bench: {total} real trials ({len(CONDITIONS)} conditions x {len(PLANNERS)} planners x "
        f"{args.trials} trials) in this process; progress on stderr, figures at the end",
        flush=True,
    )
    for env, human in CONDITIONS:
        for planner in PLANNERS:
            # One composition per group; the trial index changes nothing else in the config.
            group = compose_settings(
                [f"env={env}", f"human={human}", f"planner={planner}", *args.overrides]
            )
            for trial in range(args.trials):
                settings = build_settings({**group.config, "trial": trial})
                tic = time.perf_counter()
                outcome = run_trial(settings, context=context)
                trial_walls.append(time.perf_counter() - tic)
                n_itr[planner].append(outcome.summary.n_itr)
                print(
                    f"  {progress_text(len(trial_walls), total, time.perf_counter() - started)}: "
                    f"{env} {human} {planner} trial {trial}, {trial_walls[-1]:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
                for k, step in enumerate(outcome.steps):
                    if planner not in first_solve and k == 0:
                        first_solve[planner] = step.plan_time
                        continue
                    plan_times[planner].append(step.plan_time)
                    iterations[planner].append(step.iterations)
                    feasible[planner].append(step.plan_status == "feasible")

    info = environment_info()
    print(f"machine: {info['platform']}, {os.cpu_count()} cores, Python {info['python']}")
    print(f"load average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    wall = time.perf_counter() - started
    print(f"trials: {len(trial_walls)} ({args.trials} per condition x planner), wall {wall:.1f} s")
    available = [lib for _, lib in libraries if lib.available]
    if available:
        print(
            f"NLP libraries: {len(libraries)}, {n_compiled} compiled now in {compile_wall:.1f} s "
            f"({args.jobs} at a time), cache {available[0].options.resolved_cache_dir()}"
        )
    else:
        print("NLP libraries: none (codegen off or no C compiler): every NLP is interpreted")
    print("NLP build time per planner and GP buffer size (graph, solver, library load):")
    for built in context.built_planners():
        spec = built.spec
        name = f"{spec.safety} {spec.safety_params.omega_max if spec.safety == 'casi' else ''}"
        how = "compiled" if built.compiled else "interpreted"
        print(f"  {name:9s} buffer {spec.gp_max_points:3d}: {built.build_time:.3f} s, {how}")
    for planner in PLANNERS:
        print(
            f"{planner:8s} first solve {first_solve.get(planner, float('nan')) * MS:.1f} ms | "
            f"PlanTime ms {_stats(plan_times[planner], MS)} | "
            f"iterations median {np.median(iterations[planner]):.0f} | "
            f"feasible {np.mean(feasible[planner]):.1%} | mean #Itr {np.mean(n_itr[planner]):.1f}"
        )
    print(f"trial wall time s: {_stats(trial_walls)}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    print(f"peak resident memory of this process: {peak:.0f} MiB")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
