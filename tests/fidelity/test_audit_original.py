"""The audit recounts collisions judged by the original's rule (ORIGINAL 8.1), full and compact."""

from __future__ import annotations

from pathlib import Path

import pytest

from analysis.audit import audit_records
from analysis.collect import gather
from analysis.compact import compact_directory
from pipeline.campaign.record import execute
from pipeline.settings.config import build_settings
from tests.pipeline.conftest import compose_plain


@pytest.fixture(scope="module")
def judged_trials(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three real trials that collide (twice each in results/paper), judged the original's
    way."""
    root = tmp_path_factory.mktemp("original_judging")
    for trial in (4, 5, 9):
        settings = build_settings(
            compose_plain(
                [
                    f"results_dir={root}",
                    "env=env1",
                    "human=indep",
                    "planner=casi_03",
                    f"trial={trial}",
                    "loop.max_steps=8",
                    "fidelity.collision_judging=original",
                ]
            )
        )
        assert execute(settings).status == "ok"
    return root


def test_audit_agrees_with_original_judging(judged_trials: Path, tmp_path: Path) -> None:
    collection = gather(judged_trials)
    result = audit_records(list(collection.records.values()), root=judged_trials)
    assert not result.disagreements
    assert result.events, "these trials collide"
    # The compact form keeps every step's end state, so the audit agrees there too.
    out = tmp_path / "compact"
    compact_directory(judged_trials, out)
    compacted = gather(out)
    again = audit_records(list(compacted.records.values()), root=out)
    assert not again.disagreements
    assert [e.max_impact_potential for e in again.events] == pytest.approx(
        [e.max_impact_potential for e in result.events]
    )
