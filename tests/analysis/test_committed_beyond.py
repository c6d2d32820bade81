"""The committed runs beyond the paper (docs/extensions.md) are what their records give.

Like ``results/paper`` (tests/analysis/test_analysis_compact.py): each report is rebuilt from
the committed compact records and compared file by file (``analysis.check_report``), and the
pairings of the noise-aware planners with the paper's and the stress run's trials and the stress
runs' impacts are rebuilt and compared the same way (text exactly, numbers within ``REL_TOL``).
A run whose folder is not committed (yet) is skipped; one that is must be what its records give
(``make report-beyond`` runs the same checks).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from analysis.ablation import main as ablation_main
from analysis.baselines import main as baselines_main
from analysis.check_report import check_report, check_written, compare_text
from analysis.impacts import main as impacts_main
from analysis.variants import main as variants_main

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "results"
#: The pairs of `make report-noise-aware` and `make report-stress-pn` (Makefile NOISE_AWARE_PAIRS).
NOISE_AWARE_PAIRS = ("ca=ca_pn", "casi_06=casi_06_pn", "casi_03=casi_03_pn")
#: The runs of planner variants, each with its committed baseline (Makefile NOISE_AWARE_BASELINE,
#: STRESS_PN_BASELINE), the run that baseline is extracted from, its environments and the
#: variants' side of the pairing (records, or the per-trial summary of a run committed as
#: summaries, docs/records.md).
PAIRED_RUNS = {
    "noise_aware": (
        "results/noise_aware/paper_baseline_trials.csv",
        "paper",
        "env1,env2",
        "results/noise_aware/records",
    ),
    "stress_pn": (
        "results/stress_pn/stress_baseline_trials.csv",
        "stress",
        "env1,env2,env3,env4,env5",
        "results/stress_pn/summaries/trials.csv",
    ),
}
#: The runs committed as per-trial summaries, not records (Makefile SUMMARY_RUNS).
SUMMARY_RUNS = ("stress_pn",)
#: The pairs of `make report-baselines` (Makefile BASELINES_PAIRS, BASELINES_STRESS_PAIRS).
BASELINES_PAIRS = (
    "--pair ca=ssm --pair casi_06=ssm --pair casi_03=ssm --pair ca=pfl --pair casi_06=pfl "
    "--pair casi_03=pfl --equal-safety ca=ssm --equal-safety casi_03=pfl"
)
#: ISO/TS 15066's baselines (Makefile `baselines`, `baselines-stress`): each run with the
#: reference run its baseline table is extracted from (all five environments) and its pairs.
BASELINE_RUNS = {
    "baselines": ("paper", BASELINES_PAIRS),
    "baselines_stress": ("stress", f"--pair none=ssm --pair none=pfl {BASELINES_PAIRS}"),
}
#: S5: Omega = (2/3) ||vR - vH||; a robot at this speed hits a still human at Omega = 0.6.
UNSAFE_AT_06_SPEED = 0.9


def _committed(run: str) -> Path:
    records = RESULTS / run / "records"
    if not (records / "compact.json").is_file():
        pytest.skip(f"no committed {run} run: {records.relative_to(REPO)} is absent")
    return records


def _summaries(run: str) -> Path:
    summaries = RESULTS / run / "summaries"
    if not (summaries / "trials.csv").is_file():
        pytest.skip(f"no committed {run} run: {summaries.relative_to(REPO)} is absent")
    return summaries


def _committed_run(run: str) -> Path:
    """The committed run's records, or the summaries of a run committed as summaries."""
    return _summaries(run) if run in SUMMARY_RUNS else _committed(run)


@pytest.mark.parametrize(
    "run", ["stress", "noise_aware", "stress_fast", "baselines", "baselines_stress"]
)
def test_committed_report_is_reproduced(run: str) -> None:
    records = _committed(run)
    result = check_report(records, RESULTS / run / "report")
    assert result.ok, "\n".join(d.describe() for d in result.differences)


@pytest.mark.parametrize("run", sorted(PAIRED_RUNS))
def test_committed_pairing_of_the_noise_aware_planners_is_reproduced(
    run: str, tmp_path: Path
) -> None:
    _committed_run(run)
    pairs = [arg for pair in NOISE_AWARE_PAIRS for arg in ("--pair", pair)]
    out = tmp_path / "paired"
    baseline, _, _, variants = PAIRED_RUNS[run]
    arguments = [baseline, variants, *pairs]
    here = Path.cwd()
    os.chdir(REPO)  # the sources are named relative to the repository in VARIANTS.md
    try:
        assert variants_main([*arguments, "--out", str(out)]) == 0
    finally:
        os.chdir(here)
    committed = RESULTS / run / "paired"
    for name in ("VARIANTS.md", "variants.csv"):
        difference = compare_text(name, (committed / name).read_text(), (out / name).read_text())
        assert difference is None, difference.describe()


def test_the_stress_pn_baseline_is_the_stress_run(tmp_path: Path) -> None:
    """The stress_pn pairing's baseline is what `make stress-pn` extracts from the committed
    stress run (`analysis.ablation baseline`), not a hand-made table. (The committed noise-aware
    baseline is the paper run of the earlier human, until the widened grid is rerun.)"""
    _committed_run("stress_pn")
    baseline, source, envs, _ = PAIRED_RUNS["stress_pn"]
    rebuilt = tmp_path / "baseline.csv"
    records = str(RESULTS / source / "records")
    assert ablation_main(["baseline", records, str(rebuilt), "--envs", envs]) == 0
    difference = compare_text("baseline", (REPO / baseline).read_text(), rebuilt.read_text())
    assert difference is None, difference.describe()


def test_the_baselines_pairs_are_the_makefiles() -> None:
    """The pairs checked here are the ones `make report-baselines` checks."""
    makefile = (REPO / "Makefile").read_text().replace("\\\n", " ")
    (line,) = [x for x in makefile.splitlines() if x.startswith("BASELINES_PAIRS :=")]
    assert line.split(":=", 1)[1].split() == BASELINES_PAIRS.split()
    (line,) = [x for x in makefile.splitlines() if x.startswith("BASELINES_STRESS_PAIRS :=")]
    expected = BASELINE_RUNS["baselines_stress"][1].replace(BASELINES_PAIRS, "$(BASELINES_PAIRS)")
    assert line.split(":=", 1)[1].split() == expected.split()


@pytest.mark.parametrize("run", sorted(BASELINE_RUNS))
def test_committed_pairing_of_the_baselines_is_reproduced(run: str, tmp_path: Path) -> None:
    """`make report-baselines`: SSM and PFL against every reference planner, rebuilt from the
    run's folder alone (its records and its committed baseline table)."""
    _committed(run)
    source, pairs = BASELINE_RUNS[run]
    baseline = f"results/{run}/{source}_baseline_trials.csv"
    out = tmp_path / "paired"
    here = Path.cwd()
    os.chdir(REPO)  # the sources are named relative to the repository in BASELINES.md
    try:
        arguments = [baseline, f"results/{run}/records", *pairs.split()]
        assert baselines_main([*arguments, "--out", str(out)]) == 0
    finally:
        os.chdir(here)
    for name in ("BASELINES.md", "baselines.csv"):
        committed = RESULTS / run / "paired" / name
        difference = compare_text(name, committed.read_text(), (out / name).read_text())
        assert difference is None, difference.describe()


@pytest.mark.parametrize("run", sorted(BASELINE_RUNS))
def test_the_baselines_reference_table_is_the_committed_run(run: str, tmp_path: Path) -> None:
    """The baselines' reference table is what `make baselines` extracts from the committed
    reference run (`analysis.ablation baseline`, all five environments), not a hand-made one."""
    _committed(run)
    source = BASELINE_RUNS[run][0]
    rebuilt = tmp_path / "baseline.csv"
    records = str(RESULTS / source / "records")
    envs = "env1,env2,env3,env4,env5"
    assert ablation_main(["baseline", records, str(rebuilt), "--envs", envs]) == 0
    committed = RESULTS / run / f"{source}_baseline_trials.csv"
    difference = compare_text("baseline", committed.read_text(), rebuilt.read_text())
    assert difference is None, difference.describe()


def test_the_stress_test_does_test_safe_impact() -> None:
    """What experiment=stress was built for (docs/method.md S13.3): the unconstrained baseline
    has collisions above Omega_max = 0.3, recounted by the audit from the sub-steps."""
    _committed("stress")
    audit = pd.read_csv(RESULTS / "stress" / "report" / "audit_collisions.csv")
    baseline = audit.loc[audit["planner"] == "none"]
    assert (baseline["max_impact_potential"] > 0.3).any()


def test_the_fast_robot_makes_impacts_unsafe_by_its_own_speed() -> None:
    """What experiment=stress_fast was built for (docs/method.md S13.6): the unconstrained robot
    hits the human at a speed that alone is unsafe at Omega_max = 0.6, recounted from the
    sub-steps, and such an impact is above 0.6."""
    _committed("stress_fast")
    impacts = pd.read_csv(RESULTS / "stress_fast" / "impacts" / "impacts.csv")
    baseline = impacts.loc[impacts["planner"] == "none"]
    fast = baseline.loc[baseline["robot_speed"] > UNSAFE_AT_06_SPEED]
    assert not fast.empty
    assert (fast["omega"] > 0.6).any()


@pytest.mark.parametrize("run", ["stress", "stress_pn", "stress_fast", "baselines_stress"])
def test_committed_impacts_of_the_stress_runs_are_reproduced(run: str, tmp_path: Path) -> None:
    """IMPACTS.md (and impacts.csv) from the records; for a run committed as summaries,
    IMPACTS.md from its committed per-collision summary."""
    _committed_run(run)
    summary = run in SUMMARY_RUNS
    here = Path.cwd()
    os.chdir(REPO)  # the records are named relative to the repository in IMPACTS.md
    try:
        given = f"results/{run}/summaries/impacts.csv" if summary else f"results/{run}/records"
        assert impacts_main([given, "--out", str(tmp_path)]) == 0
    finally:
        os.chdir(here)
    for name in ("IMPACTS.md",) if summary else ("IMPACTS.md", "impacts.csv"):
        committed = RESULTS / run / "impacts" / name
        difference = compare_text(name, committed.read_text(), (tmp_path / name).read_text())
        assert difference is None, difference.describe()


@pytest.mark.parametrize("run", SUMMARY_RUNS)
def test_committed_summaries_agree_with_themselves(run: str) -> None:
    """A run committed as summaries: every trial's collisions in its per-trial table are the
    collisions the audit recomputed from the sub-steps (impacts.csv, one row per collision), in
    number and in the unsafe ones; and its label tables name every planner and behaviour (its
    provenance: the test below)."""
    summaries = _summaries(run)
    trials = pd.read_csv(summaries / "trials.csv")
    impacts = pd.read_csv(summaries / "impacts.csv")
    keys = ["env", "human", "planner", "trial"]
    counted = impacts.groupby(keys).agg(n=("omega", "size"), unsafe=("unsafe", "sum"))
    merged = trials.merge(counted.reset_index(), on=keys, how="left").fillna({"n": 0, "unsafe": 0})
    assert len(merged) == len(trials) and len(counted) <= len(trials)
    assert (merged["n"] == merged["n_collisions"]).all()
    assert (merged["unsafe"] == merged["n_unsafe_collisions"]).all()
    assert merged["n"].sum() == len(impacts) > 0
    planners = pd.read_csv(summaries / "planners.csv")
    behaviours = pd.read_csv(summaries / "behaviours.csv")
    assert set(trials["planner"]) == set(planners["planner"])
    assert set(trials["human"]) == set(behaviours["human"])


@pytest.mark.parametrize(
    ("run", "table"),
    [
        ("stress_pn", "trials.csv"),
        ("omega_curve", "curve.csv"),
        ("omega_curve_stress", "curve.csv"),
    ],
)
def test_committed_summaries_name_a_clean_commit_of_main_for_every_trial(
    run: str, table: str
) -> None:
    """A run committed as summaries keeps each swept trial's provenance: every one from a
    commit that is an ancestor of this checkout's HEAD (on main), on a clean tree."""
    summaries = RESULTS / run / "summaries"
    if not (summaries / table).is_file():
        pytest.skip(f"no committed {run} run")
    trials = pd.read_csv(summaries / table)
    provenance = pd.read_csv(summaries / "provenance.csv")
    keys = ["env", "human", "planner", "trial"]
    assert provenance[keys].equals(trials[keys])
    assert provenance["git_dirty"].eq(False).all(), f"{run}: a trial ran on a dirty tree"
    for commit in provenance["git_commit"].unique():
        done = subprocess.run(
            ["git", "merge-base", "--is-ancestor", commit, "HEAD"], cwd=REPO, capture_output=True
        )
        if done.returncode == 128:  # not a git checkout, or a shallow one without it
            pytest.skip(f"git cannot tell whether {commit[:8]} is an ancestor of HEAD")
        assert done.returncode == 0, f"{run}: {commit[:8]} is not on this branch"


@pytest.mark.parametrize("curve", ["omega_curve", "omega_curve_stress"])
def test_committed_omega_curve_is_reproduced(curve: str) -> None:
    """`make report-omega-curve`: the committed curve's report is what its committed summaries
    give (docs/extensions.md). Skipped in a checkout without the curve's summaries."""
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
