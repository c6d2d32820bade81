"""Run the fidelity ablation: the ablation grid once per switch flipped alone (docs/fidelity.md).

``experiment=ablation`` (env1 and env2 x 3 behaviours x 3 planners x 30 trials) is swept into
``OUT/<switch>/`` once for each switch of :mod:`pipeline.settings.fidelity` flipped alone from the
corrected profile to the original's value, with the project's own sweeper (manifest, resume
after an interruption, failures recorded). The baselines are the same 540 trials of
``results/paper`` (corrected) and ``results/paper_original`` (original): same seeds, same
configs; the report checks that they come from the same code as the runs (``--switch corrected``
runs the corrected baseline here as well).

Usage::

    python -m pipeline.campaign.ablation [--out results/ablation/runs] [--jobs 2] [--switch NAME
    ...]

Then ``python -m analysis.ablation`` summarises and reports (``make ablation`` does all three).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from pipeline.settings.fidelity import flip_overrides

#: The run of the corrected profile itself (no switch flipped).
CORRECTED = "corrected"


def runs() -> dict[str, tuple[str, ...]]:
    """Every run of the ablation: name -> its overrides (``corrected`` first)."""
    return {CORRECTED: (), **flip_overrides()}


def sweep_command(switch: str, out: Path, jobs: int) -> list[str]:
    """The sweep of one run."""
    return [
        sys.executable,
        "-m",
        "pipeline.run",
        "-m",
        "experiment=ablation",
        *runs()[switch],
        f"results_dir={out / switch}",
        f"hydra.launcher.n_jobs={jobs}",
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    switches = list(runs())
    default = list(flip_overrides())
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.campaign.ablation", description=__doc__
    )
    parser.add_argument("--out", type=Path, default=Path("results/ablation/runs"))
    parser.add_argument("--jobs", type=int, default=2, help="local workers per sweep")
    parser.add_argument(
        "--switch",
        action="append",
        choices=switches,
        help="run only these (default: every switch; 'corrected' runs the baseline too)",
    )
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    chosen = args.switch or default
    started = time.perf_counter()
    for number, switch in enumerate(chosen, start=1):
        print(
            f"ablation {number}/{len(chosen)}: {switch} ({' '.join(runs()[switch]) or 'corrected'})"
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
