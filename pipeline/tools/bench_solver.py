"""An experiment, not a default: IPOPT against a second CasADi NLP backend (``make bench-solver``).

The 90 trials of ``experiment=bench`` (5 environments x 3 behaviours x 3 planners x 2 trials)
run in this process, with the planner's NLP interpreted (``codegen.mode=off``) so that both
solvers evaluate the same CasADi functions. For every solve of a trial the planner's IPOPT and
the second backend (:data:`BACKENDS`: ``sqpmethod`` with qpOASES, or FATROP) are called with the
same start, bounds and parameters:

* ``--mode shadow`` (default): IPOPT's solution drives the trial, so the trials are the
  reference; per planner it prints the median PlanTime (CasADi's ``t_wall_total``) of both, the
  share of solves whose solution differs from IPOPT's by more than 1e-6 (and 1e-3) in any
  decision variable, the share the second backend reports as solved, and the share of its
  points that satisfy every constraint within the planner's feasibility tolerance;
* ``--mode closed``: the second backend's solution drives the trial; it prints the same and, per
  planner, how many trials' #Itr differ from a shadow run's (IPOPT's) and the two-sided
  Wilcoxon signed-rank test of #Itr (second - IPOPT) over the paired trials.

The harness replaces ``Planner._create_solver`` in this process only, wrapping the IPOPT
solver: nothing of the project's default path changes, and no record is written. It measures;
it asserts nothing (docs/performance.md, "A second solver").

Usage::

    python -m pipeline.tools.bench_solver [--backend sqp_qpoases|fatrop] [--trials 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.stats import wilcoxon  # noqa: E402

from pipeline.loop.context import TrialContext  # noqa: E402
from pipeline.loop.trial import run_trial  # noqa: E402
from pipeline.method import planner as planner_module  # noqa: E402
from pipeline.settings.compose import PLANNERS, compose_settings  # noqa: E402
from pipeline.settings.config import build_settings  # noqa: E402
from pipeline.tools.machine import load_average  # noqa: E402

#: The bench grid (conf/experiment/bench.yaml).
ENVS = ("env1", "env2", "env3", "env4", "env5")
HUMANS = ("indep", "to_robot", "away_robot")
#: The second backends: CasADi plugin and options (quiet, timed, no failure raised).
BACKENDS: dict[str, tuple[str, dict[str, Any]]] = {
    "sqp_qpoases": (
        "sqpmethod",
        {
            "qpsol": "qpoases",
            "qpsol_options": {"printLevel": "none", "error_on_fail": False},
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "print_time": False,
            "max_iter": 200,
            "error_on_fail": False,
            "calc_lam_p": False,
            "record_time": True,
        },
    ),
    "fatrop": (
        "fatrop",
        {
            "structure_detection": "none",
            "fatrop": {"print_level": 0},
            "print_time": False,
            "error_on_fail": False,
            "calc_lam_p": False,
            "record_time": True,
        },
    ),
}


class PairedSolver:
    """The planner's IPOPT solver and a second backend, called with the same arguments."""

    def __init__(self, owner: Any, ipopt: Any, backend: str, drive: str, rows: list) -> None:
        name, options = BACKENDS[backend]
        self.owner, self.ipopt, self.drive, self.rows = owner, ipopt, drive, rows
        with _quiet_stdout():
            self.second = ca.nlpsol("second", name, ipopt.oracle(), options)
        self._stats: dict[str, Any] = {}

    def __call__(self, **arguments: Any) -> dict[str, Any]:
        first = self.ipopt(**arguments)
        first_stats = self.ipopt.stats()
        with _quiet_stdout():  # qpOASES prints its banner and errors itself, whatever its level
            other = self.second(**arguments)
        other_stats = self.second.stats()
        x_ipopt = np.asarray(first["x"], dtype=float).ravel()
        x_other = np.asarray(other["x"], dtype=float).ravel()
        violated, _ = self.owner._violations(x_other, arguments["p"])
        spec = self.owner.spec
        self.rows.append(
            {
                "planner": f"{spec.safety} {spec.safety_params.omega_max}",
                "t_ipopt": first_stats.get("t_wall_total", np.nan),
                "t_second": other_stats.get("t_wall_total", np.nan),
                "solved_second": bool(other_stats.get("success")),
                "feasible_second": not violated,
                "dx": float(np.max(np.abs(x_ipopt - x_other))),
                "iterations_ipopt": first_stats.get("iter_count", -1),
                "iterations_second": other_stats.get("iter_count", -1),
            }
        )
        if self.drive == "second":
            self._stats = other_stats
            return dict(other)
        self._stats = first_stats
        return dict(first)

    def stats(self) -> dict[str, Any]:
        return self._stats

    def __getattr__(self, name: str) -> Any:  # oracle(), get_function() ... of IPOPT's
        return getattr(self.ipopt, name)


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """File descriptor 1 to /dev/null within the block (C code's prints included)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


@contextmanager
def paired_solvers(backend: str, drive: str, rows: list) -> Iterator[None]:
    """Within the block every new planner solves with a :class:`PairedSolver`."""
    original = planner_module.Planner._create_solver

    def create(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        self._solver = PairedSolver(self, self._solver, backend, drive, rows)

    planner_module.Planner._create_solver = create  # type: ignore[method-assign]
    try:
        yield
    finally:
        planner_module.Planner._create_solver = original  # type: ignore[method-assign]


def run(
    backend: str,
    drive: str,
    n_trials: int,
    envs: Sequence[str] = ENVS,
    humans: Sequence[str] = HUMANS,
    planners: Sequence[str] = PLANNERS,
) -> tuple[list, list]:
    """The bench trials with paired solvers: (per-solve rows, per-trial rows)."""
    rows: list[dict[str, Any]] = []
    trials: list[dict[str, Any]] = []
    context = TrialContext()
    started = time.perf_counter()
    with paired_solvers(backend, drive, rows):
        for env in envs:
            for human in humans:
                for planner in planners:
                    group = compose_settings(
                        [f"env={env}", f"human={human}", f"planner={planner}", "codegen.mode=off"]
                    )
                    for trial in range(n_trials):
                        settings = build_settings({**group.config, "trial": trial})
                        outcome = run_trial(settings, context=context)
                        key = {"env": env, "human": human, "planner": planner, "trial": trial}
                        trials.append({**key, "n_itr": outcome.summary.n_itr})
                        print(
                            f"  {drive}: {env} {human} {planner} trial {trial}: "
                            f"{outcome.summary.n_itr} steps, {time.perf_counter() - started:.0f} s",
                            file=sys.stderr,
                            flush=True,
                        )
    return rows, trials


def solve_table(rows: list) -> pd.DataFrame:
    """Per planner: solves, median PlanTime (ms) of both, shares differing, solved, feasible,
    median iterations of both."""
    frame = pd.DataFrame(rows)
    return frame.groupby("planner").agg(
        solves=("dx", "size"),
        ipopt_ms=("t_ipopt", lambda x: 1000 * float(np.median(x))),
        second_ms=("t_second", lambda x: 1000 * float(np.median(x))),
        differ_1e6=("dx", lambda x: float((x > 1e-6).mean())),
        differ_1e3=("dx", lambda x: float((x > 1e-3).mean())),
        solved=("solved_second", "mean"),
        feasible=("feasible_second", "mean"),
        iterations_ipopt=("iterations_ipopt", "median"),
        iterations_second=("iterations_second", "median"),
    )


def itr_table(reference: list, closed: list) -> pd.DataFrame:
    """Per planner: trials, how many changed #Itr, the means and the paired Wilcoxon p."""
    keys = ["env", "human", "planner", "trial"]
    merged = pd.DataFrame(reference).merge(pd.DataFrame(closed), on=keys, suffixes=("", "_2"))
    out = []
    for planner, group in merged.groupby("planner"):
        differ = group["n_itr_2"] != group["n_itr"]
        p = wilcoxon(group["n_itr_2"], group["n_itr"]).pvalue if differ.any() else 1.0
        out.append(
            {
                "planner": planner,
                "trials": len(group),
                "changed": int(differ.sum()),
                "itr_ipopt": group["n_itr"].mean(),
                "itr_second": group["n_itr_2"].mean(),
                "p": p,
            }
        )
    return pd.DataFrame(out).set_index("planner")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.tools.bench_solver", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--backend", choices=sorted(BACKENDS), default="sqp_qpoases")
    parser.add_argument("--trials", type=int, default=2, help="trials per condition (bench: 2)")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error(f"--trials: {args.trials} is not a number of trials >= 1")
    print(f"bench-solver: IPOPT and {args.backend} on the bench trials, NLP interpreted")
    shadow_rows, reference = run(args.backend, "ipopt", args.trials)
    print("\nshadow (IPOPT drives the trials; the second backend solves the same NLPs):")
    print(solve_table(shadow_rows).round(3).to_string())
    closed_rows, closed = run(args.backend, "second", args.trials)
    print(f"\nclosed loop ({args.backend} drives the trials):")
    print(solve_table(closed_rows).round(3).to_string())
    print("\n#Itr, paired by trial (closed loop against IPOPT):")
    print(itr_table(reference, closed).round(3).to_string())
    print(f"load average at the end: {load_average()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
