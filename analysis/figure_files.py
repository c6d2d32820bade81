"""How a figure reaches its files: encoded (PNG, PDF), or, in a check's rebuild, drawn only.

:mod:`analysis.check_report` compares no figure byte-wise (matplotlib's bytes vary between
versions and machines), so its rebuild of a report needs no figure file, only the proof that
every figure is still drawn from the records. Saving one figure as PNG and PDF with
``bbox_inches="tight"`` draws it four times (each format once to find the tight box, once to
render) and encodes it twice: about a third of a committed report's rebuild. A rebuild run
inside :func:`drawing_only` draws each figure once on its Agg canvas (every artist, every text
laid out) and leaves an empty file of each name, so that the check still compares the file
lists. ``--update`` rebuilds with real figures, since it copies them into the report.

The mode travels in the environment (:data:`FIGURES_ENV`), so the writers a check runs in
subprocesses (``--writer``) draw only as well. A module importing nothing heavy: the check
imports it before it knows whether matplotlib is needed.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

FIGURES_ENV = "CASI_FIGURES"
"""Environment variable of the mode; :data:`DRAWN` draws only, anything else writes files."""
DRAWN = "drawn"


def drawn_only() -> bool:
    """Whether figures are drawn only (inside :func:`drawing_only`, or the environment says so)."""
    return os.environ.get(FIGURES_ENV) == DRAWN


@contextlib.contextmanager
def drawing_only() -> Iterator[None]:
    """Draw figures only while the block runs, here and in the subprocesses it starts."""
    with _mode(DRAWN):
        yield


@contextlib.contextmanager
def encoding() -> Iterator[None]:
    """Save real figure files while the block runs, whatever the environment says (an update of
    a report copies its figures; the test suite draws only unless a test asks for files)."""
    with _mode(None):
        yield


@contextlib.contextmanager
def _mode(value: str | None) -> Iterator[None]:
    previous = os.environ.get(FIGURES_ENV)
    if value is None:
        os.environ.pop(FIGURES_ENV, None)
    else:
        os.environ[FIGURES_ENV] = value
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(FIGURES_ENV, None)
        else:
            os.environ[FIGURES_ENV] = previous


def write_figure(fig: Any, paths: Sequence[Path], **savefig: Any) -> list[Path]:
    """Save ``fig`` (a matplotlib Figure) to every path, or, drawn only, draw it once and leave
    each path empty. ``savefig`` is passed to ``Figure.savefig``; a PDF's creation date is left
    out, so that the same figure gives the same bytes on every rebuild. Does not close it."""
    if drawn_only():
        # On an Agg canvas of its own: a Figure made without pyplot has a canvas whose draw
        # does nothing.
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig).draw()
        for path in paths:
            path.write_bytes(b"")
        return list(paths)
    for path in paths:
        metadata = {"CreationDate": None} if path.suffix == ".pdf" else None
        fig.savefig(path, metadata=metadata, **savefig)
    return list(paths)
