"""The labels of behaviours and planners in every table, figure and caption (S9, S10).

A behaviour's or planner's label is part of its config (``label:`` in ``conf/human/*.yaml`` and
``conf/planner/*.yaml``), so a new behaviour file labels its own rows and legends with no code
change. The records carry the resolved config; every record the analysis loads teaches its
labels here (:func:`learn`, called by :meth:`analysis.records.LoadedRecord.of`), and
:func:`human_label` / :func:`planner_label` answer from what was learnt. Records without a label
(older records, synthetic test records) fall back to the paper's labels, then to the name.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

HUMAN_LABELS: Mapping[str, str] = {
    "indep": "H-Indep-R",
    "to_robot": "H-To-R",
    "away_robot": "H-Away-R",
}
"""The paper's behaviours in their order (S1.3), and their labels when no record says."""
PLANNER_LABELS: Mapping[str, str] = {
    "casi_06": "CASI (0.6)",
    "casi_03": "CASI (0.3)",
    "ca": "CA",
    # Beyond the paper (docs/extensions.md): the noise-aware variants and the unconstrained
    # baseline.
    "casi_06_pn": "CASI (0.6) pn",
    "casi_03_pn": "CASI (0.3) pn",
    "ca_pn": "CA pn",
    "none": "None",
    # ISO/TS 15066's model-free baselines (docs/method.md S13.5).
    "ssm": "SSM",
    "pfl": "PFL",
}
"""The planners in their canonical order (S1.4 then the extensions'), and fallback labels."""

_learnt: dict[str, dict[str, str]] = {"human": {}, "planner": {}}
#: The label tables a per-trial summary keeps beside its ``trials.csv`` (a trials table has no
#: config to learn from; :mod:`analysis.summaries`, :mod:`analysis.omega_curve`): columns
#: ``planner, label, ...`` and ``human, label``.
PLANNERS_FILE, BEHAVIOURS_FILE = "planners.csv", "behaviours.csv"


def learn(config: Mapping[str, Any]) -> None:
    """Remember the ``human`` and ``planner`` labels of one record's resolved config.

    A label learnt later replaces an earlier one of the same name (one analysis reads one
    sweep, whose records of a name share their config).
    """
    for group, names in _learnt.items():
        block = config.get(group)
        if not isinstance(block, Mapping):
            continue
        name, label = block.get("name"), block.get("label")
        if isinstance(name, str) and isinstance(label, str) and label:
            names[name] = label


def learn_beside(table: Path) -> None:
    """Learn the labels of ``planners.csv`` and ``behaviours.csv`` in ``table``'s folder, if any.

    Raises
    ------
    ValueError
        If such a file lacks its name column or ``label``.
    """
    for group, name in (("planner", PLANNERS_FILE), ("human", BEHAVIOURS_FILE)):
        path = table.parent / name
        if not path.is_file():
            continue
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            if not {group, "label"} <= set(reader.fieldnames or ()):
                raise ValueError(f"{path}: expected the columns {group!r} and 'label'")
            for row in reader:
                learn({group: {"name": row[group], "label": row["label"]}})


def forget() -> None:
    """Drop every learnt label (for tests that read several sweeps in one process)."""
    for names in _learnt.values():
        names.clear()


def human_label(name: str) -> str:
    """The label of a behaviour: its records' ``human.label``, else the paper's, else its name."""
    return _learnt["human"].get(name) or HUMAN_LABELS.get(name, name)


def planner_label(name: str) -> str:
    """The label of a planner: its records' ``planner.label``, else the paper's, else its name."""
    return _learnt["planner"].get(name) or PLANNER_LABELS.get(name, name)
