"""The paper's claims (S10), checked on the reproduced data: p-value AND direction.

(a) #UnsafeColl = 0 everywhere; (b) CASI 0.6 < CA and CASI 0.3 < CA in #Itr, p < 0.001;
(c) CASI 0.6 < CASI 0.3 in #Itr, p < 0.001; (d) both CASI have longer PlanTime than CA,
p < 0.001; (e) no significant #SafeColl difference (p >= 0.05 for every planner pair).

A directional comparison is supported when the pooled two-sided signed-rank test has
p < :data:`ALPHA_STRONG` and the matched-pairs rank-biserial correlation has the claimed sign
(A lower than B: negative; A higher: positive). When its non-zero pairs are so few that the
exact test's smallest attainable p is not below :data:`ALPHA_STRONG`, it "cannot be decided
with n = ... pairs" (:func:`undecidable_verdict`): no data of that size could support it.
"""

from __future__ import annotations

import typing
from collections.abc import Collection, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.collect import write_csv
from analysis.stats import DIRECTION_HIGHER, DIRECTION_LOWER, DIRECTION_NONE
from analysis.tables import planner_label

ALPHA_STRONG = 0.001
"""Significance level of claims (b)-(d) (the paper's p < 0.001)."""
ALPHA = 0.05
"""Level below which claim (e) ("no significant difference") fails."""

SUPPORTED = "supported"
NOT_SUPPORTED = "not supported"
NOT_TESTABLE = "not testable"
CANNOT_DECIDE = "cannot be decided"
"""Start of the verdict of a directional claim whose pairs are too few for its level: even the
most extreme data could not reach p < :data:`ALPHA_STRONG` (a small sweep is not a failed
reproduction). The full verdict names n and the bound: :func:`undecidable_verdict`."""


def undecidable_verdict(n_nonzero: int, n_pairs: int, floor: float) -> str:
    """``cannot be decided with n = 6 pairs (smallest attainable p 0.03)``.

    Parameters
    ----------
    n_nonzero
        Non-zero differences of the comparison (the exact test's n).
    n_pairs
        Matched pairs (zeros included; named when some pairs are ties).
    floor
        The smallest attainable two-sided p with ``n_nonzero`` differences
        (:func:`analysis.stats.min_attainable_p`).
    """
    pairs = f"{n_nonzero} pairs" if n_nonzero == n_pairs else f"{n_nonzero} non-zero pairs"
    return f"{CANNOT_DECIDE} with n = {pairs} (smallest attainable p {floor:.2g})"


def is_undecidable(verdict: str) -> bool:
    """Whether a verdict is one of :func:`undecidable_verdict`."""
    return verdict.startswith(CANNOT_DECIDE)


CASI_06, CASI_03, CA = "casi_06", "casi_03", "ca"
#: The planners the claims are about, by role: the paper's three (S1.4).
ROLES = (CASI_06, CASI_03, CA)
#: A role's planner definition: (safety, Omega_max) of ``conf/planner/*.yaml`` (S1.4).
ROLE_DEFINITIONS: Mapping[str, tuple[str, float | None]] = {
    CASI_06: ("casi", 0.6),
    CASI_03: ("casi", 0.3),
    CA: ("ca", None),
}
#: The safety definition of a planner with no human constraint (``conf/planner/none.yaml``).
UNCONSTRAINED = "none"
#: The safety definitions the paper's claims are about (S1.4). Claim (a), no unsafe collision,
#: is a property of their safety constraints; it is not checked on the other planners: the
#: unconstrained ``none`` and ISO/TS 15066's baselines ``ssm`` and ``pfl`` (S13.5).
CLAIMED_SAFETY = ("ca", "casi")


def unclaimed(definitions: Mapping[str, tuple[str, float | None]]) -> list[str]:
    """The planners the paper's claims are not applied to: safety not in :data:`CLAIMED_SAFETY`.

    Parameters
    ----------
    definitions
        Planner name -> (``planner.safety``, ``planner.omega_max``) as the records hold them.
    """
    return [name for name, (safety, _) in definitions.items() if safety not in CLAIMED_SAFETY]


def planner_roles(definitions: Mapping[str, tuple[str, float | None]]) -> dict[str, str]:
    """Which planner of a sweep stands in each role of the claims, from its definition.

    A role is filled by the planner whose (safety, Omega_max) is the role's (CA: its safety
    alone, it plans with no Omega_max): in the paper's
    grid by the planner of the same name, in a sweep of variants (the noise-aware ``ca_pn``,
    ``casi_06_pn``, ``casi_03_pn``) by the variant. When several planners share a definition, the
    one named after the role takes it; if none is, the role stays empty (ambiguous), and so do
    roles no planner has.

    Parameters
    ----------
    definitions
        Planner name -> (``planner.safety``, ``planner.omega_max``) as the records hold them.

    Returns
    -------
    dict
        Role -> planner name, for the roles filled.
    """
    out: dict[str, str] = {}
    for role, (safety, omega_max) in ROLE_DEFINITIONS.items():
        matching = [
            name
            for name, (their_safety, their_omega) in definitions.items()
            if their_safety == safety and (omega_max is None or their_omega == omega_max)
        ]
        if role in matching:
            out[role] = role
        elif len(matching) == 1:
            out[role] = matching[0]
    return out


@dataclass(frozen=True)
class ClaimCheck:
    """One comparison under one claim; ``claim_verdict`` is the verdict of the whole claim."""

    claim_id: str
    claim: str
    comparison: str
    metric: str
    expected: str
    observed: str
    statistic: float
    p_value: float
    rank_biserial: float
    median_difference: float
    n_pairs: int
    min_attainable_p: float
    """Smallest p the exact test can reach with this comparison's non-zero pairs (S10)."""
    verdict: str
    claim_verdict: str
    note: str


def _find(pooled: pd.DataFrame, metric: str, a: str, b: str) -> tuple[pd.Series | None, bool]:
    """The pooled test row of (a, b) in either order; flipped=True if stored as (b, a)."""
    for first, second, flipped in ((a, b, False), (b, a, True)):
        rows = pooled.loc[
            (pooled["metric"] == metric)
            & (pooled["planner_a"] == first)
            & (pooled["planner_b"] == second)
        ]
        if len(rows):
            return rows.iloc[0], flipped
    return None, False


_FLIP = {DIRECTION_LOWER: DIRECTION_HIGHER, DIRECTION_HIGHER: DIRECTION_LOWER}


def _comparison(
    claim_id: str,
    claim: str,
    pooled: pd.DataFrame,
    metric: str,
    a: str,
    b: str,
    expected: str,
) -> dict[str, object]:
    """A directional (expected 'lower'/'higher') or null (expected 'no difference') check."""
    row, flipped = _find(pooled, metric, a, b)
    base: dict[str, object] = {
        "claim_id": claim_id,
        "claim": claim,
        "comparison": f"{planner_label(a)} vs {planner_label(b)}",
        "metric": metric,
        "expected": expected if expected == DIRECTION_NONE else f"{planner_label(a)} {expected}",
    }
    if row is None or int(row["n_matched"]) == 0:
        return {
            **base,
            "observed": "",
            "statistic": np.nan,
            "p_value": np.nan,
            "rank_biserial": np.nan,
            "median_difference": np.nan,
            "n_pairs": 0,
            "min_attainable_p": 1.0,
            "verdict": NOT_TESTABLE,
            "note": "no matched pairs for these planners",
        }
    undecided: str | None = None
    sign = -1.0 if flipped else 1.0
    direction = str(row["direction"])
    direction = _FLIP.get(direction, direction) if flipped else direction
    p = float(row["p_value"])
    floor = float(row["min_attainable_p"])
    if expected == DIRECTION_NONE:
        ok = bool(np.isfinite(p) and p >= ALPHA)
        note = str(row["note"]) or f"supported iff p >= {ALPHA}"
        if floor >= ALPHA:
            note += (
                f"; with {int(row['n_nonzero'])} non-zero pairs no p below {floor:.3g} is "
                f"possible, so p >= {ALPHA} says nothing here"
            )
    else:
        ok = bool(np.isfinite(p) and p < ALPHA_STRONG and direction == expected)
        note = str(row["note"]) or f"supported iff p < {ALPHA_STRONG} and direction {expected}"
        if floor >= ALPHA_STRONG:
            note += (
                f"; with {int(row['n_nonzero'])} non-zero pairs the smallest attainable p is "
                f"{floor:.3g}: this sweep is too small to support the claim"
            )
            # Not "not supported": no data of this size could support it (a smoke run).
            undecided = undecidable_verdict(int(row["n_nonzero"]), int(row["n_matched"]), floor)
    return {
        **base,
        "observed": f"{planner_label(a)} {direction}"
        if direction != DIRECTION_NONE
        else DIRECTION_NONE,
        "statistic": float(row["statistic"]),
        "p_value": p,
        "rank_biserial": sign * float(row["rank_biserial"]),
        "median_difference": sign * float(row["median_difference"]),
        "n_pairs": int(row["n_matched"]),
        "min_attainable_p": floor,
        "verdict": undecided if undecided is not None else SUPPORTED if ok else NOT_SUPPORTED,
        "note": note,
    }


def _unsafe_rows(
    trials: pd.DataFrame,
    planners: Sequence[str],
    audit_unsafe: dict[str, int] | None,
    unconstrained: Collection[str] = (),
) -> list[dict[str, object]]:
    ok = trials.loc[trials["status"] == "ok"]
    rows = []
    for planner in [p for p in planners if p not in unconstrained]:
        sub = ok.loc[ok["planner"] == planner]
        total = int(sub["n_unsafe_collisions"].sum())
        n_with = int((sub["n_unsafe_collisions"] > 0).sum())
        recount = None if audit_unsafe is None else audit_unsafe.get(planner, 0)
        observed = f"{total} unsafe collision(s) in {n_with} of {len(sub)} trials (trial counts)"
        if recount is not None:
            observed += f"; audit recount {recount}"
        testable = len(sub) > 0
        holds = testable and total == 0 and (recount in (None, 0))
        rows.append(
            {
                "claim_id": "a",
                "claim": "#UnsafeColl = 0 everywhere",
                "comparison": planner_label(planner),
                "metric": "n_unsafe_collisions",
                "expected": "0",
                "observed": observed,
                "statistic": np.nan,
                "p_value": np.nan,
                "rank_biserial": np.nan,
                "median_difference": np.nan,
                "n_pairs": len(sub),
                "min_attainable_p": np.nan,
                "verdict": (SUPPORTED if holds else NOT_SUPPORTED) if testable else NOT_TESTABLE,
                "note": "judged at the planner's own Omega_max (CA: 0.3, S8)",
            }
        )
    return rows


def evaluate_claims(
    pooled: pd.DataFrame,
    trials: pd.DataFrame,
    planners: Sequence[str],
    audit_unsafe: dict[str, int] | None = None,
    roles: Mapping[str, str] | None = None,
    unconstrained: Collection[str] = (),
) -> list[ClaimCheck]:
    """Check claims (a)-(e) of S10, where they apply.

    Parameters
    ----------
    pooled
        Pooled signed-rank tests (:func:`analysis.stats.pooled_tests`, zero_method 'wilcox').
    trials
        Trial table.
    planners
        Planners present.
    audit_unsafe
        Unsafe collisions per planner recounted by the audit at the judged threshold, or None.
    roles
        Role (:data:`ROLES`) -> the planner that stands in it (:func:`planner_roles`). A claim
        (b)-(e) is checked only if all its roles are filled, on those planners. None: the
        paper's names, every claim listed (a missing planner makes its claims not testable).
    unconstrained
        Planners that are not the paper's (:func:`unclaimed`: ``safety: none``, ``ssm``,
        ``pfl``): claim (a) is a property of CA's and CASI's safety constraints, so it is not
        checked on them (their unsafe collisions are reported by the audit and the tables).

    Returns
    -------
    list of ClaimCheck
        One per comparison; a claim is supported only if every one of its comparisons is, and
        not testable if any comparison is not testable.
    """
    rows = _unsafe_rows(trials, planners, audit_unsafe, unconstrained)
    cast = {role: role for role in ROLES} if roles is None else dict(roles)
    spec = [
        (
            "b",
            "CASI (0.6) and CASI (0.3) need fewer #Itr than CA (p < 0.001)",
            "n_itr",
            [(CASI_06, CA, DIRECTION_LOWER), (CASI_03, CA, DIRECTION_LOWER)],
        ),
        (
            "c",
            "CASI (0.6) needs fewer #Itr than CASI (0.3) (p < 0.001)",
            "n_itr",
            [(CASI_06, CASI_03, DIRECTION_LOWER)],
        ),
        (
            "d",
            "Both CASI have longer PlanTime than CA (p < 0.001)",
            "plan_time_mean",
            [(CASI_06, CA, DIRECTION_HIGHER), (CASI_03, CA, DIRECTION_HIGHER)],
        ),
        (
            "e",
            "No significant #SafeColl difference (p >= 0.05 for all pairs)",
            "n_safe_collisions",
            [
                (CASI_06, CASI_03, DIRECTION_NONE),
                (CASI_06, CA, DIRECTION_NONE),
                (CASI_03, CA, DIRECTION_NONE),
            ],
        ),
    ]
    for claim_id, claim, metric, comparisons in spec:
        if not all(a in cast and b in cast for a, b, _ in comparisons):
            continue  # a claim about planners this sweep does not have
        for a, b, expected in comparisons:
            rows.append(_comparison(claim_id, claim, pooled, metric, cast[a], cast[b], expected))
    # A claim is as weak as its weakest comparison: not testable, then not supported, then
    # cannot be decided (the largest bound named), then supported.
    verdicts: dict[str, str] = {}
    bounds: dict[str, float] = {}  # the smallest attainable p an undecidable verdict names
    for row in rows:
        claim_id = str(row["claim_id"])
        current = verdicts.get(claim_id, SUPPORTED)
        verdict, floor = str(row["verdict"]), float(typing.cast(float, row["min_attainable_p"]))
        if NOT_TESTABLE in (verdict, current):
            verdicts[claim_id] = NOT_TESTABLE
        elif NOT_SUPPORTED in (verdict, current):
            verdicts[claim_id] = NOT_SUPPORTED
        elif is_undecidable(verdict) and (not is_undecidable(current) or floor > bounds[claim_id]):
            verdicts[claim_id] = verdict
            bounds[claim_id] = floor
        else:
            verdicts[claim_id] = current
    return [ClaimCheck(**row, claim_verdict=verdicts[str(row["claim_id"])]) for row in rows]  # type: ignore[arg-type]


def claims_frame(checks: Sequence[ClaimCheck], note: str) -> pd.DataFrame:
    """Claims as a table, every row carrying the completeness sentence.

    Parameters
    ----------
    checks
        Output of :func:`evaluate_claims`.
    note
        Completeness sentence.

    Returns
    -------
    pandas.DataFrame
        One row per comparison.
    """
    return pd.DataFrame([asdict(c) for c in checks]).assign(data_note=note)


def claims_markdown(checks: Sequence[ClaimCheck]) -> str:
    """The claims as a Markdown table (one line per comparison).

    Parameters
    ----------
    checks
        Output of :func:`evaluate_claims`.

    Returns
    -------
    str
        Markdown.
    """
    lines = ["| Claim | Verdict |", "|---|---|"]
    seen: dict[str, ClaimCheck] = {}
    for c in checks:
        seen.setdefault(c.claim_id, c)
    lines += [f"| ({c.claim_id}) {c.claim} | **{c.claim_verdict}** |" for c in seen.values()]
    lines += [
        "",
        "| Claim | Comparison | Expected | Observed | p | smallest attainable p | r_rb | "
        "median A-B | n | this comparison |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in checks:
        p = "" if not np.isfinite(c.p_value) else f"{c.p_value:.3g}"
        rb = "" if not np.isfinite(c.rank_biserial) else f"{c.rank_biserial:+.3f}"
        med = "" if not np.isfinite(c.median_difference) else f"{c.median_difference:+.4g}"
        floor = "" if not np.isfinite(c.min_attainable_p) else f"{c.min_attainable_p:.3g}"
        lines.append(
            f"| ({c.claim_id}) | {c.comparison} | {c.expected} | {c.observed} | {p} | {floor} | "
            f"{rb} | {med} | {c.n_pairs} | {c.verdict} |"
        )
    return "\n".join(lines) + "\n"


def write_claims(checks: Sequence[ClaimCheck], note: str, path: Path) -> Path:
    """Write claims.csv.

    Parameters
    ----------
    checks
        Output of :func:`evaluate_claims`.
    note
        Completeness sentence.
    path
        Target file.

    Returns
    -------
    Path
        ``path``.
    """
    return write_csv(claims_frame(checks, note), path)
