"""Chunks of trials per launcher job (pipeline.campaign.chunks): whole units, balanced, exact
configs."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser

import records
from pipeline.campaign import chunks
from tests.pipeline.conftest import compose_plain


@pytest.mark.parametrize(
    ("n_units", "workers"), [(450, 2), (450, 1), (7, 2), (3, 2), (1, 4), (0, 2)]
)
def test_chunk_sizes_cover_every_unit_largest_first(n_units: int, workers: int) -> None:
    sizes = chunks.chunk_sizes(n_units, workers)
    assert sum(sizes) == n_units and all(s >= 1 for s in sizes)
    assert sizes == sorted(sizes, reverse=True)
    if n_units >= 4 * workers:
        # Guided self-scheduling: few jobs (set-up paid rarely), a small last one (balance).
        assert len(sizes) < n_units / 4 and sizes[-1] == 1


def test_chunk_sizes_respect_a_bound() -> None:
    assert chunks.chunk_sizes(10, 1, max_units=3) == [3, 3, 2, 1, 1]
    with pytest.raises(ValueError, match="workers"):
        chunks.chunk_sizes(10, 0)


def test_chunks_keep_the_planners_of_a_trial_together_and_in_order() -> None:
    # The sweep's order: planner outer, trial inner; a unit is one (condition, trial).
    trials = [
        (env, planner, t)
        for env in ("env1", "env2")
        for planner in ("ca", "casi_06", "casi_03")
        for t in range(5)
    ]
    keys = [(env, t) for env, _, t in trials]
    out = chunks.chunks(trials, keys, workers=2)
    assert sorted(t for chunk in out for t in chunk) == sorted(trials)
    seen: set[tuple[str, int]] = set()
    for chunk in out:
        units = []
        for env, _, t in chunk:
            if (env, t) not in units:
                units.append((env, t))
        for unit in units:
            members = [p for env, p, t in chunk if (env, t) == unit]
            assert members == ["ca", "casi_06", "casi_03"], unit  # whole, in sweep order
            assert unit not in seen
            seen.add(unit)
        # Consecutive: a unit's trials follow each other inside the chunk.
        positions = {u: [i for i, (e, _, t) in enumerate(chunk) if (e, t) == u] for u in units}
        assert all(p == list(range(p[0], p[0] + 3)) for p in positions.values())


def test_chunk_file_round_trip_keeps_every_config_exactly(tmp_path: Path) -> None:
    configs = [
        compose_plain([f"planner={p}", f"trial={t}"]) for p in ("ca", "casi_03") for t in (0, 1)
    ]
    sources = {"env": "conf/env/env1.yaml (or a command-line override)"}
    path = chunks.write_chunk(tmp_path / "chunk_00000.json", [(c, sources) for c in configs])
    back = chunks.read_chunk(path)
    assert [c for c, _ in back] == configs
    assert [records.config_hash(c) for c, _ in back] == [records.config_hash(c) for c in configs]
    assert all(s == sources for _, s in back)


@pytest.mark.parametrize("name", ["plain", "with space", "it's", "back\\slash", "a\\'b", "a=b,c"])
def test_chunk_override_survives_hydras_parser(tmp_path: Path, name: str) -> None:
    path = tmp_path / name / "chunk_00001.json"
    (override,) = OverridesParser.create().parse_overrides([chunks.chunk_override(path)])
    assert override.key_or_group == chunks.CHUNK_KEY
    assert override.value() == str(path)


def test_unreadable_chunk_is_named(tmp_path: Path) -> None:
    path = tmp_path / "chunk.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match=r"chunk\.json"):
        chunks.read_chunk(path)
