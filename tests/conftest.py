"""Settings of the whole test suite."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from analysis import labels

# The planner's NLP is interpreted in tests (conf/codegen/default.yaml reads this variable):
# compiling one NLP takes tens of seconds, and compiled and interpreted solves are
# bit-identical, which tests/pipeline/test_codegen.py checks on a library of its own. Sweep
# subprocesses inherit the variable.
os.environ["CASI_NLP_CODEGEN"] = "off"


@pytest.fixture(autouse=True)
def _no_labels_between_tests() -> Iterator[None]:
    """The analysis learns labels from the records it reads (analysis.labels): a test's records
    must not label the next test's tables."""
    yield
    labels.forget()
