"""The architecture's import rules (pyproject.toml, ``[tool.importlinter]``; docs/design.md).

``make lint`` runs ``lint-imports`` on the same contracts; this test checks them again inside
the suite and adds what a contract cannot say: no import cycle between any two modules of the
project, at any depth.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("records", "envs2d", "pipeline", "analysis", "hydra_plugins")
#: The project's own modules (``hydra_plugins`` is a namespace shared with installed plugins).
OURS = ("records", "envs2d", "pipeline", "analysis", "hydra_plugins.casi_")


def _cycles(graph: grimp.ImportGraph, prefixes: tuple[str, ...] = ("",)) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative), among the
    modules whose names start with one of ``prefixes``."""
    modules = sorted(m for m in graph.modules if m.startswith(prefixes))
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    counter = 0
    for root in modules:
        if root in index:
            continue
        work = [(root, iter(_imported(graph, root, prefixes)))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(_imported(graph, child, prefixes))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def _imported(graph: grimp.ImportGraph, module: str, prefixes: tuple[str, ...]) -> list[str]:
    return sorted(
        m for m in graph.find_modules_directly_imported_by(module) if m.startswith(prefixes)
    )


def _graph() -> grimp.ImportGraph:
    return grimp.build_graph(*PACKAGES, exclude_type_checking_imports=True, cache_dir=None)


def test_no_import_cycle_between_any_modules_of_the_project() -> None:
    graph = _graph()
    assert len([m for m in graph.modules if m.startswith(OURS)]) > 70
    cycles = _cycles(graph, OURS)
    assert cycles == [], f"import cycles: {cycles}"


def test_the_cycle_finder_finds_a_planted_cycle() -> None:
    graph = grimp.ImportGraph()
    for name in ("a", "a.x", "a.y", "a.z"):
        graph.add_module(name)
    graph.add_import(importer="a.x", imported="a.y")
    graph.add_import(importer="a.y", imported="a.x")
    graph.add_import(importer="a.z", imported="a.x")
    assert _cycles(graph) == [["a.x", "a.y"]]


def test_every_import_contract_is_kept() -> None:
    done = subprocess.run(
        [str(Path(sys.executable).with_name("lint-imports")), "--no-cache"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "0 broken" in done.stdout
