"""The committed runs beyond the paper (docs/extensions.md) are what their records give.

Like ``results/paper`` (tests/analysis/test_analysis_compact.py): each report is rebuilt from
the committed compact records and compared file by file (``analysis.check_report``), and the
pairing of the noise-aware planners with the paper's and the stress run's impacts are rebuilt
and compared the same way (text exactly, numbers within ``REL_TOL``).
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest

from analysis.check_report import check_report, check_written, compare_text
from analysis.impacts import main as impacts_main
from analysis.variants import main as variants_main

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "results"
#: The pairs of `make report-noise-aware` (Makefile NOISE_AWARE_PAIRS).
NOISE_AWARE_PAIRS = ("ca=ca_pn", "casi_06=casi_06_pn", "casi_03=casi_03_pn")


def _committed(run: str) -> Path:
    records = RESULTS / run / "records"
    if not (records / "compact.json").is_file():
        pytest.skip(f"no committed {run} run: {records.relative_to(REPO)} is absent")
    return records


@pytest.mark.parametrize("run", ["stress", "noise_aware"])
def test_committed_report_is_reproduced(run: str) -> None:
    records = _committed(run)
    result = check_report(records, RESULTS / run / "report")
    assert result.ok, "\n".join(d.describe() for d in result.differences)


def test_committed_pairing_of_the_noise_aware_planners_is_reproduced(tmp_path: Path) -> None:
    records = _committed("noise_aware")
    pairs = [arg for pair in NOISE_AWARE_PAIRS for arg in ("--pair", pair)]
    out = tmp_path / "paired"
    # The baseline is the paper run the noise-aware one was paired with (the earlier human).
    baseline = "results/noise_aware/paper_baseline_trials.csv"
    arguments = [baseline, "results/noise_aware/records", *pairs]
    assert records == RESULTS / "noise_aware" / "records"
    here = Path.cwd()
    os.chdir(REPO)  # the sources are named relative to the repository in VARIANTS.md
    try:
        assert variants_main([*arguments, "--out", str(out)]) == 0
    finally:
        os.chdir(here)
    committed = RESULTS / "noise_aware" / "paired"
    for name in ("VARIANTS.md", "variants.csv"):
        difference = compare_text(name, (committed / name).read_text(), (out / name).read_text())
        assert difference is None, difference.describe()


def test_the_stress_test_does_test_safe_impact() -> None:
    """What experiment=stress was built for (docs/method.md S13.3): the unconstrained baseline
    has collisions above Omega_max = 0.3, recounted by the audit from the sub-steps."""
    _committed("stress")
    audit = pd.read_csv(RESULTS / "stress" / "report" / "audit_collisions.csv")
    baseline = audit.loc[audit["planner"] == "none"]
    assert (baseline["max_impact_potential"] > 0.3).any()


def test_committed_impacts_of_the_stress_run_are_reproduced(tmp_path: Path) -> None:
    _committed("stress")
    here = Path.cwd()
    os.chdir(REPO)  # the records are named relative to the repository in IMPACTS.md
    try:
        assert impacts_main(["results/stress/records", "--out", str(tmp_path)]) == 0
    finally:
        os.chdir(here)
    for name in ("IMPACTS.md", "impacts.csv"):
        committed = RESULTS / "stress" / "impacts" / name
        difference = compare_text(name, committed.read_text(), (tmp_path / name).read_text())
        assert difference is None, difference.describe()


@pytest.mark.parametrize("curve", ["omega_curve", "omega_curve_stress"])
def test_committed_omega_curve_is_reproduced(curve: str) -> None:
    """`make report-omega-curve`: the committed curve's report is what its committed summaries
    give (docs/extensions.md). Skipped until the curve has been run and committed."""
    summaries = RESULTS / curve / "summaries"
    if not summaries.is_dir():
        pytest.skip(f"no committed {curve} run: {summaries.relative_to(REPO)} is absent")
    writer = f"analysis.omega_curve report results/{curve}/summaries"
    here = Path.cwd()
    os.chdir(REPO)  # the summaries are named relative to the repository in OMEGA_CURVE.md
    try:
        result = check_written(Path("results") / curve / "report", [writer])
    finally:
        os.chdir(here)
    assert result.ok, "\n".join(d.describe() for d in result.differences)
