"""The compact form (analysis.compact) and the report check (analysis.check_report).

Raw and compact copies of the same sweep must give byte-identical text outputs; the audit must
find the same collisions in both and still catch a tampered count; a committed report must be
what its records produce.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import audit, compact
from analysis.__main__ import main as analysis_main
from analysis.check_report import REL_TOL, check_report, compare_text, writer_command
from analysis.check_report import main as check_main
from analysis.collect import InputError, gather, gather_cell, trials_frame
from analysis.figure_files import encoding
from analysis.records import CONTACT_MARGIN, RecordError
from tests.analysis import synthetic

NOT_COMPARED = {"analysis_run.json", "analysis_machine.json"}
FIGURE_SUFFIXES = {".png", ".pdf"}


def _compact(raw: Path, out: Path) -> Path:
    assert compact.main([str(raw), str(out)]) == compact.EXIT_OK
    return out


@pytest.fixture(scope="session")
def compacted(sweep_template: synthetic.Sweep, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Compact copy of the synthetic sweep, under the same directory name ("sweep")."""
    return _compact(sweep_template.root, tmp_path_factory.mktemp("compact") / "sweep")


@pytest.fixture(scope="session")
def analysed_compact(compacted: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Report directory of `python -m analysis` on the compact copy, its figures real files."""
    out = tmp_path_factory.mktemp("report_compact")
    with encoding():
        assert analysis_main([str(compacted), "--out", str(out)]) == 0
    return out


def _text_files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.suffix not in FIGURE_SUFFIXES and p.name not in NOT_COMPARED
    }


def _rewrite_line(path: Path, number: int, edit: object) -> None:
    """Decompress a condition file, apply ``edit`` to the JSON of line ``number``, recompress."""
    lines = gzip.decompress(path.read_bytes()).decode().splitlines()
    data = json.loads(lines[number - 1])
    edit(data)  # type: ignore[operator]
    lines[number - 1] = json.dumps(data)
    path.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))


def test_layout_and_marker(compacted: Path, sweep_template: synthetic.Sweep) -> None:
    marker = json.loads((compacted / compact.MARKER_FILE).read_text())
    assert marker["format"] == compact.FORMAT
    assert marker["contact_margin"] == CONTACT_MARGIN
    assert marker["n_records"] == len(sweep_template.written)
    assert len(marker["files"]) == 2 * 3 * 3
    assert (compacted / "env1" / "indep" / "ca.jsonl.gz").is_file()
    assert (compacted / "manifest.json").read_bytes() == (
        sweep_template.root / "manifest.json"
    ).read_bytes()
    assert not list(compacted.rglob("record.json"))
    assert not list(compacted.rglob("*.npz"))


def test_report_identical_to_raw(analysed: Path, analysed_compact: Path) -> None:
    raw, small = _text_files(analysed), _text_files(analysed_compact)
    assert sorted(raw) == sorted(small)
    assert "REPORT.md" in raw and "audit_collisions.csv" in raw
    for name in raw:
        assert raw[name] == small[name], name
    for stem in ("fig6_itr", "fig_itr_distribution", "fig4_snapshot"):
        assert (analysed_compact / f"{stem}.png").stat().st_size > 1000
    run = json.loads((analysed_compact / "analysis_run.json").read_text())
    assert run["records"]["form"] == "compact"


def test_audit_cli_identical_and_same_events(
    sweep_template: synthetic.Sweep, compacted: Path, tmp_path: Path
) -> None:
    outs = {}
    for label, root in (("raw", sweep_template.root), ("compact", compacted)):
        outs[label] = tmp_path / label
        assert audit.main([str(root), "--out", str(outs[label])]) == audit.EXIT_OK
    for name in ("audit_collisions.csv", "audit_summary.csv", "audit_disagreements.csv"):
        assert (outs["raw"] / name).read_bytes() == (outs["compact"] / name).read_bytes(), name
    events = pd.read_csv(outs["compact"] / "audit_collisions.csv")
    assert len(events) == len(sweep_template.omegas)
    assert (events["verdict_judged"] == "unsafe").sum() > 0


def test_compaction_is_deterministic(sweep_template: synthetic.Sweep, tmp_path: Path) -> None:
    a = _compact(sweep_template.root, tmp_path / "a")
    b = _compact(sweep_template.root, tmp_path / "b")
    files_a = {p.relative_to(a): p.read_bytes() for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b): p.read_bytes() for p in b.rglob("*") if p.is_file()}
    assert files_a == files_b


def test_tampered_count_is_caught(compacted: Path, tmp_path: Path) -> None:
    root = tmp_path / "sweep"
    shutil.copytree(compacted, root)
    path = root / "env1" / "indep" / "ca.jsonl.gz"  # line 3 = trial 1, one planted collision

    def edit(line: dict) -> None:
        line["record"]["summary"]["n_collisions"] = 0

    _rewrite_line(path, 3, edit)
    result = audit.audit_records(gather(root).ok_records, root=root)
    fields = {d.field for d in result.disagreements}
    assert "summary.n_collisions" in fields
    assert audit.main([str(root), "--out", str(tmp_path / "audit")]) == audit.EXIT_DISAGREEMENT
    rows = pd.read_csv(tmp_path / "audit" / "audit_disagreements.csv")
    assert "env1/indep/ca/trial_01/record.json" in set(rows["path"])


def test_tampered_config_is_refused(compacted: Path, tmp_path: Path) -> None:
    root = tmp_path / "sweep"
    shutil.copytree(compacted, root)

    def edit(line: dict) -> None:
        line["config_own"]["trial"] = 99

    _rewrite_line(root / "env2" / "to_robot" / "casi_06.jsonl.gz", 2, edit)
    with pytest.raises(InputError, match="config_sha256"):
        gather(root)


def test_unlisted_condition_file_is_refused(compacted: Path, tmp_path: Path) -> None:
    root = tmp_path / "sweep"
    shutil.copytree(compacted, root)
    shutil.copy(root / "env1" / "indep" / "ca.jsonl.gz", root / "env1" / "indep" / "x.jsonl.gz")
    with pytest.raises(RecordError, match="does not list"):
        compact.load_compact_records(root)


def test_partial_sweep_identical(tmp_path: Path) -> None:
    keys = synthetic.all_keys(envs=("env1",), n_trials=3)
    raw = tmp_path / "raw" / "sweep"
    synthetic.write_sweep(
        raw, keys, skip=[("env1", "indep", "ca", 2)], failed=[("env1", "to_robot", "casi_03", 1)]
    )
    (synthetic.trial_dir(raw, ("env1", "away_robot", "ca", 0)) / "trajectory.npz").unlink()
    broken = synthetic.trial_dir(raw, ("env1", "indep", "casi_06", 1)) / "record.json"
    broken.write_text("{")
    with pytest.raises(compact.CompactError, match="cannot be read"):
        compact.compact_directory(raw, tmp_path / "refused")
    small = tmp_path / "compact" / "sweep"
    compact.compact_directory(raw, small, skip_unreadable=True)
    a, b = gather(raw, allow_unreadable=True), gather(small, allow_unreadable=True)
    assert a.completeness == b.completeness
    pd.testing.assert_frame_equal(trials_frame(a), trials_frame(b))
    audit_a = audit.audit_records(a.ok_records, root=raw)
    audit_b = audit.audit_records(b.ok_records, root=small)
    for frame in (audit.events_frame, audit.disagreements_frame, audit.summary_frame):
        pd.testing.assert_frame_equal(frame(audit_a), frame(audit_b))
    assert any(d.field == "trajectory.npz" for d in audit_b.disagreements)


def test_collision_distance_beyond_margin_is_refused(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    key = ("env1", "indep", "ca", 0)
    path = synthetic.write_trial(raw, key)
    data = json.loads(path.read_text())
    data["config"]["safety"]["collision_distance"] = CONTACT_MARGIN
    path.write_text(json.dumps(data))
    with pytest.raises(compact.CompactError, match="contact margin"):
        compact.compact_directory(raw, tmp_path / "out")
    assert compact.main([str(raw), str(tmp_path / "out2")]) == compact.EXIT_INPUT


def test_check_report_passes_then_names_the_changed_cell(
    compacted: Path, analysed_compact: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report = tmp_path / "report"
    shutil.copytree(analysed_compact, report)
    result = check_report(compacted, report)
    assert result.ok, [d.describe() for d in result.differences]
    assert {"REPORT.md", "trials.csv", "table2.tex", "audit_collisions.csv"} <= set(result.compared)
    assert "fig6_itr.png" in result.figures
    table = report / "table2.csv"
    lines = table.read_text().splitlines()
    cells = lines[1].split(",")
    cells[-1] = cells[-1] + "1"
    lines[1] = ",".join(cells)
    table.write_text("\n".join(lines) + "\n")
    assert check_main([str(compacted), str(report)]) == 1
    out, err = capsys.readouterr()
    assert "table2.csv: 1 differing line(s)" in err
    assert "line 2:" in err
    # what is checked, said when it starts; how long it took, said when it ends (make report
    # runs its checks side by side: each line names its report)
    assert out.startswith(f"check_report: checking {report} ...\n")
    assert f"{report}: analysis: reading the records of {compacted} (0 s)\n" in out
    assert "wrote" not in out  # the rebuild's other lines are not passed on
    assert re.search(r"nothing was written .*\(\d+ s\)$", err.strip())


def test_check_report_names_missing_and_extra_files(
    compacted: Path, analysed_compact: Path, tmp_path: Path
) -> None:
    report = tmp_path / "report"
    shutil.copytree(analysed_compact, report)
    (report / "claims.csv").unlink()
    (report / "stale.md").write_text("old\n")
    (report / "fig6_itr.png").write_bytes(b"")
    reasons = {d.name: d.reason for d in check_report(compacted, report).differences}
    assert reasons["claims.csv"] == "written by the rebuild, not committed"
    assert reasons["stale.md"] == "committed, but the rebuild does not write it"
    assert reasons["fig6_itr.png"] == "the committed figure is empty"


def test_numbers_compare_within_the_tolerance_and_text_exactly() -> None:
    committed = "env1,ca,0.04849081507161112,14,1e-17,nan"
    assert compare_text("a.csv", committed, "env1,ca,0.04849081507161122,14,0,nan") is None
    assert compare_text("a.csv", committed, "env1,ca,0.0484908150716,14,1e-17,nan") is None
    for changed in (
        "env1,ca,0.04849085,14,1e-17,nan",  # a result, not a rounding
        "env1,ca,0.04849081507161112,15,1e-17,nan",
        "env2,ca,0.04849081507161112,14,1e-17,nan",
        "env1,casi_06,0.04849081507161112,14,1e-17,nan",
        "env1,ca,0.04849081507161112,14,1e-17,",
    ):
        difference = compare_text("a.csv", committed, changed)
        assert difference is not None and difference.lines[0].rebuilt == changed, changed
    assert REL_TOL <= 1e-9


def test_check_writes_nothing_and_update_replaces_only_what_differs(
    compacted: Path, analysed_compact: Path, tmp_path: Path
) -> None:
    report = tmp_path / "report"
    shutil.copytree(analysed_compact, report)
    table, trials = report / "table2.csv", report / "trials.csv"
    original = table.read_text()
    table.write_text(original.replace(",", ";", 1))
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in report.iterdir()}
    assert check_main([str(compacted), str(report)]) == 1
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in report.iterdir()}
    assert after == before  # the check wrote nothing
    trials_mtime = trials.stat().st_mtime_ns
    result = check_report(compacted, report, update=True)
    assert [d.name for d in result.differences] == ["table2.csv"]
    assert "table2.csv" in result.updated and "trials.csv" not in result.updated
    assert table.read_text() == original
    assert trials.stat().st_mtime_ns == trials_mtime
    # the check's rebuild only draws its figures; the update's copies them, real images
    assert "fig6_itr.png" in result.updated
    assert (report / "fig6_itr.png").read_bytes().startswith(b"\x89PNG")
    again = check_report(compacted, report, update=True)
    assert again.ok and again.updated == ()


def test_one_cell_of_a_compact_sweep_is_read_alone_and_as_gather_reads_it(
    compacted: Path, sweep_template: synthetic.Sweep, tmp_path: Path
) -> None:
    whole = gather(compacted)
    env, human, planner = next(iter(whole.expected_per_cell()))
    cell = gather_cell(compacted, env, human, planner)
    wanted = {
        k: r
        for k, r in whole.records.items()
        if (k.env, k.human, k.planner) == (env, human, planner)
    }
    assert wanted and cell.records.keys() == wanted.keys()
    for key, record in cell.records.items():
        assert record.path == wanted[key].path and record.config_hash == wanted[key].config_hash
        for mine, theirs in zip(record.steps, wanted[key].steps, strict=True):
            np.testing.assert_array_equal(mine.robot_position, theirs.robot_position)
    # only the cell's file is decoded: another cell's file, broken, does not stop it
    other = next(
        p
        for p in compacted.glob("*/*/*.jsonl.gz")
        if p != compacted / env / human / f"{planner}.jsonl.gz"
    )
    broken = tmp_path / "sweep"
    shutil.copytree(compacted, broken)
    (broken / other.relative_to(compacted)).write_bytes(b"not gzip")
    assert gather_cell(broken, env, human, planner).records.keys() == wanted.keys()
    with pytest.raises(InputError):
        gather(broken)
    # a raw sweep is read whole
    assert (
        gather_cell(sweep_template.root, env, human, planner).records.keys()
        == gather(sweep_template.root).records.keys()
    )


def test_a_writer_command_is_checked_like_a_report(tmp_path: Path) -> None:
    writer = "analysis.ablation --help"
    assert writer_command(writer, tmp_path)[-2:] == ["--out", str(tmp_path)]
    assert writer_command("m --out {out}/f.png", tmp_path)[-1] == f"{tmp_path}/f.png"
    with pytest.raises(ValueError, match="empty"):
        writer_command("  ", tmp_path)
    assert check_main([str(tmp_path), "--writer", ""]) == 2


@pytest.mark.slow
def test_smoke_run_raw_and_compact_identical(tmp_path: Path) -> None:
    """A real 18-trial sweep (pipeline in a subprocess): raw and compact reports identical."""
    raw = tmp_path / "raw" / "smoke"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    subprocess.run(
        [sys.executable, "-m", "pipeline.run", "-m", "experiment=smoke", f"results_dir={raw}"],
        cwd=tmp_path,
        env=env,
        check=True,
        capture_output=True,
    )
    small = _compact(raw, tmp_path / "compact" / "smoke")
    reports = {}
    for label, root in (("raw", raw), ("compact", small)):
        reports[label] = tmp_path / f"report_{label}"
        # the raw report is checked below like a committed one, whose figures must be files
        with encoding() if label == "raw" else contextlib.nullcontext():
            assert analysis_main([str(root), "--out", str(reports[label])]) == 0
    a, b = _text_files(reports["raw"]), _text_files(reports["compact"])
    assert a == b
    assert check_report(small, reports["raw"]).ok
