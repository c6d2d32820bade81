"""See a trial: an animated GIF of every step and a static overview PNG, from its record.

Usage::

    python -m analysis.animate TRIAL_DIR [--out FILE.gif] [--steps FIRST:LAST]
    python -m analysis.animate RECORDS_DIR --trial ENV,HUMAN,PLANNER,TRIAL [--out FILE.gif]

``TRIAL_DIR`` holds a trial's ``record.json`` (and, if written, its ``trajectory.npz``);
``RECORDS_DIR`` is a sweep directory, raw or compact (docs/records.md), for example
``results/paper/records --trial env2,away_robot,ca,9``. Each frame is one planning step (S7.2):
the human's box and the obstacle (which constrains only the human, S1.2), both agents' paths so
far, the robot's executed plan ``pR^1..pR^4`` and the four predicted position ellipsoids
``E_p^1..E_p^4`` of that step, the collisions so far (S8), the step's plan status and the impact
potential Omega (S5) of the step. The paths are drawn at the 0.01-s sub-steps when the trial's
``trajectory.npz`` is there, else through the positions at the start of each step (a compact
record keeps only the sub-steps near a contact). The last frame is the end of the trial.
``--steps FIRST:LAST`` draws only the frames FIRST..LAST (the end of the trial is frame
``len(steps)``; either side may be left out, ``--steps 40:`` the last ten of a 50-step trial),
for a long trial whose moment of interest is short.

Writes ``FILE.gif`` and ``FILE.png``, the overview: the whole trial in one picture. Without
``--out`` both go beside the record (:func:`default_out`): into the trial directory of a raw
record, or into ``RECORDS_DIR/animations/`` for a compact one (ignored by git, so that looking
at a committed record leaves the working tree clean); never into the current directory.
Exit status 0 written; 2 unusable input (no record there, an unknown ``--trial``, a failed
trial).
"""

from __future__ import annotations

import argparse
import io
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from PIL import Image

import records
from analysis.collect import InputError, gather
from analysis.figures import ELLIPSOID_COLOURS, PLAN_COLOUR, draw_workspace, ellipse_outline
from analysis.records import RECORD_FILE, LoadedRecord, RecordError, TrialKey, load_record
from analysis.safety import safety_parameters
from analysis.tables import human_label, planner_label

EXIT_OK = 0
EXIT_INPUT = 2

FPS = 2
"""Frames (planning steps) per second of the GIF: one 1-s step every half second."""
GIF_DPI = 100
"""Resolution of the GIF frames: 600 x 700 px, where the legend's 8-point text is 11 px high
(at 72 dpi, 432 x 504 px, it was 8 px and illegible)."""
PNG_DPI = 110
FIGURE_SIZE = (6.0, 7.0)
ROBOT_COLOUR = PLAN_COLOUR
HUMAN_COLOUR = "k"
COLLISION_COLOUR = "#b2182b"
VIEW = (-0.2, 0.75)
"""Axis limits (m) of every frame: the human's box with a margin for ellipsoids and the robot."""


GIF_COLOURS = 128
"""Palette size of every GIF frame: the drawings use a few flat colours, so 128 lose nothing
visible and keep the files small."""


class PaletteGifWriter(PillowWriter):
    """matplotlib's Pillow writer, with every frame reduced to :data:`GIF_COLOURS` colours."""

    def setup(self, fig: Figure, outfile: str | Path, dpi: float | None = None) -> None:
        super().setup(fig, outfile, dpi=dpi)
        self._palette_frames: list[Image.Image] = []

    def grab_frame(self, **savefig_kwargs: object) -> None:
        buffer = io.BytesIO()
        self.fig.savefig(buffer, format="rgba", dpi=self.dpi)
        frame = Image.frombuffer("RGBA", self.frame_size, buffer.getvalue(), "raw", "RGBA", 0, 1)
        self._palette_frames.append(frame.convert("RGB").quantize(colors=GIF_COLOURS))

    def finish(self) -> None:
        frames = self._palette_frames
        frames[0].save(
            self.outfile,
            save_all=True,
            append_images=frames[1:],
            duration=int(1000 / self.fps),
            loop=0,
            optimize=True,
        )


@dataclass(frozen=True)
class TrialPaths:
    """Both agents' paths of a trial as drawn: ``robot``/``human`` (M, 2), ``step`` (M,).

    ``step[k]`` is the planning step the k-th point belongs to (its start has the step's own
    index; sub-steps of step i carry i); the last points belong to the end of the trial.
    """

    robot: np.ndarray
    human: np.ndarray
    step: np.ndarray
    substeps: bool
    """Whether the paths are the 0.01-s sub-steps of ``trajectory.npz``."""


def trial_paths(record: LoadedRecord, trajectory: records.Trajectory | None) -> TrialPaths:
    """The paths to draw: the sub-step trajectory if given, else the step-start positions.

    Parameters
    ----------
    record
        An ok record.
    trajectory
        Its ``trajectory.npz``, or None (compact records).

    Returns
    -------
    TrialPaths
    """
    n = len(record.steps)
    if trajectory is not None and trajectory.n_steps == n and n:
        per_step = trajectory.robot_position.shape[1]
        return TrialPaths(
            robot=trajectory.robot_position.reshape(-1, 2),
            human=trajectory.human_position.reshape(-1, 2),
            step=np.repeat(np.arange(n), per_step),
            substeps=True,
        )
    robot = [s.robot_position for s in record.steps]
    human = [s.human_position for s in record.steps]
    steps: list[int] = list(range(n))
    last = record.steps[-1] if n else None
    if last is not None and last.plan is not None:
        # The robot moves exactly as planned (S2.4): where the trial ended is the first point of
        # the last executed plan. The human's end is not in a compact record.
        robot.append(last.plan.robot_position[0])
        human.append(last.human_position)
        steps.append(n)
    return TrialPaths(
        robot=np.array(robot, dtype=float).reshape(-1, 2),
        human=np.array(human, dtype=float).reshape(-1, 2),
        step=np.array(steps, dtype=int),
        substeps=False,
    )


def collision_points(
    record: LoadedRecord, trajectory: records.Trajectory | None
) -> dict[int, np.ndarray]:
    """Step -> where to mark its collision: the robot at its closest sub-step to the human.

    From ``trajectory.npz`` when given, else from the near-contact sub-steps a compact record
    keeps (docs/records.md), else the robot's position at the start of the step.

    Parameters
    ----------
    record
        An ok record.
    trajectory
        Its trajectory, or None.

    Returns
    -------
    dict
        One (2,) point per step with a collision (S8).
    """
    out: dict[int, np.ndarray] = {}
    contacts = record.contacts
    for i, step in enumerate(record.steps):
        if step.collision is None:
            continue
        if trajectory is not None and i < trajectory.n_steps:
            gap = np.linalg.norm(
                trajectory.robot_position[i, 1:] - trajectory.human_position[i, 1:], axis=1
            )
            out[i] = trajectory.robot_position[i, 1 + int(np.argmin(gap))]
            continue
        if contacts is not None and np.any(contacts.step == i):
            mine = np.flatnonzero(contacts.step == i)
            gap = np.linalg.norm(
                contacts.robot_position[mine] - contacts.human_position[mine], axis=1
            )
            out[i] = contacts.robot_position[mine[int(np.argmin(gap))]]
            continue
        out[i] = step.robot_position
    return out


def step_impact_potential(record: LoadedRecord, i: int) -> float:
    """Omega (S5) of step ``i``: its collision's largest, else at the step's start velocities."""
    step = record.steps[i]
    if step.collision is not None:
        return step.collision.max_impact_potential
    relative = float(np.linalg.norm(step.robot_velocity - step.human_velocity))
    return float(safety_parameters(record.config).impact_potential(np.array(relative)))


def _draw_world(ax: Axes, record: LoadedRecord) -> None:
    draw_workspace(ax, record.config)
    ax.set_xlim(*VIEW)
    ax.set_ylim(*VIEW)


def _title(record: LoadedRecord) -> str:
    k = record.key
    return f"{k.env}, {human_label(k.human)}, {planner_label(k.planner)}, trial {k.trial}"


def _outcome(record: LoadedRecord) -> str:
    s = record.summary
    if s is None:
        return ""
    goal = f"goal reached, #Itr = {s.n_itr}" if s.reached_goal else "goal not reached (#Itr = 50)"
    return (
        f"{goal}; {s.n_collisions} collisions ({s.n_safe_collisions} safe, "
        f"{s.n_unsafe_collisions} unsafe); PlanTime {s.plan_time_mean:.3g} s"
    )


def draw_frame(
    ax: Axes,
    record: LoadedRecord,
    paths: TrialPaths,
    collisions: dict[int, np.ndarray],
    frame: int,
) -> None:
    """Draw frame ``frame`` (the step of that index, or the end of the trial) on a clear ``ax``.

    Parameters
    ----------
    ax
        The axes (cleared first).
    record
        An ok record.
    paths
        From :func:`trial_paths`.
    collisions
        From :func:`collision_points`.
    frame
        0 .. len(record.steps); the last is the end of the trial.
    """
    ax.clear()
    _draw_world(ax, record)
    n = len(record.steps)
    end = frame >= n
    # Paths up to the start of this step (the end of the trial: everything).
    shown = paths.step < frame if not end else np.ones_like(paths.step, dtype=bool)
    if not paths.substeps and not end:
        shown = paths.step <= frame
    ax.plot(*paths.robot[shown].T, "-", color=ROBOT_COLOUR, lw=1.2, label="robot path")
    ax.plot(*paths.human[shown].T, "-", color=HUMAN_COLOUR, lw=0.8, alpha=0.7, label="human path")
    if not end:
        s = record.steps[frame]
        for t, ell in enumerate(s.ellipsoids.position):
            colour = ELLIPSOID_COLOURS[min(t, len(ELLIPSOID_COLOURS) - 1)]
            outline = ellipse_outline(ell.centre, ell.shape)
            ax.plot(*outline.T, color=colour, lw=1.1, label=f"$E_p^{t + 1}$")
        if s.plan is not None:
            plan = np.vstack([s.robot_position, s.plan.robot_position])
            ax.plot(*plan.T, "--o", color=ROBOT_COLOUR, ms=3, lw=1.0, label="plan $p_R^1..p_R^4$")
        robot, human = s.robot_position, s.human_position
    else:
        robot, human = paths.robot[-1], paths.human[-1]
    past = [p for i, p in collisions.items() if i < frame or end]
    if past:
        ax.plot(
            *np.array(past).T,
            "X",
            color=COLLISION_COLOUR,
            ms=9,
            mec="white",
            zorder=6,
            label="collision",
        )
    ax.plot(*human, "o", color=HUMAN_COLOUR, ms=8, zorder=5, label="human $p_H$")
    ax.plot(*robot, "s", color=ROBOT_COLOUR, mec="k", ms=8, zorder=5, label="robot $p_R$")
    if end:
        status = f"end of the trial\n{_outcome(record)}"
    else:
        s = record.steps[frame]
        hit = ""
        if s.collision is not None:
            hit = f"; COLLISION ({'safe' if s.collision.safe else 'UNSAFE'})"
        status = (
            f"step {frame} of {n}: plan {s.plan_status} ({s.solver_status})\n"
            f"Omega {step_impact_potential(record, frame):.3f}{hit}"
        )
    ax.set_title(f"{_title(record)}\n{status}", fontsize=9, loc="left")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncols=3, fontsize=8, frameon=False)


def animation_figure() -> tuple[Figure, Axes]:
    """The figure every frame is drawn on (room below for the legend)."""
    fig, ax = plt.subplots(figsize=FIGURE_SIZE)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.88, bottom=0.25)
    return fig, ax


def write_gif(
    record: LoadedRecord,
    trajectory: records.Trajectory | None,
    path: Path,
    frames: range | None = None,
) -> int:
    """Write the animation; returns the number of frames.

    ``frames``: the frames to draw, of ``0..len(steps)`` (the last is the end of the trial);
    default all of them.
    """
    paths = trial_paths(record, trajectory)
    collisions = collision_points(record, trajectory)
    fig, ax = animation_figure()
    frames = range(len(record.steps) + 1) if frames is None else frames
    n_frames = len(frames)
    anim = FuncAnimation(
        fig,
        lambda frame: draw_frame(ax, record, paths, collisions, frame),
        frames=list(frames),
        repeat=False,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(path), writer=PaletteGifWriter(fps=FPS), dpi=GIF_DPI)
    plt.close(fig)
    return n_frames


def overview_figure(record: LoadedRecord, trajectory: records.Trajectory | None) -> Figure:
    """The whole trial in one picture: paths with step numbers, collisions, the outcome."""
    paths = trial_paths(record, trajectory)
    fig, ax = animation_figure()
    draw_frame(ax, record, paths, collision_points(record, trajectory), len(record.steps))
    every = max(len(record.steps) // 10, 1)
    for i, s in enumerate(record.steps):
        if i % every == 0:
            ax.annotate(
                str(i),
                (float(s.robot_position[0]), float(s.robot_position[1])),
                color=ROBOT_COLOUR,
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
            ax.annotate(
                str(i),
                (float(s.human_position[0]), float(s.human_position[1])),
                color=HUMAN_COLOUR,
                fontsize=7,
                xytext=(3, -9),
                textcoords="offset points",
            )
    ax.set_title(
        f"{_title(record)}\n{_outcome(record)}\nnumbers: step index at the start of the step",
        fontsize=8,
        loc="left",
    )
    return fig


def load_trial(
    directory: Path, trial: tuple[str, str, str, int] | None
) -> tuple[LoadedRecord, records.Trajectory | None]:
    """The record (and trajectory, if written) of a trial directory or of one trial of a sweep.

    Raises
    ------
    InputError
        No record there, no such trial, or a failed trial.
    """
    if trial is None:
        path = directory / RECORD_FILE
        if not path.is_file():
            raise InputError(
                f"{directory}: no {RECORD_FILE} (give a trial directory, or a sweep directory "
                "with --trial ENV,HUMAN,PLANNER,TRIAL)"
            )
        try:
            record = load_record(path)
        except RecordError as error:
            raise InputError(str(error)) from error
    else:
        # Reading a sweep (a compact one: every condition file) takes a while: say so.
        print(f"reading the records of {directory} ...", flush=True)
        collection = gather(directory)
        key = TrialKey(*trial)
        if key not in collection.records:
            raise InputError(f"{directory}: no record of {key}")
        record = collection.records[key]
    if not record.ok:
        raise InputError(f"{record.path}: the trial failed ({record.error}); nothing to draw")
    trajectory = None
    if record.contacts is None and record.trajectory_path.is_file():
        try:
            trajectory = records.read_trajectory(record.trajectory_path)
        except RecordError:
            trajectory = None
    return record, trajectory


ANIMATIONS = "animations"
"""Folder of a compact sweep directory that receives its animations (``.gitignore``)."""


def default_out(directory: Path, record: LoadedRecord) -> Path:
    """Where a trial's GIF goes without ``--out``: beside its record.

    Parameters
    ----------
    directory
        The directory given on the command line (a trial or a sweep directory).
    record
        The trial's record.

    Returns
    -------
    Path
        ``<trial dir>/<env>_<human>_<planner>_<kk>.gif`` for a raw record (one folder per
        trial); ``directory/animations/<same name>`` for a compact one (its records share a
        file per cell, so the sweep directory's own folder holds the animations).
    """
    k = record.key
    name = f"{k.env}_{k.human}_{k.planner}_{k.trial:02d}.gif"
    if record.stored_in is None:  # a raw record.json in a folder of its own
        return record.path.parent / name
    return directory / ANIMATIONS / name


def parse_trial(text: str) -> tuple[str, str, str, int]:
    """``ENV,HUMAN,PLANNER,TRIAL`` -> a key."""
    parts = text.split(",")
    if len(parts) != 4 or not parts[3].strip().isdigit():
        raise argparse.ArgumentTypeError(
            "expected ENV,HUMAN,PLANNER,TRIAL (e.g. env2,away_robot,ca,9)"
        )
    return (parts[0], parts[1], parts[2], int(parts[3]))


def parse_steps(text: str) -> tuple[int | None, int | None]:
    """``FIRST:LAST`` (either may be empty) -> (first, last)."""
    first, sep, last = text.partition(":")
    if not sep or not all(x.strip().isdigit() for x in (first, last) if x.strip()):
        raise argparse.ArgumentTypeError("expected FIRST:LAST, e.g. 10:20, 40: or :5")
    return (int(first) if first.strip() else None, int(last) if last.strip() else None)


def frame_range(steps: tuple[int | None, int | None] | None, n_steps: int) -> range:
    """The frames ``--steps`` asks for, of ``0..n_steps``.

    Raises
    ------
    InputError
        If the window is empty or leaves the trial.
    """
    if steps is None:
        return range(n_steps + 1)
    first = 0 if steps[0] is None else steps[0]
    last = n_steps if steps[1] is None else steps[1]
    if not 0 <= first <= last <= n_steps:
        raise InputError(
            f"--steps {first}:{last}: the trial has frames 0..{n_steps} (its end is {n_steps})"
        )
    return range(first, last + 1)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.animate", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("directory", type=Path, help="a trial directory, or a sweep directory")
    parser.add_argument(
        "--trial",
        type=parse_trial,
        default=None,
        metavar="ENV,HUMAN,PLANNER,TRIAL",
        help="the trial of a sweep directory",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the GIF to write (and FILE.png); default: beside the record (module docstring)",
    )
    parser.add_argument(
        "--steps",
        type=parse_steps,
        default=None,
        metavar="FIRST:LAST",
        help="draw only these frames (default: every step and the end)",
    )
    args = parser.parse_args(argv)
    try:
        record, trajectory = load_trial(args.directory, args.trial)
        frames = frame_range(args.steps, len(record.steps))
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INPUT
    out: Path = args.out or default_out(args.directory, record)
    out.parent.mkdir(parents=True, exist_ok=True)
    gif = out.with_suffix(".gif")
    png = out.with_suffix(".png")
    print(f"drawing {len(frames)} frames into {gif} ...", flush=True)
    n_frames = write_gif(record, trajectory, gif, frames)
    fig = overview_figure(record, trajectory)
    fig.savefig(png, dpi=PNG_DPI)
    plt.close(fig)
    drawn = "sub-steps of trajectory.npz" if trajectory is not None else "step starts"
    print(
        f"wrote {gif} ({n_frames} frames, {gif.stat().st_size / 1024:.0f} kB) and {png}; "
        f"paths through the {drawn}"
    )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
