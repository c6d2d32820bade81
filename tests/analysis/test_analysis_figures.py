"""What the figures show (analysis.figures), checked on their matplotlib artists."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from analysis import figure_files, figures
from analysis.collect import gather
from analysis.figures import (
    choose_snapshot,
    ellipse_outline,
    fig4_snapshot,
    fig_impact_potential,
    fig_itr_distribution,
    label_positions,
    snapshot_extent,
)
from analysis.records import TrialKey
from tests.analysis import synthetic


def test_labels_of_nested_ellipses_with_close_centres_do_not_overlap() -> None:
    # Four growing ellipses whose centres almost coincide (as E_p^3 and E_p^4 often do).
    outlines = [
        ellipse_outline(np.array([0.4, 0.1 + 0.002 * t]), np.diag([0.01, 0.004]) * (1 + t) ** 2)
        for t in range(4)
    ]
    labels = label_positions(outlines)
    for a, b in itertools.combinations(labels, 2):
        assert np.linalg.norm(a - b) > 0.05
    for label, outline in zip(labels, outlines, strict=True):  # each on its own outline
        assert np.min(np.linalg.norm(outline - label, axis=1)) < 1e-12


def _default_fig4(sweep: synthetic.Sweep) -> tuple[Any, Any, Any, Figure]:
    """Fig. 4 of the snapshot the analysis chooses by default: CASI (0.6) and CA records, the
    snapshot and the figure."""
    collection = gather(sweep.root)
    snapshot = choose_snapshot(collection)
    assert snapshot is not None
    casi = collection.records[TrialKey(snapshot.env, snapshot.human, "casi_06", snapshot.trial)]
    ca = collection.records[TrialKey(snapshot.env, snapshot.human, "ca", snapshot.trial)]
    fig, _ = fig4_snapshot(casi, ca, snapshot)
    return casi, ca, snapshot, fig


def test_fig4_view_holds_every_ellipsoid(sweep: synthetic.Sweep) -> None:
    casi, ca, snapshot, fig = _default_fig4(sweep)
    low, high = snapshot_extent((casi, ca), (snapshot.step, snapshot.step))
    for ax, record in zip(fig.axes[:2], (casi, ca), strict=True):
        assert ax.get_xlim() == pytest.approx((low, high))
        assert ax.get_ylim() == pytest.approx((low, high))
        for ell in record.steps[snapshot.step].ellipsoids.position:
            outline = ellipse_outline(ell.centre, ell.shape)
            assert outline.min() >= low and outline.max() <= high
    assert fig._suptitle is not None
    title = fig._suptitle.get_text()
    assert title.count(f"step {snapshot.step}") == 1  # no "step 0 (step 0 (..." stutter
    assert "((" not in title


def test_fig4_draws_the_initial_gp_inputs_at_step_0(sweep: synthetic.Sweep) -> None:
    collection = gather(sweep.root)
    snapshot = choose_snapshot(collection, requested=("env1", "indep", 0, 0))
    assert snapshot is not None and snapshot.step == 0
    casi = collection.records[TrialKey("env1", "indep", "casi_06", 0)]
    ca = collection.records[TrialKey("env1", "indep", "ca", 0)]
    inputs = np.column_stack([np.linspace(0.25, 0.35, 45), np.linspace(0.0, 0.3, 45)])
    fig, notes = fig4_snapshot(casi, ca, snapshot, initial_inputs=inputs)
    drawn = [line for line in fig.axes[0].get_lines() if "initial dataset" in str(line.get_label())]
    assert len(drawn) == 1 and len(drawn[0].get_xdata()) == 45
    assert not [n for n in notes if "GP inputs" in n]
    _, notes = fig4_snapshot(casi, ca, snapshot)
    assert [n for n in notes if "GP inputs of the initial dataset not drawn" in n]


def test_itr_box_plot_marks_the_trials_that_hit_the_cap() -> None:
    rows = [
        {
            "env": "env1",
            "human": "indep",
            "planner": p,
            "status": "ok",
            "n_itr": n,
            "reached_goal": r,
        }
        for p, n, r in [
            ("ca", 50, False),
            ("ca", 50, True),  # reached the goal in exactly 50 steps: not a cap
            ("ca", 12, True),
            ("casi_06", 7, True),
        ]
    ]
    fig = fig_itr_distribution(pd.DataFrame(rows), ["casi_06", "ca"], [("env1", "indep")], "")
    ax = fig.axes[0]
    crosses = [
        line
        for line in ax.get_lines()
        if line.get_marker() == "x" and len(line.get_xdata()) and line.get_color() == "k"
    ]
    assert sum(len(line.get_ydata()) for line in crosses) == 1
    assert [float(y) for line in crosses for y in line.get_ydata()] == [50.0]
    assert any("1 trials at the cap" in t.get_text() for t in ax.get_legend().get_texts())


def test_impact_figure_draws_both_thresholds_and_the_largest() -> None:
    omegas = {"ca": np.array([0.05, 0.1, 0.204]), "casi_06": np.array([0.1, 0.12])}
    fig = fig_impact_potential(omegas, ["casi_06", "ca"], "")
    ax = fig.axes[0]
    vertical = sorted(
        round(float(line.get_xdata()[0]), 6)
        for line in ax.get_lines()
        if isinstance(line, Line2D) and len(set(line.get_xdata())) == 1
    )
    assert vertical == [0.204, 0.3, 0.6]
    assert ax.get_xlim()[1] > 0.6
    texts = [t.get_text() for t in ax.texts]
    assert any("largest 0.204" in t for t in texts)
    assert any("Omega_max = 0.3" in t for t in texts) and any("0.6" in t for t in texts)


def test_pdf_figures_are_byte_identical_on_a_rebuild(tmp_path: Path) -> None:
    omegas = {"ca": np.array([0.05, 0.1])}
    paths = [
        figures.save_figure(fig_impact_potential(omegas, ["ca"], ""), tmp_path / d, "f")
        for d in ("a", "b")
    ]
    for first, second in zip(*paths, strict=True):
        assert first.read_bytes() == second.read_bytes(), first.name
    assert b"CreationDate" not in paths[0][1].read_bytes()


def test_impact_figure_labels_sit_above_the_bars_and_no_line_crosses_them() -> None:
    """Issue 17: the "largest" label sat on the bars and the 0.3 line crossed its label."""
    omegas = {
        "ca": np.array([0.05, 0.1, 0.1, 0.1, 0.204]),
        "none": np.array([0.1, 0.25, 0.33, 0.469]),
    }
    fig = fig_impact_potential(omegas, ["none", "ca"], "")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    ax = fig.axes[0]
    lines = [
        (float(line.get_xdata()[0]), line)
        for line in ax.get_lines()
        if isinstance(line, Line2D) and len(set(line.get_xdata())) == 1
    ]
    tallest = max(patch.get_path().vertices[:, 1].max() for patch in ax.patches)
    bar_top = ax.transData.transform((0.0, tallest))[1]
    labels = [t for t in ax.texts if "Omega_max" in t.get_text() or "largest" in t.get_text()]
    assert len(labels) == 3
    for text in labels:
        box = text.get_window_extent(renderer)
        assert box.y0 > bar_top, text.get_text()
        for x, _ in lines:
            x_display = ax.transData.transform((x, 0.0))[0]
            assert not box.x0 < x_display < box.x1, (text.get_text(), x)


def test_fig4_explains_its_titles_and_its_squares(sweep: synthetic.Sweep) -> None:
    """Issue 17: "CA: plan stop" and the small coloured squares were not explained."""
    from analysis.figures import PLAN_STATUS_TEXT

    casi, ca, snapshot, fig = _default_fig4(sweep)
    for ax, record in zip(fig.axes[:2], (casi, ca), strict=True):
        status = record.steps[snapshot.step].plan_status
        assert ax.get_title().endswith(PLAN_STATUS_TEXT[status]), ax.get_title()
    assert set(PLAN_STATUS_TEXT) == {"feasible", "shifted", "stop"}
    assert all("S6.2" in PLAN_STATUS_TEXT[s] for s in ("shifted", "stop"))
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "centre of each $E_p^t$ (in its colour)" in legend
    assert fig._suptitle is not None and "predicted human-position ellipsoid" in (
        fig._suptitle.get_text()
    )


class _DrawFails(Exception):
    """Raised by an artist's draw: proves that a figure was drawn."""


def _figure_whose_draw_fails() -> Figure:
    fig = Figure()
    ax = fig.add_subplot()
    line = Line2D([0, 1], [0, 1])

    def draw(renderer: Any) -> None:
        raise _DrawFails

    line.draw = draw  # type: ignore[method-assign]
    ax.add_line(line)
    return fig


def test_a_figure_drawn_only_is_drawn_once_and_leaves_empty_files(tmp_path: Path) -> None:
    # analysis.figure_files: a check's rebuild draws every figure (an artist that fails to
    # draw still fails it) and encodes none; outside it the files are real PNG and PDF.
    with figure_files.encoding():  # the suite draws only (tests/conftest.py)
        with figure_files.drawing_only():
            assert figure_files.drawn_only()
            with pytest.raises(_DrawFails):
                figures.save_figure(_figure_whose_draw_fails(), tmp_path / "drawn", "broken")
            fig = Figure()
            fig.add_subplot().plot([0, 1], [1, 0])
            paths = figures.save_figure(fig, tmp_path / "drawn", "fine")
        assert [p.name for p in paths] == ["fine.png", "fine.pdf"]
        assert [p.stat().st_size for p in paths] == [0, 0]
        assert not figure_files.drawn_only()
        fig = Figure()
        fig.add_subplot().plot([0, 1], [1, 0])
        png, pdf = figures.save_figure(fig, tmp_path / "written", "fine")
    assert png.read_bytes().startswith(b"\x89PNG") and pdf.read_bytes().startswith(b"%PDF")


def test_drawing_only_and_encoding_restore_the_mode_they_found(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(figure_files.FIGURES_ENV, "written")
    with figure_files.drawing_only():
        assert figure_files.drawn_only()
    assert figure_files.drawn_only() is False
    assert figure_files.os.environ[figure_files.FIGURES_ENV] == "written"
    monkeypatch.setenv(figure_files.FIGURES_ENV, figure_files.DRAWN)
    with figure_files.encoding():
        assert not figure_files.drawn_only()
        assert figure_files.FIGURES_ENV not in figure_files.os.environ  # for subprocesses too
    assert figure_files.os.environ[figure_files.FIGURES_ENV] == figure_files.DRAWN
