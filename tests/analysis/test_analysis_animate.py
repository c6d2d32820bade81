"""See a trial (analysis.animate): from a trial directory or a sweep, raw or compact."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

import records
from analysis import animate
from analysis.compact import compact_directory
from analysis.records import load_record
from tests.analysis import synthetic

#: A synthetic trial with a planted collision at step 3 (synthetic.planted).
KEY = ("env1", "indep", "ca", 1)


def _frames(path: Path) -> int:
    with Image.open(path) as image:
        return int(image.n_frames)


def test_a_trial_directory_gives_a_gif_of_every_step_and_an_overview(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    directory = synthetic.trial_dir(sweep.root, KEY)
    out = tmp_path / "trial.gif"
    assert animate.main([str(directory), "--out", str(out)]) == animate.EXIT_OK
    record = load_record(directory / "record.json")
    assert _frames(out) == len(record.steps) + 1  # every step, then the end of the trial
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sub-steps of trajectory.npz" in capsys.readouterr().out


def test_compact_records_with_trial_key(sweep: synthetic.Sweep, tmp_path: Path) -> None:
    compact = tmp_path / "compact"
    compact_directory(sweep.root, compact)
    out = tmp_path / "c.gif"
    trial = ",".join(str(part) for part in KEY)
    # A window of the trial (the whole one is drawn from the raw record above): --steps 2:4.
    assert animate.main([str(compact), "--trial", trial, "--out", str(out), "--steps", "2:4"]) == 0
    record, trajectory = animate.load_trial(compact, KEY)
    assert trajectory is None and record.contacts is not None
    assert _frames(out) == 3


@pytest.mark.parametrize(
    ("steps", "expected"), [("2:4", range(2, 5)), (":1", range(2)), ("5:", None), (":", None)]
)
def test_steps_choose_a_window_of_the_frames(steps: str, expected: range | None) -> None:
    first, last = animate.parse_steps(steps)
    window = animate.frame_range((first, last), 20)
    assert window == (expected if expected is not None else range(first or 0, 21))


@pytest.mark.parametrize("steps", ["3", "a:b", "1:2:3"])
def test_a_malformed_window_is_refused(steps: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        animate.parse_steps(steps)


def test_a_window_outside_the_trial_is_a_one_line_error(
    sweep: synthetic.Sweep, capsys: pytest.CaptureFixture[str]
) -> None:
    directory = synthetic.trial_dir(sweep.root, KEY)
    n = len(load_record(directory / "record.json").steps)
    assert animate.main([str(directory), "--steps", f"{n - 1}:{n + 1}"]) == animate.EXIT_INPUT
    assert f"the trial has frames 0..{n}" in capsys.readouterr().err
    assert not list(directory.glob("*.gif"))  # nothing drawn


def test_frames_show_plan_ellipsoids_collisions_status_and_omega(sweep: synthetic.Sweep) -> None:
    directory = synthetic.trial_dir(sweep.root, KEY)
    record = load_record(directory / "record.json")
    trajectory = records.read_trajectory(directory / "trajectory.npz")
    paths = animate.trial_paths(record, trajectory)
    collisions = animate.collision_points(record, trajectory)
    planted = sorted(synthetic.planted(KEY))
    assert sorted(collisions) == planted
    fig, ax = animate.animation_figure()
    step = planted[0]
    animate.draw_frame(ax, record, paths, collisions, step)
    labels = [str(line.get_label()) for line in ax.get_lines()]
    assert [lab for lab in labels if lab.startswith("$E_p^")] == [f"$E_p^{t}$" for t in range(1, 5)]
    assert "plan $p_R^1..p_R^4$" in labels
    assert "collision" not in labels  # not yet: it happens during this step
    title = ax.get_title(loc="left")
    assert f"step {step} of {len(record.steps)}" in title and "COLLISION (safe)" in title
    omega = record.steps[step].collision.max_impact_potential  # type: ignore[union-attr]
    assert f"Omega {omega:.3f}" in title
    animate.draw_frame(ax, record, paths, collisions, step + 1)
    (marks,) = [line for line in ax.get_lines() if line.get_label() == "collision"]
    assert len(marks.get_xdata()) == 1
    # The mark is where the robot came closest to the human during that step.
    gap = np.linalg.norm(
        trajectory.robot_position[step, 1:] - trajectory.human_position[step, 1:], axis=1
    )
    expected = trajectory.robot_position[step, 1 + int(np.argmin(gap))]
    assert np.allclose([marks.get_xdata()[0], marks.get_ydata()[0]], expected)
    plt.close(fig)


def test_bad_input_is_one_line_and_exit_2(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert animate.main([str(tmp_path), "--out", str(tmp_path / "x.gif")]) == 2
    assert animate.main([str(sweep.root), "--trial", "env9,indep,ca,0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: ") for line in err)
    assert "env9/indep/ca/trial_00" in err[1]
    with pytest.raises(SystemExit):
        animate.main([str(sweep.root), "--trial", "env1,indep,ca"])


def test_without_out_the_gif_goes_beside_the_record_never_into_the_cwd(
    sweep: synthetic.Sweep, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    directory = synthetic.trial_dir(sweep.root, KEY)
    assert animate.main([str(directory), "--steps", "0:1"]) == animate.EXIT_OK
    name = "env1_indep_ca_01"
    assert (directory / f"{name}.gif").is_file() and (directory / f"{name}.png").is_file()
    compact = tmp_path / "compact"
    compact_directory(sweep.root, compact)
    trial = ",".join(str(part) for part in KEY)
    assert animate.main([str(compact), "--trial", trial, "--steps", "0:1"]) == animate.EXIT_OK
    assert sorted(p.name for p in (compact / animate.ANIMATIONS).iterdir()) == [
        f"{name}.gif",
        f"{name}.png",
    ]
    assert list(cwd.iterdir()) == []


def test_frames_are_large_enough_to_read_and_a_sweep_says_what_it_does(
    sweep: synthetic.Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 17: 432 x 504 px frames had an illegible legend; reading a compact sweep was
    silent for its whole load."""
    compact = tmp_path / "compact"
    compact_directory(sweep.root, compact)
    capsys.readouterr()
    out = tmp_path / "c.gif"
    trial = ",".join(map(str, KEY))
    assert animate.main([str(compact), "--trial", trial, "--out", str(out), "--steps", ":2"]) == 0
    with Image.open(out) as image:
        width, height = image.size
    # The legend's 8-point text must be at least 11 px high: 8 / 72 inch x dpi.
    assert 8 / 72 * animate.GIF_DPI >= 11
    assert (width, height) == (
        round(animate.FIGURE_SIZE[0] * animate.GIF_DPI),
        round(animate.FIGURE_SIZE[1] * animate.GIF_DPI),
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"reading the records of {compact} ..."
    assert lines[1] == f"drawing 3 frames into {out} ..."
    assert lines[2].startswith(f"wrote {out}")
