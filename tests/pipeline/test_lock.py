"""The results folder's lock (pipeline.campaign.lock): one holder, named; stale files taken over."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.campaign.lock import ResultsLocked, acquire, holding
from records import LOCK_FILE


def test_a_second_holder_is_refused_and_told_who_holds_it(tmp_path: Path) -> None:
    with holding(tmp_path / "results") as held:
        assert held.stale is None
        data = json.loads((tmp_path / "results" / LOCK_FILE).read_text())
        assert data["pid"] == os.getpid()
        with pytest.raises(ResultsLocked) as info:
            acquire(tmp_path / "results")
        assert f"(pid {os.getpid()} on " in str(info.value)
        assert "nothing was run" in str(info.value)
    assert not (tmp_path / "results" / LOCK_FILE).exists()
    with holding(tmp_path / "results") as again:  # released: free for the next run
        assert again.stale is None


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path: Path) -> None:
    """The kernel drops an flock with its holder; the file left behind only names it."""
    script = (
        "import os, sys\n"
        "from pathlib import Path\n"
        "from pipeline.campaign.lock import acquire\n"
        "acquire(Path(sys.argv[1]))\n"
        "os._exit(0)  # no release: as if killed\n"
    )
    subprocess.run([sys.executable, "-c", script, str(tmp_path)], check=True, timeout=60)
    left = json.loads((tmp_path / LOCK_FILE).read_text())
    with holding(tmp_path) as held:
        assert held.stale is not None and held.stale.pid == left["pid"] != os.getpid()
        assert json.loads((tmp_path / LOCK_FILE).read_text())["pid"] == os.getpid()
