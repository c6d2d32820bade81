"""Wilcoxon signed-rank tests of the planners, paired by (env, behaviour, trial) (S10, S11.7).

Every option of :func:`scipy.stats.wilcoxon` is passed explicitly and reported. The method is
decided here by :func:`choose_method`, a documented copy of scipy's ``method='auto'`` rule
(scipy 1.17, ``scipy/stats/_wilcoxon.py``), so the result table says which method computed each
p-value:

* n (all differences, zeros included) > 50 -> ``'asymptotic'`` (normal approximation with tie
  correction, no continuity correction);
* otherwise, no zero and no tied absolute difference -> ``'exact'`` (the exact null distribution);
* otherwise, n <= 13 -> ``'permutation'`` (all 2**n sign flips enumerated, which is exact even
  with ties; scipy's ``PermutationMethod`` with its default 9999 resamples >= 2**13);
* otherwise -> ``'asymptotic'``.

All differences zero: scipy's statistic is undefined; the test is not called and the result
records statistic NaN, p = 1 (no evidence of any difference) and the reason.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

ALTERNATIVE = "two-sided"
ZERO_METHOD = "wilcox"
CORRECTION = False
SENSITIVITY_ZERO_METHODS = ("pratt", "zsplit")

AUTO_MAX_N_EXACT = 50
"""scipy's 'auto' uses the exact/permutation branch only up to this many differences."""
AUTO_MAX_N_PERMUTATION = 13
"""2**13 < 9999 (scipy's default resamples), so the permutation test enumerates all flips."""

METRICS = ("n_itr", "n_safe_collisions", "n_unsafe_collisions", "plan_time_mean")
PAIR_COLUMNS = ["env", "human", "trial"]

NOTE_ALL_ZERO = "all differences are zero: test undefined, scipy not called; p set to 1"
NOTE_NO_PAIRS = "no matched pairs"

DIRECTION_LOWER = "lower"
DIRECTION_HIGHER = "higher"
DIRECTION_NONE = "no difference"


@dataclass(frozen=True)
class SignedRankResult:
    """Result of one signed-rank test of ``d = x - y`` (x: planner A, y: planner B).

    ``rank_biserial`` is the matched-pairs rank-biserial correlation (R+ - R-) / (R+ + R-)
    computed on the non-zero differences: -1 if A is lower in every pair, +1 if higher.
    ``direction`` ("lower", "higher", "no difference") says how A compares with B by its sign.
    ``min_attainable_p`` is the smallest p-value the exact test can give with ``n_nonzero``
    differences (:func:`min_attainable_p`): a comparison whose bound is above a level cannot be
    significant at that level, whatever the data.
    """

    n: int
    n_nonzero: int
    n_zero: int
    n_ties: int
    statistic: float
    p_value: float
    min_attainable_p: float
    r_plus: float
    r_minus: float
    rank_biserial: float
    median_difference: float
    mean_difference: float
    direction: str
    method: str
    alternative: str
    zero_method: str
    correction: bool
    note: str


def rank_sums(differences: np.ndarray) -> tuple[float, float]:
    """R+ and R- of the non-zero differences, ranked by absolute value (average ranks for ties).

    Parameters
    ----------
    differences
        1-D array of paired differences.

    Returns
    -------
    tuple of (float, float)
        Sum of the ranks of the positive and of the negative differences.
    """
    d = np.asarray(differences, dtype=float)
    d = d[d != 0]
    if d.size == 0:
        return (0.0, 0.0)
    ranks = stats.rankdata(np.abs(d), method="average")
    return (float(ranks[d > 0].sum()), float(ranks[d < 0].sum()))


def min_attainable_p(n_nonzero: int) -> float:
    """Smallest two-sided p-value of the exact signed-rank test with ``n_nonzero`` differences.

    The most extreme outcome is all differences of one sign: probability ``2^-n`` under the
    null, doubled for the two-sided test (S10). Ties and zeros can only raise it.

    Parameters
    ----------
    n_nonzero
        Number of non-zero paired differences (``zero_method='wilcox'`` drops the zeros).

    Returns
    -------
    float
        ``min(1, 2 / 2^n)``: 0.03125 for 6 differences, below 0.001 only from 11 on.
    """
    if n_nonzero < 1:
        return 1.0
    return float(min(1.0, 2.0 ** (1 - n_nonzero)))


def rank_biserial(differences: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation (Kerby 2014) on the non-zero differences.

    Parameters
    ----------
    differences
        1-D array of paired differences ``x - y``.

    Returns
    -------
    float
        (R+ - R-) / (R+ + R-) in [-1, 1]; NaN if every difference is zero.
    """
    r_plus, r_minus = rank_sums(differences)
    total = r_plus + r_minus
    return float("nan") if total == 0 else (r_plus - r_minus) / total


def choose_method(differences: np.ndarray) -> str:
    """The method scipy's ``method='auto'`` would use, decided before calling (module doc).

    Parameters
    ----------
    differences
        1-D array of paired differences (zeros included).

    Returns
    -------
    str
        ``'exact'``, ``'permutation'`` or ``'asymptotic'``.
    """
    d = np.asarray(differences, dtype=float)
    if d.size > AUTO_MAX_N_EXACT:
        return "asymptotic"
    nonzero = np.abs(d[d != 0])
    has_zero = bool(np.any(d == 0))
    has_ties = np.unique(nonzero).size < nonzero.size
    if not (has_zero or has_ties):
        return "exact"
    if d.size <= AUTO_MAX_N_PERMUTATION:
        return "permutation"
    return "asymptotic"


def _direction(rb: float) -> str:
    if not np.isfinite(rb) or rb == 0:
        return DIRECTION_NONE
    return DIRECTION_LOWER if rb < 0 else DIRECTION_HIGHER


def signed_rank_test(
    x: np.ndarray, y: np.ndarray, zero_method: str = ZERO_METHOD
) -> SignedRankResult:
    """Two-sided Wilcoxon signed-rank test of paired samples, every option explicit (S10).

    Parameters
    ----------
    x, y
        Paired samples of equal length (planner A and planner B on the same pair keys).
    zero_method
        ``'wilcox'`` (the main analysis), ``'pratt'`` or ``'zsplit'`` (sensitivity).

    Returns
    -------
    SignedRankResult
        Statistic (scipy's: min(R+, R-) for two-sided), p-value, rank sums, rank-biserial
        correlation, median and mean difference, direction, the options and the method used.
    """
    d = np.asarray(x, dtype=float) - np.asarray(y, dtype=float)
    if d.ndim != 1:
        raise ValueError(f"x and y must be 1-D of equal length, got difference shape {d.shape}")
    nonzero = d[d != 0]
    n_ties = int(nonzero.size - np.unique(np.abs(nonzero)).size)
    r_plus, r_minus = rank_sums(d)
    rb = rank_biserial(d)
    common: dict[str, Any] = {
        "n": int(d.size),
        "n_nonzero": int(nonzero.size),
        "n_zero": int(d.size - nonzero.size),
        "n_ties": n_ties,
        "min_attainable_p": min_attainable_p(int(nonzero.size)),
        "r_plus": r_plus,
        "r_minus": r_minus,
        "rank_biserial": rb,
        "median_difference": float(np.median(d)) if d.size else float("nan"),
        "mean_difference": float(np.mean(d)) if d.size else float("nan"),
        "direction": _direction(rb),
        "alternative": ALTERNATIVE,
        "zero_method": zero_method,
        "correction": CORRECTION,
    }
    if d.size == 0:
        return SignedRankResult(
            **common,
            statistic=float("nan"),
            p_value=float("nan"),
            method="none",
            note=NOTE_NO_PAIRS,
        )
    if nonzero.size == 0:
        return SignedRankResult(
            **common, statistic=float("nan"), p_value=1.0, method="none", note=NOTE_ALL_ZERO
        )
    method = choose_method(d)
    scipy_method: str | stats.PermutationMethod = (
        stats.PermutationMethod() if method == "permutation" else method
    )
    result = stats.wilcoxon(
        d,
        zero_method=zero_method,
        correction=CORRECTION,
        alternative=ALTERNATIVE,
        method=scipy_method,
    )
    return SignedRankResult(
        **common,
        statistic=float(result.statistic),
        p_value=float(result.pvalue),
        method=method,
        note="",
    )


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm step-down adjusted p-values (family-wise error control).

    Parameters
    ----------
    p_values
        The raw p-values of one family; NaN entries are left NaN and not counted in the family.

    Returns
    -------
    numpy.ndarray
        Adjusted p-values, same order as the input, capped at 1.
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    valid = np.flatnonzero(np.isfinite(p))
    m = valid.size
    order = valid[np.argsort(p[valid], kind="stable")]
    running = 0.0
    for rank, index in enumerate(order):
        running = max(running, (m - rank) * p[index])
        out[index] = min(running, 1.0)
    return out


@dataclass(frozen=True)
class MatchedPairs:
    """Values of one metric for two planners, inner-joined explicitly on the pair key (S11.7)."""

    keys: pd.DataFrame
    x: np.ndarray
    y: np.ndarray
    n_a: int
    n_b: int

    @property
    def n_matched(self) -> int:
        """Number of matched pairs."""
        return int(self.x.size)

    @property
    def n_dropped_a(self) -> int:
        """Trials of planner A with no partner (or a NaN metric)."""
        return self.n_a - self.n_matched

    @property
    def n_dropped_b(self) -> int:
        """Trials of planner B with no partner (or a NaN metric)."""
        return self.n_b - self.n_matched


def match_pairs(trials: pd.DataFrame, metric: str, planner_a: str, planner_b: str) -> MatchedPairs:
    """Pair the ok trials of two planners by (env, human, trial) with an inner join.

    Parameters
    ----------
    trials
        Trial table (one row per trial; only rows with status ok and a finite metric are used).
    metric
        Column to compare.
    planner_a, planner_b
        Planner names; differences are A - B.

    Returns
    -------
    MatchedPairs
        The pair keys, the two value arrays and the counts before matching.
    """
    usable = trials.loc[(trials["status"] == "ok") & np.isfinite(trials[metric].astype(float))]
    side_a = usable.loc[usable["planner"] == planner_a, [*PAIR_COLUMNS, metric]]
    side_b = usable.loc[usable["planner"] == planner_b, [*PAIR_COLUMNS, metric]]
    # The inner join of the two sides on the pair key, sorted by the key: what
    # ``side_a.merge(side_b, on=PAIR_COLUMNS, validate="one_to_one").sort_values(PAIR_COLUMNS)``
    # gives, by a dict of the keys (a pandas merge per call cost ~50 ms, 216 calls a report).
    keys_a, keys_b = _pair_keys(side_a), _pair_keys(side_b)
    where_b = {key: i for i, key in enumerate(keys_b)}
    if len(set(keys_a)) != len(keys_a) or len(where_b) != len(keys_b):
        raise pd.errors.MergeError(
            f"match_pairs: a (env, human, trial) key occurs twice for {planner_a} or {planner_b}"
        )
    matched = sorted((key, i, where_b[key]) for i, key in enumerate(keys_a) if key in where_b)
    index_a = np.array([i for _, i, _ in matched], dtype=int)
    index_b = np.array([j for _, _, j in matched], dtype=int)
    return MatchedPairs(
        keys=side_a[PAIR_COLUMNS].iloc[index_a].reset_index(drop=True),
        x=side_a[metric].to_numpy(dtype=float)[index_a],
        y=side_b[metric].to_numpy(dtype=float)[index_b],
        n_a=len(side_a),
        n_b=len(side_b),
    )


def _pair_keys(side: pd.DataFrame) -> list[tuple[Any, ...]]:
    """The (env, human, trial) key of every row of ``side``, in row order."""
    return list(zip(*(side[column].tolist() for column in PAIR_COLUMNS), strict=True))


def planner_pairs(planners: Sequence[str]) -> list[tuple[str, str]]:
    """All unordered planner pairs, in the given (table) order.

    Parameters
    ----------
    planners
        Planner names in display order.

    Returns
    -------
    list of tuple
        (A, B) pairs with A before B in ``planners``.
    """
    return list(combinations(planners, 2))


def _test_row(
    pairs: MatchedPairs, metric: str, a: str, b: str, zero_method: str
) -> dict[str, object]:
    result = signed_rank_test(pairs.x, pairs.y, zero_method=zero_method)
    row: dict[str, object] = {"metric": metric, "planner_a": a, "planner_b": b}
    row.update(asdict(result))
    row.update(
        n_matched=pairs.n_matched,
        n_dropped_a=pairs.n_dropped_a,
        n_dropped_b=pairs.n_dropped_b,
    )
    return row


def pooled_tests(
    trials: pd.DataFrame,
    planners: Sequence[str],
    metrics: Sequence[str] = METRICS,
    zero_method: str = ZERO_METHOD,
) -> pd.DataFrame:
    """Signed-rank tests pooled over all (env, behaviour, trial) pairs, per metric and pair.

    Parameters
    ----------
    trials
        Trial table.
    planners
        Planner names in display order.
    metrics
        Metric columns to test.
    zero_method
        Zero handling passed to scipy.

    Returns
    -------
    pandas.DataFrame
        One row per (metric, planner pair), with the :class:`SignedRankResult` fields and the
        matched / dropped counts.
    """
    rows = [
        _test_row(match_pairs(trials, metric, a, b), metric, a, b, zero_method)
        for metric in metrics
        for a, b in planner_pairs(planners)
    ]
    return pd.DataFrame(rows)


FAMILY_DESCRIPTION = (
    "Holm family = all per-condition tests of one metric (every (env, behaviour) condition x "
    "every planner pair)"
)


def per_condition_tests(
    trials: pd.DataFrame,
    planners: Sequence[str],
    conditions: Sequence[tuple[str, str]],
    metrics: Sequence[str] = METRICS,
) -> pd.DataFrame:
    """Signed-rank tests within each (env, behaviour) condition, Holm-corrected per metric.

    Parameters
    ----------
    trials
        Trial table.
    planners
        Planner names in display order.
    conditions
        (env, human) conditions in display order.
    metrics
        Metric columns to test.

    Returns
    -------
    pandas.DataFrame
        One row per (metric, condition, planner pair) with ``p_holm`` adjusted over the family
        described by :data:`FAMILY_DESCRIPTION` and the family size ``holm_family_size``.
    """
    rows = []
    for metric in metrics:
        for env, human in conditions:
            subset = trials.loc[(trials["env"] == env) & (trials["human"] == human)]
            for a, b in planner_pairs(planners):
                row = _test_row(match_pairs(subset, metric, a, b), metric, a, b, ZERO_METHOD)
                row.update(env=env, human=human)
                rows.append(row)
    frame = pd.DataFrame(rows)
    if frame.empty:
        return frame
    adjusted = np.full(len(frame), np.nan)
    family_size = np.zeros(len(frame), dtype=int)
    for _metric, index in frame.groupby("metric", sort=False).groups.items():
        positions = frame.index.get_indexer(index)
        p = frame["p_value"].to_numpy(dtype=float)[positions]
        adjusted[positions] = holm(p)
        family_size[positions] = int(np.isfinite(p).sum())
    return frame.assign(p_holm=adjusted, holm_family_size=family_size)
