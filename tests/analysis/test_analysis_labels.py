"""Issue 17: a behaviour's and a planner's ``label:`` reach every table, figure and caption."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from analysis import labels
from analysis.collect import gather, ok_trials, trials_frame
from analysis.figures import fig_impact_potential, fig_itr_distribution
from analysis.tables import condition_order, human_label, planner_label
from tests.analysis import synthetic


@pytest.fixture(autouse=True)
def _fresh_labels() -> Iterator[None]:
    labels.forget()
    yield
    labels.forget()


def _labelled_sweep(root: Path) -> Path:
    """A small synthetic sweep whose records carry ``label:`` as the pipeline writes it."""
    keys = synthetic.all_keys(envs=["env1"], humans=["indep", "to_robot"], n_trials=3)
    synthetic.write_sweep(root, keys)
    custom = {"to_robot": "H-Calm-R", "ca": "CA plain"}
    for path in root.glob("**/record.json"):
        record = json.loads(path.read_text())
        for group in ("human", "planner"):
            name = record["config"][group]["name"]
            if name in custom:
                record["config"][group]["label"] = custom[name]
        path.write_text(json.dumps(record))
    return root


def test_labels_come_from_the_records_config(tmp_path: Path) -> None:
    assert human_label("to_robot") == "H-To-R"  # nothing learnt: the paper's label
    collection = gather(_labelled_sweep(tmp_path / "sweep"))
    assert human_label("to_robot") == "H-Calm-R" and planner_label("ca") == "CA plain"
    assert human_label("indep") == "H-Indep-R"  # records without a label keep the paper's
    frame = ok_trials(trials_frame(collection))
    conditions = condition_order(frame["env"], frame["human"])
    planners = ["casi_06", "casi_03", "ca"]
    fig = fig_itr_distribution(frame, planners, conditions, "")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["Indep", "Calm"]
    assert "Calm = H-Calm-R" in ax.get_xlabel()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "CA plain" in legend
    impacts = fig_impact_potential({"ca": np.array([0.1, 0.2])}, ["ca"], "")
    assert any("CA plain" in t.get_text() for t in impacts.axes[0].get_legend().get_texts())


def test_the_report_tables_use_the_records_labels(tmp_path: Path) -> None:
    from analysis.__main__ import main

    root = _labelled_sweep(tmp_path / "sweep")
    out = tmp_path / "report"
    assert main([str(root), "--out", str(out)]) == 0
    table = (out / "table2.md").read_text()
    assert "env1 H-Calm-R" in table and "| CA plain |" in table
    assert "H-To-R" not in table
