"""The tools that compose configs in their own process (``make nlp-cache``, ``make bench``)
refuse a bad override with the one line ``python -m pipeline.run`` gives, before any planner is
built (the override that once gave a 40-line Hydra traceback: an unquoted ``=`` in a list)."""

from __future__ import annotations

import pytest

from pipeline.settings.compose import overrides_error
from pipeline.tools import bench, nlp_cache

BAD = {
    "codegen.flags=[-O1,-ffp-contract=off]": "cannot parse the override",
    "codegen.flagz=[-O1]": "did you mean 'codegen.flags'?",
    "planner=nope": "no config",
    "robot.control_bound=-1": "control_bound",
}


@pytest.mark.parametrize("override", sorted(BAD))
def test_nlp_cache_refuses_a_bad_override_in_one_line(
    override: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert nlp_cache.main(["build", "--jobs", "1", override]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # nothing was built or listed
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("error: ") and BAD[override] in line, line


def test_bench_refuses_a_bad_override_before_any_trial(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--trials", "1", "codegen.flags=[-O1,-ffp-contract=off]"]) == 2
    captured = capsys.readouterr()
    assert "bench:" not in captured.out  # no trial started
    assert captured.err.startswith("error: command line: cannot parse the override")


def test_good_overrides_are_no_error() -> None:
    assert overrides_error(['codegen.flags=["-O1","-ffp-contract=off"]', "planner=ca"]) is None
