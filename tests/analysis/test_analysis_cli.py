"""End to end: `python -m analysis` outputs, partial grids, bad input, import isolation."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.__main__ import main
from analysis.audit import EXIT_INPUT
from records import FLOAT_DIGITS
from tests.analysis import synthetic

OUTPUTS = (
    "trials.csv",
    "table2.md",
    "table2.tex",
    "table2.csv",
    "wilcoxon.csv",
    "claims.csv",
    "audit_collisions.csv",
    "audit_summary.csv",
    "provenance.csv",
    "REPORT.md",
)
FIGURES = (
    "fig6_itr",
    "fig_itr_distribution",
    "fig4_snapshot",
    "fig_safecoll",
    "fig_plantime",
    "fig_impact_potential",
)


def test_outputs_exist(analysed: Path) -> None:
    for name in OUTPUTS:
        assert (analysed / name).stat().st_size > 0, name
    for stem in FIGURES:
        for ext in ("png", "pdf"):
            assert (analysed / f"{stem}.{ext}").stat().st_size > 1000, (stem, ext)


def test_report_sections(analysed: Path) -> None:
    text = (analysed / "REPORT.md").read_text()
    for heading in (
        "## Table II",
        "## Wilcoxon signed-rank tests",
        "## The paper's claims (S10)",
        "## Figures",
        "## Impact potential of the collisions",
        "## Containment of the one-step prediction",
        "## Safety audit",
        "## Grid completeness",
        "## Provenance",
    ):
        assert heading in text
    assert "Complete grid: 90 of 90 expected trials ok." in text
    assert "![fig6_itr](fig6_itr.png)" in text
    assert "zero_method=`wilcox`" in text
    assert synthetic.COMMIT in text
    # Every synthetic trial ran from 00:00:00 to 00:00:02 for 1.5 s: the sweep's span is 2 s.
    assert "(2 s from the first start to the last end); total trial wall time 135 s." in text
    assert "trial 0, step 2" in text  # the planted plan-enters-ellipsoid step of Fig. 4
    assert "smallest attainable p" in text
    # The planted collisions (Omega 0.2, 0.45, 0.7) and their counts against both thresholds.
    assert "largest 0.7" in text
    assert "![fig_impact_potential](fig_impact_potential.png)" in text


def test_audit_without_out_prints_and_writes_nothing(
    sweep: synthetic.Sweep, capsys: pytest.CaptureFixture[str]
) -> None:
    from analysis import audit

    before = sorted(p.relative_to(sweep.root) for p in sweep.root.rglob("*"))
    assert audit.main([str(sweep.root), "--omega-max", "0.4"]) == audit.EXIT_OK
    out = capsys.readouterr().out
    assert sorted(p.relative_to(sweep.root) for p in sweep.root.rglob("*")) == before
    assert "unsafe at 0.4" in out and "largest impact potential 0.7" in out
    assert "unsafe: env2/to_robot/casi_06/trial_03 step 4: Omega 0.7 > 0.4" in out


def test_trials_and_wilcoxon_csv(analysed: Path) -> None:
    trials = pd.read_csv(analysed / "trials.csv")
    assert len(trials) == 90
    for column in (
        "env",
        "human",
        "planner",
        "trial",
        "seed",
        "status",
        "n_itr",
        "reached_goal",
        "n_safe_collisions",
        "n_unsafe_collisions",
        "plan_time_mean",
        "feasible_share",
        "min_distance",
        "containment_position_rate",
        "wall_time_s",
        "record_path",
    ):
        assert column in trials.columns
    tests = pd.read_csv(analysed / "wilcoxon.csv")
    pooled = tests.loc[(tests["scope"] == "pooled") & (tests["zero_method"] == "wilcox")]
    assert len(pooled) == 12  # 4 metrics x 3 planner pairs
    assert set(tests["zero_method"]) == {"wilcox", "pratt", "zsplit"}
    assert (pooled["n_matched"] == 30).all()
    assert {"alternative", "correction", "method", "rank_biserial", "n_nonzero", "p_holm"} <= set(
        tests.columns
    )
    claims = pd.read_csv(analysed / "claims.csv")
    verdict = dict(zip(claims["claim_id"], claims["claim_verdict"], strict=False))
    assert verdict["a"] == "not supported"  # unsafe collisions were planted
    assert verdict["b"] == verdict["c"] == verdict["d"] == "supported"


def test_partial_grid_is_stated_everywhere(tmp_path: Path) -> None:
    missing = ("env1", "to_robot", "casi_03", 3)
    failed = ("env2", "indep", "ca", 1)
    sweep = synthetic.write_sweep(tmp_path / "s", skip=[missing], failed=[failed])
    out = tmp_path / "rep"
    assert main([str(sweep.root), "--out", str(out)]) == 0
    sentence = "PARTIAL grid: 88 of 90 expected trials ok, 1 missing, 1 failed"
    report = (out / "REPORT.md").read_text()
    assert sentence in report
    assert "env1/to_robot/casi_03/trial_03" in report
    assert "env2/indep/ca/trial_01: RuntimeError: synthetic failure" in report
    assert sentence in (out / "table2.md").read_text()
    assert sentence in (out / "table2.tex").read_text()
    assert (pd.read_csv(out / "claims.csv")["data_note"].str.contains(sentence)).all()
    trials = pd.read_csv(out / "trials.csv")
    assert sorted(trials["status"].unique()) == ["failed", "missing", "ok"]
    table = pd.read_csv(out / "table2.csv")
    short = table.loc[table["n"] < table["n_expected"]]
    assert {(r.env, r.human, r.planner) for r in short.itertuples()} == {missing[:3], failed[:3]}
    tests = pd.read_csv(out / "wilcoxon.csv")
    row = tests.loc[
        (tests["scope"] == "pooled")
        & (tests["zero_method"] == "wilcox")
        & (tests["metric"] == "n_itr")
        & (tests["planner_a"] == "casi_03")
        & (tests["planner_b"] == "ca")
    ].iloc[0]
    assert (row["n_matched"], row["n_dropped_a"], row["n_dropped_b"]) == (28, 1, 1)


@pytest.mark.parametrize("case", ["empty", "foreign", "invalid_json", "missing_key"])
def test_bad_input_named(tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "d"
    root.mkdir()
    named = root
    if case == "foreign":
        (root / "data.csv").write_text("a,b\n1,2\n")
    if case in ("invalid_json", "missing_key"):
        synthetic.write_sweep(root, keys=synthetic.all_keys(n_trials=1))
        named = synthetic.trial_dir(root, ("env1", "indep", "ca", 0)) / "record.json"
        if case == "invalid_json":
            named.write_text('{"schema_version": 1,')
        else:
            data = json.loads(named.read_text())
            del data["summary"]["n_safe_collisions"]
            named.write_text(json.dumps(data))
    assert main([str(root)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert str(named) in err
    if case == "missing_key":
        assert "'summary.n_safe_collisions' is missing" in err
    if case in ("invalid_json", "missing_key"):
        assert main([str(root), "--skip-unreadable"]) == 0
        report = (root / "report" / "REPORT.md").read_text()
        assert "Unreadable record files (1)" in report
        assert named.relative_to(root).as_posix() in report  # named relative to the sweep


def test_mixed_provenance_fatal_unless_allowed(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    key = ("env2", "away_robot", "casi_03", 4)
    path = synthetic.trial_dir(sweep.root, key) / "record.json"
    synthetic.write_trial(sweep.root, key, commit="0123456789abcdef")
    assert main([str(sweep.root), "--out", str(tmp_path / "r")]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "git_commit" in err
    assert str(path) in err
    assert main([str(sweep.root), "--out", str(tmp_path / "r"), "--allow-mixed"]) == 0
    report = (tmp_path / "r" / "REPORT.md").read_text()
    assert "## WARNING: mixed provenance" in report
    assert "0123456789abcdef (1 records)" in report


def test_unpaired_planners_are_refused_naming_the_trials(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Trials of one (env, behaviour, trial) with another seed (a second sweep with another
    base seed into the same folder) must not be paired by the signed-rank tests (S1.5)."""
    path = synthetic.trial_dir(sweep.root, ("env1", "to_robot", "casi_03", 2)) / "record.json"
    data = json.loads(path.read_text())
    data["seed"] += 1
    path.write_text(json.dumps(data))
    assert main([str(sweep.root), "--out", str(tmp_path / "r")]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "1 trial(s) whose planners did not see the same trial" in err
    assert (
        "env1/to_robot/trial_02: planners differ in seed (ca: 12, casi_03: 13, casi_06: 12)" in err
    )
    assert not (tmp_path / "r").exists()
    assert main([str(sweep.root), "--out", str(tmp_path / "r"), "--allow-mixed"]) == EXIT_INPUT


def test_fig4_request(sweep: synthetic.Sweep, tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main([str(sweep.root), "--out", str(out), "--fig4", "env2,to_robot,3,4"]) == 0
    assert "env2, H-To-R, trial 3, step 4" in (out / "REPORT.md").read_text()


def test_module_entry_points_run(sweep: synthetic.Sweep, tmp_path: Path) -> None:
    shutil.rmtree(sweep.root / "env2")
    for module in ("analysis", "analysis.audit"):
        proc = subprocess.run(
            [sys.executable, "-m", module, str(sweep.root), "--out", str(tmp_path / module)],
            capture_output=True,
            text=True,
            check=False,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr


def test_import_isolation() -> None:
    code = (
        "import sys, analysis, analysis.__main__, analysis.audit, analysis.report\n"
        "bad = [m for m in ('casadi', 'pymunk', 'pipeline', 'envs2d', 'hydra') "
        "if any(k == m or k.startswith(m + '.') for k in sys.modules)]\n"
        "print(','.join(bad))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert proc.stdout.strip() == ""


def test_iterations_mean_is_the_mean_of_the_steps_iterations(
    analysed: Path, sweep_template: synthetic.Sweep
) -> None:
    """``iterations_mean`` (the load-independent twin of PlanTime) against the record files."""
    trials = pd.read_csv(analysed / "trials.csv")
    sweep = sweep_template.root
    checked = 0
    for row in trials.itertuples(index=False):
        record = json.loads((sweep / str(row.record_path)).read_text())
        expected = np.mean([step["iterations"] for step in record["steps"]])
        # trials.csv holds 12 significant digits (records/text.py): one unit of the 12th.
        assert row.iterations_mean == pytest.approx(expected, rel=10.0 ** (1 - FLOAT_DIGITS))
        checked += 1
    assert checked == 90
    assert trials["iterations_mean"].nunique() > 1  # the synthetic steps vary


def test_the_analysis_says_what_it_is_doing(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 17: ``make report`` was silent for 3 minutes; each stage now prints a line."""
    from analysis.__main__ import main

    assert main([str(sweep.root), "--out", str(tmp_path / "report")]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("analysis: ")]
    stages = [re.sub(r" \(\d+ s\)$", "", x) for x in lines]
    n = len(sweep.written)
    assert stages == [
        f"analysis: reading the records of {sweep.root}",
        f"analysis: {n} records read; tables and signed-rank tests",
        f"analysis: safety audit of {n} ok trials",
        "analysis: claims and figures",
    ]
