"""Oracle tests of the signed-rank wrapper (analysis.stats) and of the pair matching."""

from __future__ import annotations

from itertools import product

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.stats import (
    NOTE_ALL_ZERO,
    choose_method,
    holm,
    match_pairs,
    min_attainable_p,
    per_condition_tests,
    pooled_tests,
    rank_biserial,
    signed_rank_test,
)

# Darwin's Zea mays data (Fisher 1935): cross- minus self-fertilised heights, eighths of an inch.
DARWIN = np.array([6, 8, 14, 16, 23, 24, 28, 29, 41, -48, 49, 56, 60, -67, 75], dtype=float)


def exact_two_sided_p(d: np.ndarray) -> float:
    """Independent exact p-value: enumerate all 2**n sign assignments of the ranks."""
    nonzero = d[d != 0]
    ranks = stats.rankdata(np.abs(nonzero))
    observed = ranks[nonzero > 0].sum()
    totals = np.array(
        [
            sum(r for r, s in zip(ranks, signs, strict=True) if s)
            for signs in product((0, 1), repeat=ranks.size)
        ]
    )
    low = np.mean(totals <= observed)
    high = np.mean(totals >= observed)
    return float(min(1.0, 2 * min(low, high)))


def test_hand_computed_example() -> None:
    # ranks 1..5, R+ = 1+2+4+5 = 12, R- = 3; P(W+ <= 3) = 5/32 ({}, {1}, {2}, {3}, {1,2}).
    res = signed_rank_test(np.array([1.0, 2, -3, 4, 5]), np.zeros(5))
    assert res.method == "exact"
    assert res.statistic == 3.0
    assert (res.r_plus, res.r_minus) == (12.0, 3.0)
    assert res.p_value == pytest.approx(10 / 32)
    assert res.rank_biserial == pytest.approx(0.6)
    assert res.direction == "higher"
    assert res.median_difference == 2.0


def test_textbook_darwin() -> None:
    res = signed_rank_test(DARWIN, np.zeros_like(DARWIN))
    assert res.method == "exact"
    assert res.statistic == 24.0
    assert res.p_value == pytest.approx(0.041259765625, abs=1e-12)  # = 2 * 676 / 2**15
    assert res.p_value == pytest.approx(exact_two_sided_p(DARWIN))


@pytest.mark.parametrize("n", range(1, 11))
def test_exact_matches_enumeration(n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(5):
        d = rng.permutation(np.arange(1, n + 1)) * rng.choice([-1.0, 1.0], size=n) + rng.uniform(
            0, 0.1, n
        )
        res = signed_rank_test(d, np.zeros(n))
        assert res.method == "exact"
        assert res.p_value == pytest.approx(exact_two_sided_p(d), rel=1e-12)


def test_permutation_branch_with_ties_matches_enumeration() -> None:
    d = np.array([1.0, 1.0, -2.0, 3.0, 3.0, 3.0, 4.0, 0.0])
    res = signed_rank_test(d, np.zeros_like(d))
    assert res.method == "permutation"
    assert res.n_zero == 1
    assert res.p_value == pytest.approx(exact_two_sided_p(d), rel=1e-9)


def test_asymptotic_with_ties_by_hand() -> None:
    rng = np.random.default_rng(3)
    d = rng.integers(-3, 6, size=80).astype(float)
    res = signed_rank_test(d, np.zeros_like(d))
    assert res.method == "asymptotic"
    nz = d[d != 0]
    n = nz.size
    ranks = stats.rankdata(np.abs(nz))
    _, counts = np.unique(np.abs(nz), return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24 - np.sum(counts**3 - counts) / 48
    z = (ranks[nz > 0].sum() - n * (n + 1) / 4) / np.sqrt(var)
    assert res.p_value == pytest.approx(2 * stats.norm.sf(abs(z)), rel=1e-10)
    assert res.n == 80
    assert res.n_nonzero == n


def test_method_rule_reproduces_scipy_auto() -> None:
    rng = np.random.default_rng(11)
    for n in (5, 12, 13, 14, 30, 50, 51, 120):
        for kind in ("continuous", "ties", "zeros"):
            if kind == "continuous":
                d = rng.normal(0.3, 1, n)
            else:
                d = rng.integers(-2, 4, n).astype(float)
                if kind == "ties":
                    d[d == 0] = 1.0
            ours = signed_rank_test(d, np.zeros(n))
            auto = stats.wilcoxon(
                d, zero_method="wilcox", correction=False, alternative="two-sided", method="auto"
            )
            assert ours.p_value == pytest.approx(float(auto.pvalue), rel=1e-9), (
                n,
                kind,
                choose_method(d),
            )
            assert ours.statistic == pytest.approx(float(auto.statistic))


def test_all_zero_differences_do_not_crash() -> None:
    res = signed_rank_test(np.ones(30), np.ones(30))
    assert res.p_value == 1.0
    assert np.isnan(res.statistic)
    assert res.note == NOTE_ALL_ZERO
    assert res.direction == "no difference"
    for zero_method in ("pratt", "zsplit"):
        assert signed_rank_test(np.ones(4), np.ones(4), zero_method=zero_method).p_value == 1.0
    empty = signed_rank_test(np.array([]), np.array([]))
    assert np.isnan(empty.p_value)


def test_rank_biserial_signs() -> None:
    assert rank_biserial(np.array([-1.0, -2.0, -3.0])) == -1.0
    assert rank_biserial(np.array([-1.0, 2.0, 0.0])) == pytest.approx((2 - 1) / 3)
    assert np.isnan(rank_biserial(np.zeros(3)))


def test_holm_known_values() -> None:
    # m = 4: sorted p 0.01, 0.02, 0.03, 0.5 -> 0.04, 0.06, 0.06, 0.5 (monotone), NaN kept.
    adjusted = holm([0.03, 0.01, np.nan, 0.5, 0.02])
    np.testing.assert_allclose(adjusted, [0.06, 0.04, np.nan, 0.5, 0.06])
    assert holm([0.9, 0.8]).tolist() == [1.0, 1.0]


def _trials(rows: list[tuple[str, str, str, int, float]]) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=["env", "human", "planner", "trial", "n_itr"])
    return frame.assign(status="ok")


def test_match_pairs_is_an_explicit_join() -> None:
    rows = [("e", "h", "A", k, float(k)) for k in range(5)]
    rows += [("e", "h", "B", k, 10.0 * k) for k in (4, 3, 2, 1, 9)]  # shuffled, trial 0 missing
    frame = _trials(rows).sample(frac=1.0, random_state=0)
    pairs = match_pairs(frame, "n_itr", "A", "B")
    assert pairs.keys["trial"].tolist() == [1, 2, 3, 4]
    np.testing.assert_array_equal(pairs.x, [1, 2, 3, 4])
    np.testing.assert_array_equal(pairs.y, [10, 20, 30, 40])
    assert (pairs.n_matched, pairs.n_dropped_a, pairs.n_dropped_b) == (4, 1, 1)


def test_pooled_and_per_condition_tables() -> None:
    rows = []
    for env, human, trial in product(("e1", "e2"), ("h1", "h2"), range(8)):
        rows.append((env, human, "A", trial, 10.0 + trial))
        rows.append((env, human, "B", trial, 12.0 + trial + 0.01 * trial))
    frame = _trials(rows)
    pooled = pooled_tests(frame, ["A", "B"], metrics=["n_itr"])
    assert pooled.loc[0, "n_matched"] == 32
    assert pooled.loc[0, "direction"] == "lower"
    assert pooled.loc[0, "zero_method"] == "wilcox"
    assert not pooled.loc[0, "correction"]
    per = per_condition_tests(
        frame, ["A", "B"], [("e1", "h1"), ("e1", "h2"), ("e2", "h1"), ("e2", "h2")], ["n_itr"]
    )
    assert len(per) == 4
    assert (per["holm_family_size"] == 4).all()
    assert (per["p_holm"] >= per["p_value"]).all()


@pytest.mark.parametrize("n", range(1, 13))
def test_min_attainable_p_is_what_the_exact_test_gives_when_all_signs_agree(n: int) -> None:
    d = np.arange(1.0, n + 1)  # all positive, no ties: the most extreme outcome
    res = signed_rank_test(d, np.zeros(n))
    assert res.min_attainable_p == min_attainable_p(n) == pytest.approx(min(1.0, 2.0 / 2**n))
    assert res.p_value == pytest.approx(res.min_attainable_p, rel=1e-12)
    # No other outcome of the same size goes below it (enumeration oracle).
    rng = np.random.default_rng(n)
    for _ in range(5):
        signs = rng.choice([-1.0, 1.0], size=n)
        assert exact_two_sided_p(d * signs) >= res.min_attainable_p - 1e-15


def test_min_attainable_p_of_small_sweeps() -> None:
    assert min_attainable_p(6) == pytest.approx(0.03125)  # the smoke sweep's 6 pairs
    assert min_attainable_p(10) > 0.001 > min_attainable_p(11)
    assert min_attainable_p(0) == 1.0
    # Zeros are dropped (zero_method='wilcox'): the bound follows the non-zero count.
    res = signed_rank_test(np.array([0.0, 0.0, 1.0, 2.0, 3.0]), np.zeros(5))
    assert res.n_nonzero == 3 and res.min_attainable_p == pytest.approx(0.25)


def test_match_pairs_equals_the_sorted_one_to_one_merge() -> None:
    rng = np.random.default_rng(3)
    rows = [
        (env, human, planner, trial, float(rng.integers(0, 5)))
        for env, human, planner, trial in product(("e2", "e1"), ("h", "g"), "ABC", range(12))
        if rng.random() < 0.8  # some trials missing on either side
    ]
    frame = _trials(rows).sample(frac=1.0, random_state=1)
    frame.loc[frame.index[::7], "n_itr"] = np.nan  # unusable metric
    frame.loc[frame.index[::11], "status"] = "failed"
    for a, b in (("A", "B"), ("C", "A"), ("B", "C")):
        pairs = match_pairs(frame, "n_itr", a, b)
        usable = frame.loc[(frame["status"] == "ok") & np.isfinite(frame["n_itr"])]
        side = {
            p: usable.loc[usable["planner"] == p, ["env", "human", "trial", "n_itr"]]
            for p in (a, b)
        }
        merged = (
            side[a]
            .merge(side[b], on=["env", "human", "trial"], suffixes=("_a", "_b"))
            .sort_values(["env", "human", "trial"], kind="stable")
        )
        pd.testing.assert_frame_equal(
            pairs.keys, merged[["env", "human", "trial"]].reset_index(drop=True)
        )
        np.testing.assert_array_equal(pairs.x, merged["n_itr_a"].to_numpy())
        np.testing.assert_array_equal(pairs.y, merged["n_itr_b"].to_numpy())
        assert (pairs.n_a, pairs.n_b) == (len(side[a]), len(side[b]))
        assert 0 < pairs.n_matched < min(pairs.n_a, pairs.n_b)


def test_match_pairs_refuses_a_repeated_key() -> None:
    frame = _trials([("e", "h", "A", 0, 1.0), ("e", "h", "A", 0, 2.0), ("e", "h", "B", 0, 3.0)])
    with pytest.raises(pd.errors.MergeError, match="occurs twice"):
        match_pairs(frame, "n_itr", "A", "B")
