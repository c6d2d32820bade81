"""The sweeper's pre-flight in parallel processes: same answer, same order, same first error."""

from __future__ import annotations

import importlib
import os
import signal
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import pytest

#: Hydra's plugin discovery may import the sweeper module again during other tests; the
#: exceptions that cross the process pool must be the module's current ones.
SWEEPER = "hydra_plugins.casi_sweeper.sweeper"


def _sweeper() -> ModuleType:
    return importlib.import_module(SWEEPER)


N_GROUPS = 4 * _sweeper().PARALLEL_PREFLIGHT_GROUPS
N_JOBS = 3 * N_GROUPS


def _validate(jobs: Sequence[tuple[int, Sequence[str]]], total: int) -> list[Any]:
    """Each job's answer names the process that validated it; a job marked bad fails."""
    for number, job in jobs:
        if "bad" in job:
            raise _sweeper().SweepConfigError(f"invalid job {number} of {total} ({' '.join(job)})")
    return [(tuple(job), os.getpid()) for _, job in jobs]


def _groups(bad: Sequence[int] = ()) -> list[list[tuple[int, list[str]]]]:
    return [
        [
            (3 * g + t + 1, [f"group={g}", f"trial={t}", *(["bad"] if g in bad and t == 1 else [])])
            for t in range(3)
        ]
        for g in range(N_GROUPS)
    ]


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: the pre-flight stays serial")
def test_groups_are_validated_in_other_processes_in_order() -> None:
    out = _sweeper().validate_groups(_validate, _groups(), N_JOBS)
    assert [[job for job, _ in group] for group in out] == [
        [tuple(job) for _, job in group] for group in _groups()
    ]
    assert os.getpid() not in {pid for group in out for _, pid in group}


def _sigterm_action(jobs: Sequence[tuple[int, Sequence[str]]], total: int) -> list[Any]:
    """Each job's answer is the SIGTERM action of the process that validated it."""
    return [(tuple(job), signal.getsignal(signal.SIGTERM)) for _, job in jobs]


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: the pre-flight stays serial")
def test_pool_processes_end_on_sigterm_without_the_sweeps_handler() -> None:
    """The pool ends its processes with SIGTERM. Forked inside the sweep, they inherited its
    handler, and each ending printed a SweepInterrupted traceback (seen after a paper sweep's
    pre-flight); they must take SIGTERM's default action instead."""
    sweeper = _sweeper()
    with sweeper._signals_end_the_sweep():
        out = sweeper.validate_groups(_sigterm_action, _groups(), N_JOBS)
        assert signal.getsignal(signal.SIGTERM) is sweeper._interrupt  # the sweep's, here
    assert {action for group in out for _, action in group} == {signal.SIG_DFL}


def test_the_first_invalid_job_is_reported() -> None:
    sweeper = _sweeper()
    with pytest.raises(
        sweeper.SweepConfigError, match=r"invalid job 17 of 96 \(group=5 trial=1 bad\)"
    ):
        sweeper.validate_groups(_validate, _groups(bad=(5, 9)), N_JOBS)


def test_a_few_groups_are_validated_here() -> None:
    sweeper = _sweeper()
    out = sweeper.validate_groups(
        _validate, _groups()[: sweeper.PARALLEL_PREFLIGHT_GROUPS - 1], N_JOBS
    )
    assert {pid for group in out for _, pid in group} == {os.getpid()}
