"""analysis.compare and analysis.ablation: paired comparisons of two runs, oracle-tested."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis import ablation, compare
from analysis.collect import write_csv
from tests.analysis import synthetic


def _trials(shift: dict[str, float], seed: int = 0, n: int = 12) -> pd.DataFrame:
    """A trial table of 2 cells x 2 planners x n trials; ``shift`` per planner adds to #Itr."""
    rng = np.random.default_rng(seed)
    rows = []
    for env in ("env1", "env2"):
        for planner in ("ca", "casi_06"):
            for trial in range(n):
                base = 10 + trial % 5 + (3 if planner == "ca" else 0)
                rows.append(
                    {
                        "env": env,
                        "human": "away_robot",
                        "planner": planner,
                        "trial": trial,
                        "status": "ok",
                        "n_itr": float(base + shift.get(planner, 0.0) * (trial % 3)),
                        "n_safe_collisions": float(rng.integers(0, 3)),
                        "n_unsafe_collisions": 0.0,
                        "plan_time_mean": float(rng.uniform(0.01, 0.03)),
                    }
                )
    return pd.DataFrame(rows)


def test_cells_and_pooled_rows_equal_scipy_on_the_paired_differences() -> None:
    a, b = _trials({}), _trials({"ca": -2.0}, seed=1)
    table = compare.compare_runs(a, b, ["n_itr"])
    cell = table[(table["env"] == "env1") & (table["planner"] == "ca")].iloc[0]
    x = a[(a.env == "env1") & (a.planner == "ca")].sort_values("trial")["n_itr"].to_numpy()
    y = b[(b.env == "env1") & (b.planner == "ca")].sort_values("trial")["n_itr"].to_numpy()
    assert cell["n_pairs"] == 12
    assert cell["mean_a"] == pytest.approx(x.mean()) and cell["mean_b"] == pytest.approx(y.mean())
    assert cell["difference"] == pytest.approx(y.mean() - x.mean())
    d = y - x
    expected = stats.wilcoxon(d, zero_method="wilcox", correction=False, method="exact")
    if np.all(d[d != 0] == d[d != 0][0]):  # tied differences: the permutation branch
        expected = stats.wilcoxon(d, zero_method="wilcox", method=stats.PermutationMethod())
    assert cell["p_value"] == pytest.approx(expected.pvalue, rel=1e-9)
    pooled = table[(table["env"] == compare.POOLED) & (table["planner"] == "ca")].iloc[0]
    assert pooled["n_pairs"] == 24
    # CASI (0.6) unchanged: every difference zero, p = 1.
    unchanged = table[(table["env"] == compare.POOLED) & (table["planner"] == "casi_06")].iloc[0]
    assert unchanged["difference"] == 0.0 and unchanged["p_value"] == 1.0


def test_only_common_keys_are_paired() -> None:
    a = _trials({})
    b = _trials({}).iloc[5:]  # the first five trials are missing from B
    table = compare.compare_runs(a, b, ["n_itr"])
    assert table["n_pairs"].sum() == 2 * (len(b))  # cells + pooled rows count each pair twice


def test_cli_on_csv_and_on_records(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a, b = _trials({}), _trials({"ca": 1.0}, seed=2)
    a.to_csv(tmp_path / "a.csv", index=False)
    b.to_csv(tmp_path / "b.csv", index=False)
    assert (
        compare.main(
            [str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--out", str(tmp_path / "o")]
        )
        == 0
    )
    assert "#Itr" in capsys.readouterr().out
    assert (tmp_path / "o" / "compare.csv").is_file()
    sweep = synthetic.write_sweep(tmp_path / "sweep")  # a records directory as run A
    assert compare.main([str(sweep.root), str(tmp_path / "a.csv"), "--metric", "n_itr"]) == 0
    a.assign(env="env9").to_csv(tmp_path / "c.csv", index=False)
    assert compare.main([str(tmp_path / "a.csv"), str(tmp_path / "c.csv")]) == 2  # no pair


def test_cli_refuses_unusable_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "x.txt").write_text("not a table")
    assert compare.main([str(tmp_path / "x.txt"), str(tmp_path / "x.txt")]) == 2
    assert "error:" in capsys.readouterr().err


def test_ablation_report_attributes_a_planted_effect(tmp_path: Path) -> None:
    """A profile that adds #Itr to CA only is found there, and nowhere else."""
    profiles = {
        ablation.CORRECTED: _trials({}),
        ablation.ORIGINAL: _trials({"ca": -3.0}),
        "switch_a": _trials({"ca": -3.0}),
        "switch_b": _trials({}),
    }
    tables = ablation.build_report(profiles, expected_trials=48)
    attribution = tables["attribution"]
    itr = attribution[(attribution["metric"] == "n_itr") & (attribution["env"] == compare.POOLED)]
    a = itr[(itr["profile"] == "switch_a") & (itr["planner"] == "ca")].iloc[0]
    b = itr[(itr["profile"] == "switch_b") & (itr["planner"] == "ca")].iloc[0]
    assert a["difference"] < 0 and a["p_value"] < 0.01
    assert b["difference"] == 0 and b["p_value"] == 1.0
    assert set(tables["completeness"]["ok_trials"]) == {48}
    sources = {name: name for name in profiles}
    report = ablation.write_report(tmp_path / "report", tables, sources, ["env1", "env2"])
    text = report.read_text()
    assert "switch_a" in text and (tmp_path / "report" / "fig_ablation.png").is_file()


def test_ablation_report_is_built_from_its_own_summaries_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The baselines are the ablation's own summaries: no other run is read (issue 17)."""
    summaries = tmp_path / "ablation" / "summaries"
    summaries.mkdir(parents=True)
    profiles = {
        ablation.CORRECTED: _trials({}),
        ablation.ORIGINAL: _trials({"ca": -3.0}),
        "switch_b": _trials({}),
    }
    for name, frame in profiles.items():
        write_csv(frame, summaries / f"{name}.csv", exact=True)
    out = tmp_path / "out"
    arguments = ["report", str(tmp_path / "ablation"), "--out", str(out), "--trials", "48"]
    assert ablation.main(arguments) == 0
    text = (out / "REPORT.md").read_text()
    assert f"`{summaries / 'corrected.csv'}`" in text and f"`{summaries / 'original.csv'}`" in text
    attribution = pd.read_csv(out / "attribution.csv")
    unchanged = attribution[
        (attribution["profile"] == "switch_b") & (attribution["metric"] == "plan_time_mean")
    ]
    assert (unchanged["difference"] == 0).all() and (unchanged["p_value"] == 1).all()
    assert not (tmp_path / "ablation" / "report").exists()  # --out, not DIR/report
    (summaries / "original.csv").unlink()
    assert ablation.main(arguments) == 2
    err = capsys.readouterr().err
    assert "original.csv: no original baseline" in err and "ablation baseline" in err


def test_compare_warns_when_it_pairs_plantime_across_compiled_and_interpreted() -> None:
    """Issue 17: 0.118 s interpreted against 0.020 s compiled is not a difference of method."""
    a, b = _trials({}), _trials({})
    assert compare.evaluation_mismatch(a, b) is None  # tables without the column: unknown
    a["nlp_evaluation"], b["nlp_evaluation"] = "compiled", "compiled"
    assert compare.evaluation_mismatch(a, b) is None
    b.loc[b.index[:5], "nlp_evaluation"] = "interpreted"
    warning = compare.evaluation_mismatch(a, b)
    assert warning is not None and warning.startswith("warning: PlanTime pairs 5 of 48 trials")
    assert "5 compiled in A vs interpreted in B" in warning


def test_the_records_nlp_reaches_the_trials_table(tmp_path: Path) -> None:
    import json

    from analysis.collect import NLP_COLUMN, gather, trials_frame

    keys = synthetic.all_keys(envs=["env1"], humans=["indep"], planners=["ca"], n_trials=3)
    synthetic.write_sweep(tmp_path / "old", keys)
    assert NLP_COLUMN not in trials_frame(gather(tmp_path / "old"))  # older records: unchanged
    synthetic.write_sweep(tmp_path / "new", keys)
    for i, path in enumerate(sorted((tmp_path / "new").glob("**/record.json"))):
        record = json.loads(path.read_text())
        record["nlp"] = {"compiled_steps": i, "interpreted_steps": 1 if i < 2 else 0}
        path.write_text(json.dumps(record))
    frame = trials_frame(gather(tmp_path / "new"))
    assert list(frame[NLP_COLUMN]) == ["interpreted", "mixed", "compiled"]


def test_an_ablation_row_is_labelled_with_its_switch_and_value() -> None:
    """Issue 17: the row of ``solid_obstacles: false`` read "solid_obstacles"."""
    config = {"fidelity": {"solid_obstacles": False, "human_qp_box": "original"}}
    assert ablation.run_label("solid_obstacles", config) == "solid_obstacles: false"
    assert ablation.run_label("human_qp_box", config) == "human_qp_box: original"
    assert ablation.run_label("corrected", config) == "corrected"  # a profile, not a switch


def test_ssms_protective_stops_reach_the_trials_table(tmp_path: Path) -> None:
    """The optional ``summary.n_protective_stops`` (docs/method.md S13.5) becomes a column only
    when some record has it; older records' tables stay as they were."""
    import json

    from analysis.collect import STOPS_COLUMN, gather, trials_frame

    keys = synthetic.all_keys(envs=["env1"], humans=["indep"], planners=["ca"], n_trials=3)
    synthetic.write_sweep(tmp_path / "old", keys)
    assert STOPS_COLUMN not in trials_frame(gather(tmp_path / "old"))
    synthetic.write_sweep(tmp_path / "new", keys)
    for i, path in enumerate(sorted((tmp_path / "new").glob("**/record.json"))):
        record = json.loads(path.read_text())
        for k, step in enumerate(record["steps"]):
            step["protective_stop"] = k < i
        record["summary"]["n_protective_stops"] = min(i, len(record["steps"]))
        path.write_text(json.dumps(record))
    frame = trials_frame(gather(tmp_path / "new"))
    assert list(frame[STOPS_COLUMN]) == [0.0, 1.0, 2.0]
