"""The render command: what it draws, where, and that nothing is cropped."""

from __future__ import annotations

import shutil
from pathlib import Path
from unittest.mock import patch

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from envs2d import render
from envs2d.files import CONF_DIR, load_behaviour_file, load_environment_file
from envs2d.render import config_file, main, render_environment
from envs2d.world import WorldParams


def _pixel(fig: Figure, ax: Axes, point: tuple[float, float]) -> tuple[float, float, float]:
    """The RGB colour (0..1) drawn at a data point of ``ax``, from the figure's own canvas."""
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]  # Agg canvas
    x, y = ax.transData.transform(point)
    row, column = image.shape[0] - 1 - round(y), round(x)
    r, g, b = image[row, column, :3] / 255.0
    return (r, g, b)


def _holds(image: np.ndarray, colour: str) -> bool:
    """Whether the RGB(A) image (0..1) has pixels of ``colour`` (to within antialiasing)."""
    return bool((np.abs(image[..., :3] - to_rgba(colour)[:3]) < 2 / 255).all(axis=-1).any())


def test_render_draws_each_panel_of_the_environment(tmp_path: Path) -> None:
    """env2 with two behaviours: one PNG of two panels, each with env2's obstacle (cells
    6..13 x 3..7: [0.175, 0.575] x [0.025, 0.275] m), its goal (cell (8, 12): (0.3, 0.5)) and
    the parked robot's collision disc (0.05 m at (0.4, 0)), where they lie."""
    import matplotlib.image

    shown: list[Figure] = []
    with patch.object(render.plt, "close", side_effect=shown.append):
        main(
            [
                "--env",
                str(CONF_DIR / "env" / "env2.yaml"),
                "--human",
                str(CONF_DIR / "human" / "indep.yaml"),
                "--human",
                str(CONF_DIR / "human" / "away_robot.yaml"),
                "--rollouts",
                "1",
                "--steps",
                "2",
                "--out",
                str(tmp_path),
            ]
        )
    image = tmp_path / "env2.png"
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = matplotlib.image.imread(image)
    assert all(_holds(saved, colour) for colour in ("dimgray", "gold", render.ROBOT_COLOUR))
    (fig,) = shown
    assert [ax.get_title() for ax in fig.axes] == [
        "env2: H-Indep-R (indep)",
        "env2: H-Away-R (away_robot)",
    ]
    for ax in fig.axes:
        (obstacle,) = [p for p in ax.patches if to_rgba(p.get_facecolor()) == to_rgba("dimgray")]
        assert isinstance(obstacle, Rectangle)
        np.testing.assert_allclose(obstacle.get_xy(), (0.175, 0.025), atol=1e-12)
        np.testing.assert_allclose((obstacle.get_width(), obstacle.get_height()), (0.4, 0.25))
        (robot,) = [p for p in ax.patches if isinstance(p, Circle)]
        assert robot.center == (0.4, 0.0) and robot.get_radius() == 0.05
        (goal,) = [line for line in ax.get_lines() if line.get_label() == "human goal"]
        np.testing.assert_allclose(np.ravel(goal.get_xydata()), (0.3, 0.5))
        colours = {
            "obstacle": (_pixel(fig, ax, (0.375, 0.15)), "dimgray"),
            "goal": (_pixel(fig, ax, (0.3, 0.5)), "gold"),
            "robot": (_pixel(fig, ax, (0.4, 0.0)), render.ROBOT_COLOUR),
            "outside the box": (_pixel(fig, ax, (-0.14, 0.3)), "white"),
        }
        for where, (drawn, colour) in colours.items():
            np.testing.assert_allclose(drawn, to_rgba(colour)[:3], atol=2 / 255, err_msg=where)
    assert len(fig.legends) == 1


def test_render_takes_config_names_like_the_rest_of_the_project(tmp_path: Path) -> None:
    main(
        [
            "--env",
            "env2",
            "--human",
            "indep",
            "--rollouts",
            "1",
            "--steps",
            "1",
            "--out",
            f"{tmp_path}",
        ]
    )
    assert (tmp_path / "env2.png").is_file()
    assert config_file(CONF_DIR, "env", "env2") == CONF_DIR / "env" / "env2.yaml"
    with pytest.raises(FileNotFoundError, match="available: env1, env2, env3, env4, env5"):
        config_file(CONF_DIR, "env", "myenv")


def test_rollouts_never_take_the_robots_colour_and_their_ends_are_on_top(tmp_path: Path) -> None:
    shown: list[Figure] = []
    with patch.object(render.plt, "close", side_effect=shown.append):
        render_environment(
            load_environment_file(CONF_DIR / "env" / "env1.yaml"),
            [load_behaviour_file(CONF_DIR / "human" / "indep.yaml")],
            tmp_path,
            render.RenderParams(n_rollouts=4, n_steps=2),
        )
    (fig,) = shown
    (ax,) = fig.axes
    robot = to_rgba(render.ROBOT_COLOUR)
    lines = [line for line in ax.get_lines() if str(line.get_label()).startswith("rollout")]
    ends = [line for line in ax.get_lines() if line.get_marker() == "X"]
    assert len(lines) == 4 and len(ends) == 4
    assert all(to_rgba(line.get_color()) != robot for line in lines + ends)
    assert len({line.get_color() for line in lines}) == 4
    top = max(a.get_zorder() for a in [*ax.patches, *ax.collections, *lines])
    assert all(end.get_zorder() > top for end in ends)
    # The legend sits below the panels (a figure legend), not over the data.
    assert ax.get_legend() is None and len(fig.legends) == 1


def test_a_single_panel_crops_neither_its_title_nor_its_legend(tmp_path: Path) -> None:
    """Issue 17: ``--env env2 --human indep`` (the README's example) cut both at the sides.

    Nothing is cropped iff no artist reaches the image's border: every border pixel is the
    white background.
    """
    import matplotlib.image

    main(["--env", "env2", "--human", "indep", "--out", str(tmp_path), "--steps", "3"])
    image = matplotlib.image.imread(tmp_path / "env2.png")[..., :3]
    border = [image[0], image[-1], image[:, 0], image[:, -1]]
    assert all((edge > 0.99).all() for edge in border)
    assert image.shape[1] < 2 * image.shape[0]  # one panel wide, not a title-wide strip


def test_a_yaml_syntax_error_in_a_rendered_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: broken\nlabel: B\nterms:\n  - {kind: tracking, weight: 1.0\n")
    with pytest.raises(SystemExit) as info:
        main(["--env", "env1", "--human", str(broken), "--out", str(tmp_path)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and ":5:1: YAML syntax error: " in err and "broken.yaml" in err


def test_the_command_draws_the_world_and_robot_of_its_config_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 18: an edit of ``CONF/world/default.yaml`` or of the robot's start reaches the
    figure (it ran on the dataclass defaults), and a bad value there is refused in one line."""
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    world, robot = conf / "world" / "default.yaml", conf / "robot" / "default.yaml"
    world.write_text(
        world.read_text().replace("contact_distance: 0.05 ", "contact_distance: 0.08 ")
    )
    robot.write_text(robot.read_text().replace("start: [0.4, 0.0] ", "start: [0.1, 0.2] "))
    drawn = []
    with patch.object(render, "render_environment", side_effect=lambda *a: drawn.append(a)):
        main(["--conf", str(conf), "--env", "env1", "--human", "indep", "--out", str(tmp_path)])
    ((_, _, _, params, world_params),) = drawn
    assert world_params == WorldParams(contact_distance=0.08)
    assert params.robot_position == (0.1, 0.2)
    world.write_text(world.read_text().replace("noise_sigma: 0.05 ", "noise_sigma: -1 "))
    with pytest.raises(SystemExit) as info:
        main(["--conf", str(conf), "--env", "env1", "--out", str(tmp_path)])
    assert info.value.code == 2
    assert capsys.readouterr().err.strip() == (
        f"error: {world}: world.noise_sigma: must be >= 0 (got -1.0)"
    )
