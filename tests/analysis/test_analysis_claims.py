"""Claims logic: p-value and direction (analysis.claims)."""

from __future__ import annotations

import pandas as pd

from analysis.claims import (
    NOT_SUPPORTED,
    NOT_TESTABLE,
    SUPPORTED,
    ClaimCheck,
    evaluate_claims,
    is_undecidable,
)
from analysis.stats import min_attainable_p

PLANNERS = ["casi_06", "casi_03", "ca"]


def _pooled(
    overrides: dict[tuple[str, str, str], tuple[float, float]],
    n_nonzero: int = 450,
    n_matched: int = 450,
) -> pd.DataFrame:
    """Pooled rows: (metric, a, b) -> (p, rank_biserial); default is the paper's result."""
    default = {
        ("n_itr", "casi_06", "casi_03"): (1e-5, -0.5),
        ("n_itr", "casi_06", "ca"): (1e-6, -0.8),
        ("n_itr", "casi_03", "ca"): (1e-6, -0.7),
        ("plan_time_mean", "casi_06", "casi_03"): (0.2, 0.1),
        ("plan_time_mean", "casi_06", "ca"): (1e-8, 0.9),
        ("plan_time_mean", "casi_03", "ca"): (1e-8, 0.9),
        ("n_safe_collisions", "casi_06", "casi_03"): (0.4, 0.2),
        ("n_safe_collisions", "casi_06", "ca"): (0.3, 0.2),
        ("n_safe_collisions", "casi_03", "ca"): (1.0, float("nan")),
    }
    default.update(overrides)
    rows = []
    for (metric, a, b), (p, rb) in default.items():
        direction = (
            "no difference" if not rb == rb or rb == 0 else ("lower" if rb < 0 else "higher")
        )
        rows.append(
            {
                "metric": metric,
                "planner_a": a,
                "planner_b": b,
                "p_value": p,
                "rank_biserial": rb,
                "direction": direction,
                "statistic": 1.0,
                "median_difference": rb,
                "n_matched": n_matched,
                "n_nonzero": n_nonzero,
                "min_attainable_p": min_attainable_p(n_nonzero),
                "note": "",
            }
        )
    return pd.DataFrame(rows)


def _trials(unsafe: int = 0) -> pd.DataFrame:
    rows = [
        {"planner": p, "status": "ok", "n_unsafe_collisions": 0.0}
        for p in PLANNERS
        for _ in range(3)
    ]
    rows[0]["n_unsafe_collisions"] = float(unsafe)
    return pd.DataFrame(rows)


def _verdicts(checks: list[ClaimCheck]) -> dict[str, str]:
    return {c.claim_id: c.claim_verdict for c in checks}


def test_paper_result_supports_every_claim() -> None:
    checks = evaluate_claims(_pooled({}), _trials(), PLANNERS, {"casi_06": 0})
    assert _verdicts(checks) == dict.fromkeys("abcde", SUPPORTED)


def test_direction_is_checked_not_only_p() -> None:
    checks = evaluate_claims(
        _pooled({("n_itr", "casi_06", "ca"): (1e-6, +0.8)}), _trials(), PLANNERS
    )
    assert _verdicts(checks)["b"] == NOT_SUPPORTED
    row = next(c for c in checks if c.claim_id == "b" and c.comparison.startswith("CASI (0.6)"))
    assert row.observed == "CASI (0.6) higher"


def test_p_threshold_and_null_claim() -> None:
    checks = evaluate_claims(
        _pooled(
            {
                ("n_itr", "casi_06", "casi_03"): (0.002, -0.5),
                ("n_safe_collisions", "casi_06", "ca"): (0.049, 0.3),
            }
        ),
        _trials(),
        PLANNERS,
    )
    verdicts = _verdicts(checks)
    assert verdicts["c"] == NOT_SUPPORTED
    assert verdicts["e"] == NOT_SUPPORTED
    assert verdicts["b"] == SUPPORTED


def test_unsafe_claim_uses_trial_counts_and_audit() -> None:
    assert (
        _verdicts(evaluate_claims(_pooled({}), _trials(unsafe=2), PLANNERS))["a"] == NOT_SUPPORTED
    )
    assert (
        _verdicts(evaluate_claims(_pooled({}), _trials(), PLANNERS, {"ca": 1}))["a"]
        == NOT_SUPPORTED
    )


def test_reversed_pair_order_is_flipped() -> None:
    pooled = _pooled({})
    sel = (pooled["metric"] == "plan_time_mean") & (pooled["planner_a"] == "casi_03")
    pooled.loc[sel, ["planner_a", "planner_b", "rank_biserial", "direction"]] = [
        "ca",
        "casi_03",
        -0.9,
        "lower",
    ]
    checks = evaluate_claims(pooled, _trials(), PLANNERS)
    assert _verdicts(checks)["d"] == SUPPORTED


def test_missing_planner_not_testable() -> None:
    pooled = _pooled({})
    pooled = pooled.loc[(pooled["planner_a"] != "casi_03") & (pooled["planner_b"] != "casi_03")]
    assert _verdicts(evaluate_claims(pooled, _trials(), PLANNERS))["c"] == NOT_TESTABLE


def test_a_sweep_too_small_to_support_a_claim_says_so() -> None:
    """With 6 non-zero pairs no exact p is below 2 / 2^6 = 0.031: the note must say it."""
    checks = evaluate_claims(_pooled({}, n_nonzero=6), _trials(), PLANNERS)
    itr = [c for c in checks if c.claim_id == "b"]
    assert all(c.min_attainable_p == 0.03125 for c in itr)
    assert all("smallest attainable p is 0.0312" in c.note for c in itr)
    assert all("too small" in c.note for c in itr)
    # Large sweeps carry the bound too, without the warning.
    big = [c for c in evaluate_claims(_pooled({}), _trials(), PLANNERS) if c.claim_id == "b"]
    assert all(c.min_attainable_p < 1e-100 and "too small" not in c.note for c in big)


def test_a_claim_its_pairs_cannot_decide_is_not_called_unsupported() -> None:
    """Issue 17: n = 6 pairs (a smoke run) cannot reach p < 0.001; the verdict says that."""
    checks = evaluate_claims(_pooled({}, n_nonzero=6, n_matched=6), _trials(), PLANNERS)
    verdicts = _verdicts(checks)
    for claim in "bcd":
        assert verdicts[claim] == "cannot be decided with n = 6 pairs (smallest attainable p 0.031)"
    # The null claim (e) and the count claim (a) are not about reaching p < 0.001.
    assert verdicts["a"] == SUPPORTED and verdicts["e"] == SUPPORTED
    # Ties are named: 6 non-zero differences among 40 pairs.
    tied = evaluate_claims(_pooled({}, n_nonzero=6, n_matched=40), _trials(), PLANNERS)
    assert _verdicts(tied)["c"].startswith("cannot be decided with n = 6 non-zero pairs")
    # A wrong direction that could be decided stays "not supported", even beside undecidable
    # comparisons of the same claim.
    pooled = _pooled({("n_itr", "casi_06", "ca"): (1e-6, +0.8)}, n_nonzero=6, n_matched=6)
    pooled.loc[pooled["planner_a"].eq("casi_06") & pooled["planner_b"].eq("ca"), "n_nonzero"] = 450
    pooled.loc[
        pooled["planner_a"].eq("casi_06") & pooled["planner_b"].eq("ca"), "min_attainable_p"
    ] = min_attainable_p(450)
    mixed = _verdicts(evaluate_claims(pooled, _trials(), PLANNERS))
    assert mixed["b"] == NOT_SUPPORTED and is_undecidable(mixed["c"])
    # Eleven pairs reach 2 / 2^11 < 0.001: decided again.
    assert _verdicts(evaluate_claims(_pooled({}, 11, 11), _trials(), PLANNERS))["b"] == SUPPORTED


def test_the_claims_are_not_applied_to_the_standards_baselines() -> None:
    """SSM and PFL (docs/method.md S13.5) are not CASI: they take no role, even PFL at 0.3, and
    claim (a) is not checked on them (nor on ``none``)."""
    from analysis.claims import planner_roles, unclaimed

    definitions = {
        "casi_06": ("casi", 0.6),
        "ca": ("ca", None),
        "ssm": ("ssm", None),
        "pfl": ("pfl", 0.3),
        "none": ("none", None),
    }
    assert unclaimed(definitions) == ["ssm", "pfl", "none"]
    assert planner_roles(definitions) == {"casi_06": "casi_06", "ca": "ca"}
    planners = [*PLANNERS, "ssm", "pfl"]
    trials = pd.DataFrame(
        [
            {
                "planner": p,
                "status": "ok",
                "n_unsafe_collisions": 2.0 if p in ("ssm", "pfl") else 0.0,
            }
            for p in planners
        ]
    )
    exempt = evaluate_claims(_pooled({}), trials, planners, unconstrained=unclaimed(definitions))
    assert _verdicts(exempt)["a"] == SUPPORTED
    assert {c.comparison for c in exempt if c.claim_id == "a"} == {"CASI (0.6)", "CASI (0.3)", "CA"}
    # Without the exemption their unsafe collisions would refute claim (a): the test can fail.
    assert _verdicts(evaluate_claims(_pooled({}), trials, planners))["a"] == NOT_SUPPORTED
