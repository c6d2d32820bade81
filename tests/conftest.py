"""Settings of the whole test suite."""

from __future__ import annotations

import os

# The planner's NLP is interpreted in tests (conf/codegen/default.yaml reads this variable):
# compiling one NLP takes tens of seconds, and compiled and interpreted solves are
# bit-identical, which tests/pipeline/test_codegen.py checks on a library of its own. Sweep
# subprocesses inherit the variable.
os.environ["CASI_NLP_CODEGEN"] = "off"
