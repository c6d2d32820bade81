"""Settings of the whole test suite."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from analysis import labels
from analysis.figure_files import DRAWN, FIGURES_ENV, encoding

# The planner's NLP is interpreted in tests (conf/codegen/default.yaml reads this variable):
# compiling one NLP takes tens of seconds, and compiled and interpreted solves are
# bit-identical, which tests/pipeline/test_codegen.py checks on a library of its own. Sweep
# subprocesses inherit the variable.
os.environ["CASI_NLP_CODEGEN"] = "off"

# The analyses of the suite draw their figures and encode none (analysis.figure_files, as a
# check's rebuild does): every artist of every figure is still drawn from the data, so a figure
# that cannot be drawn fails its test, but saving each as PNG and PDF with a tight box drew it
# four times and was most of an analysis' time. The tests of the files themselves encode them
# (``encoded_figures``, analysis.figure_files.encoding): the full analysis' six figures and
# each figure of the extensions.
os.environ[FIGURES_ENV] = DRAWN


@pytest.fixture
def encoded_figures() -> Iterator[None]:
    """The test's figures are saved as real PNG and PDF files (analysis.figure_files.encoding)."""
    with encoding():
        yield


@pytest.fixture(autouse=True)
def _no_labels_between_tests() -> Iterator[None]:
    """The analysis learns labels from the records it reads (analysis.labels): a test's records
    must not label the next test's tables."""
    yield
    labels.forget()
