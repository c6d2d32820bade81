"""The render command (smoke test)."""

from __future__ import annotations

from pathlib import Path

from envs2d.files import CONF_DIR
from envs2d.render import main


def test_render_writes_one_png_per_environment(tmp_path: Path) -> None:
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
