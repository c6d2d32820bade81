"""How a float is written into a text artefact (CSV tables of reports, summaries): one definition.

numpy chooses its SIMD kernels (and OpenBLAS its BLAS kernels) by the CPU's features, so the
same records analysed on another x86-64 CPU can give floats that differ in their last one or two
bits (relative 1e-16 .. 1e-14). Written at full precision (17 significant digits, pandas'
default) those bits reach the committed files; written at :data:`FLOAT_DIGITS` significant
digits they almost never do. A value that lies within a few ulps of a rounding boundary at that
precision can still flip its last written digit, which is why the rebuild check
(``analysis.check_report``) compares numbers within a relative tolerance as well; the fixed
precision keeps the committed files' diffs readable (docs/records.md, "Committed reports").

A leaf module (standard library only), used by the analysis' writers and by the sweep benchmark's
comparison with a committed ``trials.csv``.
"""

from __future__ import annotations

import math

FLOAT_DIGITS = 12
"""Significant digits of every float written into a committed text table."""
FLOAT_FORMAT = f"%.{FLOAT_DIGITS}g"
"""The printf format of :data:`FLOAT_DIGITS` (pandas' ``to_csv(float_format=...)``)."""


def format_float(value: float) -> str:
    """A float as the committed tables write it (NaN as an empty field, as pandas writes it).

    Parameters
    ----------
    value
        The number.

    Returns
    -------
    str
        ``value`` at :data:`FLOAT_DIGITS` significant digits, or ``""`` for NaN.
    """
    if math.isnan(value):
        return ""
    return FLOAT_FORMAT % value
