"""Table II values, order and bold marks (analysis.tables)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.collect import gather, trials_frame
from analysis.tables import (
    layout_from,
    order_envs,
    order_humans,
    order_planners,
    table2_frame,
    table2_latex,
    table2_markdown,
)
from tests.analysis import synthetic


def test_orders_known_then_sorted() -> None:
    assert order_envs(["env10", "env2", "envX", "env1", "env9"]) == [
        "env1",
        "env2",
        "env9",
        "env10",
        "envX",
    ]
    assert order_humans(["zigzag", "away_robot", "indep", "to_robot", "calm"]) == [
        "indep",
        "to_robot",
        "away_robot",
        "calm",
        "zigzag",
    ]
    assert order_planners(["ca", "mine", "casi_03", "casi_06"]) == [
        "casi_06",
        "casi_03",
        "ca",
        "mine",
    ]


def test_table_values_and_bold(sweep: synthetic.Sweep) -> None:
    collection = gather(sweep.root)
    trials = trials_frame(collection)
    layout = layout_from(trials)
    assert layout.planners == ("casi_06", "casi_03", "ca")
    assert layout.conditions[:3] == (
        ("env1", "indep"),
        ("env1", "to_robot"),
        ("env1", "away_robot"),
    )
    table = table2_frame(trials, layout, collection.expected_per_cell())
    cell = table.set_index(["metric", "env", "human", "planner"]).sort_index()
    expected = np.mean([synthetic.n_itr("env2", "to_robot", "ca", k) for k in range(5)])
    assert cell.loc[("n_itr", "env2", "to_robot", "ca"), "mean"] == pytest.approx(expected)
    assert cell.loc[("n_itr", "env2", "to_robot", "ca"), "n"] == 5
    assert cell.loc[("n_itr", "env2", "to_robot", "ca"), "se"] > 0
    # #Itr: CASI (0.6) alone is lowest
    itr = table.loc[table["metric"] == "n_itr"]
    assert set(itr.loc[itr["lowest"], "planner"]) == {"casi_06"}
    # #SafeColl in env1/indep: CASI (0.3) and CA tie at 0.2 (both bold), CASI (0.6) has 0.4
    safe = cell.loc[("n_safe_collisions", "env1", "indep")]
    assert safe["lowest"].to_dict() == {"casi_06": False, "casi_03": True, "ca": True}
    markdown = table2_markdown(table, layout, "NOTE")
    assert "| #SafeColl | CASI (0.3) | **0.20** |" in markdown
    assert "| #SafeColl | CASI (0.6) | 0.40 |" in markdown
    assert markdown.index("CASI (0.6)") < markdown.index("CASI (0.3)") < markdown.index("| CA |")
    assert "NOTE" in markdown
    header = markdown.splitlines()[0]
    assert (
        header.index("env1 H-Indep-R") < header.index("env1 H-To-R") < header.index("env1 H-Away-R")
    )
    latex = table2_latex(table, layout, "NOTE")
    assert r"\multicolumn{3}{c}{env1}" in latex
    assert r"\textbf{0.20}" in latex
    assert "PlanTime (s)" in latex


def test_partial_cells_marked() -> None:
    rows = [
        ("env1", "indep", p, k, 10.0 + (p == "ca")) for p in ("ca", "casi_06") for k in range(3)
    ]
    trials = pd.DataFrame(rows, columns=["env", "human", "planner", "trial", "n_itr"]).assign(
        status="ok", n_safe_collisions=0.0, n_unsafe_collisions=0.0, plan_time_mean=0.1
    )
    trials = pd.concat(
        [
            trials,
            pd.DataFrame(
                [{"env": "env1", "human": "calm", "planner": "ca", "trial": 0, "status": "missing"}]
            ),
        ],
        ignore_index=True,
    )
    layout = layout_from(trials)
    assert layout.conditions == (("env1", "indep"), ("env1", "calm"))
    expected = {
        ("env1", "indep", "ca"): 5,
        ("env1", "indep", "casi_06"): 3,
        ("env1", "calm", "ca"): 1,
    }
    table = table2_frame(trials, layout, expected)
    markdown = table2_markdown(table, layout, "partial")
    assert "11.0†" in markdown  # CA has 3 of 5 trials
    assert "| #Itr | CASI (0.6) | **10.0** | — |" in markdown
    # ties: every planner bold when all PlanTimes are equal
    plan = table.loc[(table["metric"] == "plan_time_mean") & (table["human"] == "indep")]
    assert plan["lowest"].all()
