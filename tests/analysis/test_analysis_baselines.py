"""analysis.baselines: every (reference, baseline) pair on its own, per behaviour and pooled."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import baselines
from analysis.collect import InputError, write_csv
from analysis.stats import signed_rank_test

HUMANS = ("indep", "to_robot")
#: (planner, omega_max_judged): CA, CASI (0.3) and CASI (0.6) of a reference run, SSM, PFL.
JUDGED = {"ca": 0.3, "casi_03": 0.3, "casi_06": 0.6, "ssm": 0.3, "pfl": 0.3}


def _trials(
    planners: tuple[str, ...], humans: tuple[str, ...] = HUMANS, n: int = 8, stream: int = 0
) -> pd.DataFrame:
    """Ok trials whose outcomes differ by planner, behaviour and trial (generator ``stream``)."""
    rng = np.random.default_rng(stream)
    rows = []
    for planner in planners:
        for human in humans:
            for trial in range(n):
                rows.append(
                    {
                        "env": "env1" if trial % 2 else "env2",
                        "human": human,
                        "planner": planner,
                        "trial": trial,
                        "seed": 1000 * HUMANS.index(human) + trial if human in HUMANS else trial,
                        "status": "ok",
                        "n_itr": float(rng.integers(5, 50)),
                        "reached_goal": bool(rng.integers(0, 2)),
                        "n_unsafe_collisions": float(rng.integers(0, 3)),
                        "n_safe_collisions": float(rng.integers(0, 4)),
                        "omega_max_judged": JUDGED[planner],
                    }
                )
    return pd.DataFrame(rows)


def test_one_baseline_pairs_with_several_references_and_the_reverse() -> None:
    reference, runs = _trials(("ca", "casi_06", "casi_03")), _trials(("ssm", "pfl"), stream=1)
    pairs = [("ca", "ssm"), ("casi_03", "ssm"), ("ca", "pfl"), ("casi_03", "pfl")]
    table = baselines.baseline_table(reference, runs, pairs, [("ca", "ssm"), ("casi_03", "pfl")])
    assert list(table.columns) == list(baselines.COLUMNS)
    assert len(table) == len(pairs) * (len(HUMANS) + 1)
    for (ref, base), rows in table.groupby(["reference", "baseline"]):
        assert rows["equal_safety"].all() == ((ref, base) in {("ca", "ssm"), ("casi_03", "pfl")})
        for row in rows.itertuples():
            a = reference.loc[reference["planner"] == ref]
            b = runs.loc[runs["planner"] == base]
            if row.human != "all":
                a, b = a.loc[a["human"] == row.human], b.loc[b["human"] == row.human]
            a, b = a.sort_values(["human", "trial"]), b.sort_values(["human", "trial"])
            assert row.n_pairs == len(a) == len(b)
            assert row.itr_reference == pytest.approx(a["n_itr"].mean())
            assert row.itr_baseline == pytest.approx(b["n_itr"].mean())
            test = signed_rank_test(b["n_itr"].to_numpy(), a["n_itr"].to_numpy())
            assert row.p_value == pytest.approx(test.p_value)
            assert row.reached_baseline == int(b["reached_goal"].sum())
            assert row.unsafe_reference == int(a["n_unsafe_collisions"].sum())
            assert row.unsafe_trials_baseline == int((b["n_unsafe_collisions"] > 0).sum())
            assert row.safe_baseline == int(b["n_safe_collisions"].sum())
            assert row.omega_judged_reference == JUDGED[ref]
    # The streams differ, so the pairs do too: the test is not of identical samples.
    assert (table["itr_difference"] != 0).all()


def test_a_grid_of_one_behaviour_has_no_pooled_row() -> None:
    table = baselines.baseline_table(
        _trials(("ca",), humans=("lunge",)),
        _trials(("ssm",), humans=("lunge",), stream=1),
        [("ca", "ssm")],
    )
    assert list(table["human"]) == ["lunge"]


def test_equal_safety_needs_one_threshold_and_a_listed_pair() -> None:
    reference, runs = _trials(("casi_06",)), _trials(("pfl",))
    with pytest.raises(InputError, match="not at one threshold"):
        baselines.baseline_table(reference, runs, [("casi_06", "pfl")], [("casi_06", "pfl")])
    with pytest.raises(InputError, match="not one of the --pair"):
        baselines.baseline_table(reference, runs, [("casi_06", "pfl")], [("ca", "pfl")])


def test_paired_trials_must_share_their_seeds() -> None:
    reference, runs = _trials(("ca",)), _trials(("ssm",))
    runs.loc[runs.index[0], "seed"] += 1
    with pytest.raises(InputError, match="differ in seed"):
        baselines.baseline_table(reference, runs, [("ca", "ssm")])


def test_a_planner_judged_at_two_thresholds_is_refused() -> None:
    reference, runs = _trials(("ca",)), _trials(("ssm",))
    runs.loc[runs.index[0], "omega_max_judged"] = 0.6
    with pytest.raises(InputError, match="judged at omega_max_judged"):
        baselines.baseline_table(reference, runs, [("ca", "ssm")])


def test_cli_writes_the_table_and_marks_the_equal_pairs(tmp_path: Path) -> None:
    ref, runs = tmp_path / "reference.csv", tmp_path / "baselines.csv"
    write_csv(_trials(("ca", "casi_03")), ref)
    write_csv(_trials(("ssm", "pfl"), stream=1), runs)
    out = tmp_path / "paired"
    arguments = [str(ref), str(runs), "--pair", "ca=ssm", "--pair", "casi_03=pfl"]
    assert baselines.main([*arguments, "--equal-safety", "casi_03=pfl", "--out", str(out)]) == 0
    text = (out / "BASELINES.md").read_text()
    assert (
        "At equal safety (`=` in the table: pairs whose planners admit the same impact): "
        "CASI (0.3) and PFL." in text
    )
    assert len(pd.read_csv(out / "baselines.csv")) == 2 * (len(HUMANS) + 1)
    assert baselines.main([*arguments, "--pair", "casi_06=pfl", "--out", str(out)]) == 2
