"""Draw environments with their MDP policy and simulated human rollouts (S1.2, S2).

Usage::

    python -m envs2d.render --all --out results/figures
    python -m envs2d.render --env env1 --human indep --out DIR
    python -m envs2d.render --env path/to/myenv.yaml --out DIR

``--env`` and ``--human`` take a config name (``env1``, as in ``env=env1`` elsewhere: the file
``CONF/env/env1.yaml``) or a path to a YAML file. One PNG per environment, one panel per
behaviour: the box, the obstacle, the policy's move in every cell, the goal, the parked robot
(S2.5) and a few noisy human rollouts, each ending in a marked point. The world's numbers and the
parked robot are read from ``CONF/world/default.yaml`` and ``CONF/robot/default.yaml``, the files
a trial's settings read.
"""

from __future__ import annotations

import argparse
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from envs2d.behaviour import HumanBehaviour
from envs2d.dataset import DatasetParams
from envs2d.environment import Environment
from envs2d.files import (
    CONF_DIR,
    YamlSyntaxError,
    load_behaviour_file,
    load_environment_file,
    load_robot_start,
    load_world_file,
)
from envs2d.grid import FloatArray, Grid
from envs2d.mdp import ACTIONS, Policy, solve_policy
from envs2d.validation import ConfigError
from envs2d.world import World, WorldParams

PAPER_ORDER = ("indep", "to_robot", "away_robot")
"""Behaviours in the paper's column order (S1.3, S10); any others follow by file name."""
ROBOT_COLOUR = "tab:red"
"""The parked robot's disc; no rollout uses this colour."""
ROLLOUT_COLOURS = ("tab:purple", "tab:orange", "tab:cyan", "tab:brown", "tab:pink", "tab:olive")
"""One colour per rollout of a panel (cycled)."""


@dataclass(frozen=True)
class RenderParams:
    """What the figure shows."""

    n_rollouts: int = 3
    """Human rollouts per behaviour."""
    n_steps: int = 20
    """Environment steps per rollout."""
    seed: int = 0
    """Entropy of the rollouts' ``SeedSequence``."""
    robot_position: tuple[float, float] = DatasetParams.robot_position
    """The parked robot (S2.5); the command reads it from ``CONF/robot/default.yaml``."""
    panel_size: float = 4.0
    """Width and height of one panel in inches."""
    dpi: int = 120
    """Resolution of the PNG."""


def simulate_rollout(
    environment: Environment,
    behaviour: HumanBehaviour,
    rng: np.random.Generator,
    policy: Policy,
    params: RenderParams,
    world_params: WorldParams,
) -> FloatArray:
    """Simulate one human rollout next to the parked robot; sub-step positions ``(M, 2)``."""
    world = World(environment, behaviour, rng, world_params, policy)
    world.reset(environment.human_start, (0.0, 0.0), params.robot_position, (0.0, 0.0))
    pieces = [world.step((0.0, 0.0)).human_position for _ in range(params.n_steps)]
    return np.concatenate([pieces[0][:1]] + [piece[1:] for piece in pieces])


def draw_environment(
    ax: Axes,
    environment: Environment,
    grid: Grid,
    policy: Policy,
    robot: tuple[float, float],
    collision_distance: float,
) -> None:
    """Draw the box, obstacle, policy arrows, start, goal and the robot on ``ax``.

    The robot is drawn as the disc in which the human's centre would collide with it (S8).
    """
    low, high = grid.box
    ax.add_patch(Rectangle((low, low), high - low, high - low, fill=False, lw=2, color="black"))
    box = environment.obstacle_box(grid)
    ax.add_patch(
        Rectangle((box.x0, box.y0), box.x1 - box.x0, box.y1 - box.y0, color="dimgray", zorder=1)
    )
    moves = np.array(ACTIONS, dtype=float)[policy.actions]
    x, y = np.meshgrid(grid.centres, grid.centres, indexing="ij")
    free = ~environment.obstacle_mask(grid)
    ax.quiver(
        x[free],
        y[free],
        moves[..., 0][free],
        moves[..., 1][free],
        angles="xy",
        scale_units="xy",
        scale=1.0 / (0.6 * grid.spacing),
        width=0.004,
        color="tab:blue",
        alpha=0.5,
        zorder=2,
    )
    goal = grid.centre_of(environment.human_goal_cell)
    ax.plot(*goal, "*", ms=16, color="gold", mec="black", zorder=5, label="human goal")
    ax.plot(
        *environment.human_start,
        "o",
        ms=7,
        color="tab:green",
        mec="black",
        zorder=5,
        label="human start",
    )
    ax.add_patch(
        Circle(
            robot, collision_distance, color=ROBOT_COLOUR, zorder=5, label="robot (collision disc)"
        )
    )
    ax.set_xlim(low - 0.02, high + 0.02)
    ax.set_ylim(low - 0.02, high + 0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def render_environment(
    environment: Environment,
    behaviours: Sequence[HumanBehaviour],
    out_dir: Path,
    params: RenderParams | None = None,
    world_params: WorldParams | None = None,
) -> Path:
    """Write ``<out_dir>/<env name>.png`` with one panel per behaviour; return its path."""
    params = params if params is not None else RenderParams()
    world_params = world_params if world_params is not None else WorldParams()
    grid = Grid(world_params.grid)
    policy = solve_policy(grid, environment, world_params.mdp)
    size = params.panel_size
    fig, axes = plt.subplots(1, len(behaviours), figsize=(size * len(behaviours), size + 0.8))
    axes_list = np.atleast_1d(axes)
    seeds = np.random.SeedSequence(params.seed).spawn(len(behaviours) * params.n_rollouts)
    for b, (ax, behaviour) in enumerate(zip(axes_list, behaviours, strict=True)):
        draw_environment(
            ax, environment, grid, policy, params.robot_position, world_params.contact_distance
        )
        for r in range(params.n_rollouts):
            rng = np.random.default_rng(seeds[b * params.n_rollouts + r])
            rollout = simulate_rollout(environment, behaviour, rng, policy, params, world_params)
            draw_rollout(ax, rollout, r)
        ax.set_title(f"{environment.name}: {behaviour.label} ({behaviour.name})")
    _legend_and_title(fig, axes_list[0], params, len(behaviours))
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{environment.name}.png"
    # The legend hangs below the panels: the saved area grows to hold it and the title, so
    # that neither is cropped however few panels there are (one panel is narrower than both).
    fig.savefig(path, dpi=params.dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def draw_rollout(ax: Axes, rollout: FloatArray, index: int) -> None:
    """Draw the ``index``-th rollout of a panel: its path and, on top, its end point."""
    colour = ROLLOUT_COLOURS[index % len(ROLLOUT_COLOURS)]
    ax.plot(
        rollout[:, 0],
        rollout[:, 1],
        lw=0.9,
        color=colour,
        alpha=0.85,
        zorder=3,
        label=f"rollout {index + 1}",
    )
    # End markers above everything else (paths, goal), white-edged to stand out.
    ax.plot(
        *rollout[-1],
        marker="X",
        ms=10,
        color=colour,
        mec="white",
        mew=1.2,
        ls="none",
        zorder=7,
        label="end of a rollout" if index == 0 else None,
    )


def _legend_and_title(fig: Figure, first_panel: Axes, params: RenderParams, n_panels: int) -> None:
    """One legend for all panels (the first panel's entries) and the figure's title, then the
    layout that leaves room for the title."""
    size = params.panel_size
    # One legend for all panels, below them, where it covers no data; as many columns as the
    # figure's width holds (about 1.9 inches per entry).
    handles, labels = first_panel.get_legend_handles_labels()
    columns = max(1, min(len(labels), int(size * n_panels / 1.9)))
    fig.legend(
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.01),
        ncols=columns,
        frameon=False,
    )
    title = (
        f"{params.n_rollouts} rollouts x {params.n_steps} s per behaviour next to the parked "
        "robot; arrows: MDP policy"
    )
    wrapped = textwrap.fill(title, width=max(30, int(size * n_panels * 11)))
    fig.suptitle(wrapped)
    # Room for the title's lines above the panels (0.25 inch a line, 0.15 inch of margin).
    lines = wrapped.count("\n") + 1
    fig.tight_layout(rect=(0, 0, 1, 1 - (0.25 * lines + 0.15) / fig.get_figheight()))


def config_file(conf: Path, group: str, name: str) -> Path:
    """The YAML file of a config name (``env1`` -> ``CONF/env/env1.yaml``) or a path as given.

    Parameters
    ----------
    conf
        The config directory.
    group
        ``env`` or ``human``.
    name
        A config name, as on the Hydra command line (``env=env1``), or a path to a YAML file.

    Returns
    -------
    Path
        An existing file.

    Raises
    ------
    FileNotFoundError
        Neither a config of that name nor a file; the message lists the available names.
    """
    for candidate in (conf / group / f"{name}.yaml", Path(name)):
        if candidate.is_file():
            return candidate
    available = ", ".join(sorted(p.stem for p in (conf / group).glob("*.yaml")))
    raise FileNotFoundError(
        f"--{group} {name}: no {conf / group / (name + '.yaml')} and no such file "
        f"(available: {available})"
    )


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--env",
        action="append",
        default=[],
        help="an environment: config name (env1, as env=env1 elsewhere) or YAML file",
    )
    parser.add_argument(
        "--human",
        action="append",
        default=[],
        help="a behaviour: config name (indep) or YAML file",
    )
    parser.add_argument("--all", action="store_true", help="every file under CONF/env")
    parser.add_argument("--conf", type=Path, default=CONF_DIR, help="config directory")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--rollouts", type=int, default=RenderParams.n_rollouts)
    parser.add_argument("--steps", type=int, default=RenderParams.n_steps)
    parser.add_argument("--seed", type=int, default=RenderParams.seed)
    args = parser.parse_args(argv)
    try:
        env_files = [config_file(args.conf, "env", name) for name in args.env]
        human_files = [config_file(args.conf, "human", name) for name in args.human]
    except FileNotFoundError as error:
        parser.error(str(error))
    if args.all:
        env_files += sorted((args.conf / "env").glob("*.yaml"))
    if not env_files:
        parser.error("give --env NAME (or FILE) or --all")
    human_files = human_files or sorted((args.conf / "human").glob("*.yaml"))
    try:
        behaviours = sorted(
            (load_behaviour_file(path) for path in human_files),
            key=lambda b: PAPER_ORDER.index(b.name) if b.name in PAPER_ORDER else len(PAPER_ORDER),
        )
        environments = [load_environment_file(env_file) for env_file in env_files]
        # The world and the parked robot of the trials: the same files the experiment reads.
        world_params = load_world_file(args.conf / "world" / "default.yaml")
        robot = load_robot_start(args.conf / "robot" / "default.yaml")
    except (ConfigError, YamlSyntaxError) as error:  # one line, not a traceback
        parser.exit(2, f"error: {error}\n")
    params = RenderParams(
        n_rollouts=args.rollouts, n_steps=args.steps, seed=args.seed, robot_position=robot
    )
    for environment in environments:
        written = render_environment(environment, behaviours, args.out, params, world_params)
        print(written)


if __name__ == "__main__":
    main()
