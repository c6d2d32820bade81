"""Run the fidelity ablation: the ablation grid once per switch flipped alone (docs/fidelity.md).

Each switch of :mod:`pipeline.fidelity` is flipped from the ``corrected`` profile to the
original's value, alone, and ``experiment=ablation`` (env1 and env2 x 3 behaviours x 3 planners
x 30 trials) is swept into ``OUT/<switch>/`` with the project's own sweeper, so every run has its
manifest, resumes after an interruption and records failures. The baselines (corrected and
original) are the same trials of ``results/paper`` and ``results/paper_original``.

Usage::

    python -m pipeline.ablation [--out results/ablation/runs] [--jobs 2] [--switch NAME ...]

Then ``python -m analysis.ablation`` summarises and reports (``make ablation`` does all three).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from pipeline.fidelity import flip_overrides


def sweep_command(switch: str, out: Path, jobs: int) -> list[str]:
    """The sweep of one switch's run."""
    return [
        sys.executable,
        "-m",
        "pipeline.run",
        "-m",
        "experiment=ablation",
        *flip_overrides()[switch],
        f"results_dir={out / switch}",
        f"hydra.launcher.n_jobs={jobs}",
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    switches = list(flip_overrides())
    parser = argparse.ArgumentParser(prog="python -m pipeline.ablation", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/ablation/runs"))
    parser.add_argument("--jobs", type=int, default=2, help="local workers per sweep")
    parser.add_argument(
        "--switch", action="append", choices=switches, help="run only these (default: all)"
    )
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    chosen = args.switch or switches
    started = time.perf_counter()
    for number, switch in enumerate(chosen, start=1):
        print(
            f"ablation {number}/{len(chosen)}: {switch} ({' '.join(flip_overrides()[switch])})"
            f" -> {args.out / switch}",
            flush=True,
        )
        code = subprocess.call(sweep_command(switch, args.out, args.jobs))
        if code != 0:
            print(f"ablation: the sweep of {switch} exited with {code}", file=sys.stderr)
            return code
    print(f"ablation: {len(chosen)} runs in {time.perf_counter() - started:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
