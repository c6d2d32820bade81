"""Names and paths (records.layout): every file of a trial stays inside its results folder."""

from __future__ import annotations

from pathlib import Path

import pytest

import records
from records import LayoutError, TrialKey


@pytest.mark.parametrize("name", ["env1", "to_robot", "casi-06", "H2", "a" * 64])
def test_safe_names_pass(name: str) -> None:
    assert records.name_problem(name) is None


@pytest.mark.parametrize(
    "name",
    ["", "/some/absolute/path", "../../../escaped", "a/b", "..", ".hidden", "a b", "a" * 65, 3],
)
def test_unsafe_names_are_named(name: object) -> None:
    assert records.name_problem(name) == f"must be {records.NAME_RULE}"


def test_trial_dir_is_the_layout(tmp_path: Path) -> None:
    key = TrialKey("env1", "indep", "casi_06", 7)
    assert records.trial_dir(tmp_path, key) == tmp_path / "env1" / "indep" / "casi_06" / "trial_07"


@pytest.mark.parametrize(
    ("key", "named"),
    [
        (TrialKey("/tmp/x", "indep", "ca", 0), "env name '/tmp/x'"),
        (TrialKey("env1", "../../../escaped", "ca", 0), "human name '../../../escaped'"),
        (TrialKey("env1", "indep", "a/b", 0), "planner name 'a/b'"),
        (TrialKey("env1", "indep", "ca", -1), "trial must be a non-negative integer"),
    ],
)
def test_trial_dir_refuses_unsafe_keys(tmp_path: Path, key: TrialKey, named: str) -> None:
    with pytest.raises(LayoutError, match=named.replace(".", r"\.")):
        records.trial_dir(tmp_path, key)


def test_trial_dir_refuses_a_link_out_of_the_results_folder(tmp_path: Path) -> None:
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    root = tmp_path / "results"
    root.mkdir()
    (root / "env1").symlink_to(outside)
    with pytest.raises(LayoutError, match="lies outside the results folder"):
        records.trial_dir(root, TrialKey("env1", "indep", "ca", 0))
    assert not records.inside(root, root / ".." / "x")
    assert records.inside(root, root / "a" / "b")


def test_leftover_files(tmp_path: Path) -> None:
    trial = tmp_path / "env1" / "indep" / "ca" / "trial_00"
    trial.mkdir(parents=True)
    for name in (".record.json.abc.tmp", records.RUNNING_FILE, "record.json"):
        (trial / name).write_text("x")
    (tmp_path / ".manifest.json.q.tmp").write_text("x")
    assert records.leftover_files(tmp_path) == [
        tmp_path / ".manifest.json.q.tmp",
        trial / ".record.json.abc.tmp",
        trial / records.RUNNING_FILE,
    ]
