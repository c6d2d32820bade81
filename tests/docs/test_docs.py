"""The repository's documents: self-contained, and every section citation ("S4") resolves.

Code comments, configs and docs cite the sections of ``docs/method.md`` by their labels
(``S2.4``, ``S7.2``, ``S11.5``). These tests read the tracked files (``git ls-files``), so they
check exactly what a fresh clone holds.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
METHOD = REPO / "docs" / "method.md"
#: Files whose text may cite sections (source, configs, docs).
CITING_SUFFIXES = (".py", ".md", ".yaml", ".yml", ".toml", ".cfg", "Makefile")
#: A citation: S, a section number, optionally a sub-section ("S4", "S2.4", "S11.7").
CITATION = re.compile(r"\bS(\d{1,2})(?:\.(\d{1,2}))?\b")
#: Where docs/method.md defines a label: a heading ("## S4.", "### S2.4 ...") or a bold label.
LABEL = re.compile(r"^#{2,3} (S\d{1,2}(?:\.\d{1,2})?)\b|\*\*(S\d{1,2}(?:\.\d{1,2})?)\*\*", re.M)


def tracked_files() -> list[Path]:
    """The files of the repository as a fresh clone has them."""
    try:
        out = subprocess.run(
            ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [REPO / line for line in out.splitlines() if (REPO / line).is_file()]


def text_of(path: Path) -> str | None:
    """The file's text, or None for binary files."""
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def method_labels() -> set[str]:
    """Every section label docs/method.md defines."""
    return {a or b for a, b in LABEL.findall(METHOD.read_text(encoding="utf-8"))}


def test_no_file_refers_to_the_steering_repository() -> None:
    forbidden = "../" + "shared"  # spelled in two parts so this file does not match itself
    offenders = [
        str(path.relative_to(REPO))
        for path in tracked_files()
        if (text := text_of(path)) is not None and forbidden in text
    ]
    assert offenders == []


def test_method_defines_every_top_level_section() -> None:
    labels = method_labels()
    assert {f"S{k}" for k in range(1, 13)} <= labels


def test_every_section_citation_points_into_method_md() -> None:
    labels = method_labels()
    unresolved: list[str] = []
    for path in tracked_files():
        if not path.name.endswith(CITING_SUFFIXES) or path.is_relative_to(REPO / "results"):
            continue
        text = text_of(path)
        if text is None:
            continue
        for number, line in enumerate(text.splitlines(), start=1):
            for match in CITATION.finditer(line):
                if match.group(0) not in labels:
                    unresolved.append(f"{path.relative_to(REPO)}:{number}: {match.group(0)}")
    assert unresolved == []


#: The terms each page defines where it first uses them: (term, words of its definition). The
#: README's depth moved to docs/ (issue 18): the CASI surrogate's symbols now appear in
#: docs/design.md, "Implementation choices".
DEFINED_WHERE_FIRST_USED = {
    "README.md": (
        ("#Itr", "50 when"),
        ("PlanTime", "wall time"),
        ("Omega", "Omega = (2/3)"),
        ("E_p^t", "around the human's position"),
        ("r_rb", "rank-biserial"),
    ),
    "docs/design.md": (
        ("C_CA", "normalised squared distance"),
        ("theta1", "theta1 = 0.01"),
    ),
}


@pytest.mark.parametrize("page", sorted(DEFINED_WHERE_FIRST_USED))
def test_pages_define_the_metrics_where_they_are_first_used(page: str) -> None:
    text = (REPO / page).read_text(encoding="utf-8")
    terms = dict(DEFINED_WHERE_FIRST_USED[page])
    if page == "README.md":  # any of the terms the README uses, it defines
        every = {t: d for pairs in DEFINED_WHERE_FIRST_USED.values() for t, d in pairs}
        terms |= {t: d for t, d in every.items() if t in text}
    for term, definition in terms.items():
        assert term in text and definition in text, f"{page}: {term} ({definition!r})"
        first = text.index(term)
        where = text.index(definition)
        # The definition stands in the same paragraph as the first use, or before it.
        assert where < first + 600, f"{page}: {term} used at {first}, defined at {where}"


def test_readme_is_short_and_starts_with_the_two_commands() -> None:
    """Issue 18: a README a newcomer reads in five minutes, the quickstart first."""
    lines = (REPO / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) < 220, len(lines)
    head = "\n".join(lines[:30])
    assert "make reproduce" in head and "make test" in head


def test_readme_names_no_commit_and_no_machine_load() -> None:
    """Provenance belongs to the reports (and docs/performance.md), not to the README."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert re.findall(r"`[0-9a-f]{7,40}`|\bcommit [0-9a-f]{7,40}\b", readme) == []
    assert not re.search(r"load average|\bload \d", readme, re.I)


def test_readme_table_ii_is_the_committed_report() -> None:
    """The README's Table II is the committed ``results/paper/report/table2.md``, row by row."""
    table = REPO / "results" / "paper" / "report" / "table2.md"
    if not table.is_file():
        pytest.skip("results/paper/report is not committed")
    committed = [line for line in table.read_text().splitlines() if line.startswith("|")]
    readme = (REPO / "README.md").read_text(encoding="utf-8").splitlines()
    start = readme.index(committed[0])
    assert readme[start : start + len(committed)] == committed


def test_readme_lists_the_docs_and_says_obstacles_constrain_only_the_human() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for doc in sorted((REPO / "docs").glob("*.md")):
        assert f"docs/{doc.name}" in readme
    assert "obstacle constrains only the human" in readme


def test_cluster_doc_never_tells_users_to_run_ray_stop() -> None:
    text = (REPO / "docs" / "cluster.md").read_text(encoding="utf-8")
    commands = [
        line.strip()
        for block in re.findall(r"```bash\n(.*?)```", text, re.S)
        for line in block.splitlines()
    ]
    assert not [c for c in commands if re.match(r"(\S*/)?ray stop\b", c)]
    bare = [c for c in commands if re.search(r"(^|[\s=(])(python|ray|pip)\s", c)]
    assert bare == [], "commands should run the project's .venv/bin/... as the README does"


def test_every_relative_link_of_the_readme_and_docs_exists() -> None:
    """Links into a run's folder (``results/<run>/...``) are checked once that run is committed:
    a doc may describe a run whose results are still being produced."""
    broken = []
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            path = (doc.parent / target).resolve()
            parts = path.relative_to(REPO).parts if path.is_relative_to(REPO) else ()
            if (
                len(parts) > 2
                and parts[0] == "results"
                and not (REPO / parts[0] / parts[1]).is_dir()
            ):
                continue
            if not path.exists():
                broken.append(f"{doc.relative_to(REPO)}: {target}")
    assert broken == []


def test_pyproject_license_is_the_spdx_string_its_build_backend_supports() -> None:
    """Issue 17: ``license = {text = ...}`` made every ``make venv`` print setuptools' 52-line
    deprecation notice; the SPDX string needs setuptools >= 77 in the build requirements."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert project["project"]["license"] == "MIT"
    (requirement,) = [r for r in project["build-system"]["requires"] if "setuptools" in r]
    minimum = re.fullmatch(r"setuptools>=(\d+)", requirement)
    assert minimum is not None and int(minimum.group(1)) >= 77, requirement


def test_make_help_counts_the_trials_of_each_experiment_it_names() -> None:
    """``make help`` said the noise-aware run was 540 trials on env1+env2 when it was 180 on env1
    (it is 540 again since the grid was widened)."""
    from pipeline.run import sweep_size

    help_text = (REPO / "Makefile").read_text()
    targets = (
        "noise-aware",
        "stress",
        "stress-pn",
        "stress-fast",
        "omega-curve",
        "omega-curve-stress",
        "baselines",
        "baselines-stress",
    )
    for target, experiment in ((t, t.replace("-", "_")) for t in targets):
        line = next(x for x in help_text.splitlines() if x.startswith(f"{target}:"))
        text = (REPO / "conf" / "experiment" / f"{experiment}.yaml").read_text()
        import yaml

        params = yaml.safe_load(text)["hydra"]["sweeper"]["params"]
        assert f"({sweep_size(params)} trials" in line, line
