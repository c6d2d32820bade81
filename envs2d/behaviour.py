"""Human behaviours as weighted cost terms of the human's trajectory QP (S1.3, S2.3, S9).

A behaviour is data: a new one is a new YAML file under ``conf/human/`` listing cost terms, turned
into a :class:`HumanBehaviour` by :func:`load_behaviour`, with no code change (S9). Every term is
a weighted sum over the QP's horizon ``k = 1..N`` (S2.3):

=====================  =======================================  ==================================
kind                   term                                     sign of the weight
=====================  =======================================  ==================================
``tracking``           ``w * sum_k ||r(kD) - p_k||^2``          ``>= 0``
``robot_distance``     ``w * sum_k ||pR - p_k||^2``             any: ``> 0`` drawn toward the
                                                                robot, ``< 0`` pushed away
``control_effort``     ``w * sum_k ||u_k||^2``                  ``>= 0``
``velocity_damping``   ``w * sum_k ||v_k||^2``                  ``>= 0`` (a slower, smoother human)
=====================  =======================================  ==================================

Strict convexity (S1.3). Eliminating the dynamics of S2.3, per axis ``p = a + G u`` and
``v = b + H u`` with ``H = (D / mH) L`` and ``G = D L H`` (``L`` the lower-triangular matrix of
ones), so the QP's Hessian in ``u`` is ``2 (W_p G^T G + W_v H^T H + W_u I)`` with the summed
weights ``W_p`` (tracking + robot_distance), ``W_v`` (velocity_damping) and ``W_u``
(control_effort). The horizon ``N`` changes every step and is unbounded above, so the loader
demands positive definiteness for every ``N``:

* ``W_p >= 0`` is necessary: ``sigma_max(G)^2`` grows like ``N^4``, faster than the other two
  terms, so a net repulsion makes the Hessian indefinite on long horizons. ``W_p = 0`` is also
  rejected: the human would then ignore positions altogether.
* ``W_u > 0`` with ``W_v >= 0`` and ``W_p > 0`` is sufficient: the Hessian is then ``>= 2 W_u I``.
  ``W_u = 0`` would still give a positive definite Hessian (``G`` is invertible), but one whose
  condition number grows like ``N^8``; it is rejected so the KKT solve stays accurate.

So a behaviour is accepted iff ``W_p > 0`` and ``W_u > 0`` (and every per-term sign rule holds);
for the defaults of S1.3 this is "a repulsion weight must stay below the tracking weight".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from envs2d.validation import Checker, ConfigError

_REQUIRED_KEYS = ("name", "label", "terms")
_OPTIONAL_KEYS = ("description", "dataset_goal_stop")
_TERM_KEYS = ("kind", "weight")


class BehaviourError(ConfigError):
    """A behaviour mapping is malformed or its cost is not strictly convex (S1.3).

    The message names the source file, the key path (e.g. ``terms[2].weight``) and the value.
    """


class TermKind(StrEnum):
    """The kinds of cost term a behaviour may combine (S1.3, S2.3)."""

    TRACKING = "tracking"
    """``w * sum_k ||r(kD) - p_k||^2``: follow the MDP reference trajectory (S2.2)."""
    ROBOT_DISTANCE = "robot_distance"
    """``w * sum_k ||pR - p_k||^2`` with ``pR`` the robot position at the start of the step."""
    CONTROL_EFFORT = "control_effort"
    """``w * sum_k ||u_k||^2``: the human's force effort."""
    VELOCITY_DAMPING = "velocity_damping"
    """``w * sum_k ||v_k||^2``: prefer slow motion."""


_NON_NEGATIVE_KINDS = frozenset(
    {TermKind.TRACKING, TermKind.CONTROL_EFFORT, TermKind.VELOCITY_DAMPING}
)


@dataclass(frozen=True)
class CostTerm:
    """One weighted term of the human's trajectory cost (S1.3)."""

    kind: TermKind
    weight: float


@dataclass(frozen=True)
class CostWeights:
    """The summed weight of each kind of term, as the QP uses them (S2.3)."""

    tracking: float
    robot_distance: float
    control_effort: float
    velocity_damping: float

    @property
    def position(self) -> float:
        """``W_p``: the total weight on squared positions (tracking + robot_distance)."""
        return self.tracking + self.robot_distance


@dataclass(frozen=True)
class HumanBehaviour:
    """A human behaviour: a name, the paper's label and its cost terms (S1.3).

    Build it with :func:`load_behaviour`, which checks strict convexity.
    """

    name: str
    label: str
    terms: tuple[CostTerm, ...]
    description: str = ""
    dataset_goal_stop: bool = True
    """Under the original initial-dataset rule (ORIGINAL 2.6, ``fidelity.dataset_rule:
    original``), whether a rollout also ends when the human reaches its goal cell. In the
    original, H-Indep-R and H-Away-R test for the goal and H-To-R does not. Unused otherwise."""

    def weights(self) -> CostWeights:
        """The summed weights per term kind."""
        total = dict.fromkeys(TermKind, 0.0)
        for term in self.terms:
            total[term.kind] += term.weight
        return CostWeights(
            tracking=total[TermKind.TRACKING],
            robot_distance=total[TermKind.ROBOT_DISTANCE],
            control_effort=total[TermKind.CONTROL_EFFORT],
            velocity_damping=total[TermKind.VELOCITY_DAMPING],
        )


def load_behaviour(mapping: Mapping[str, Any], source: str) -> HumanBehaviour:
    """Validate a plain mapping and build a :class:`HumanBehaviour` (S1.3, S9).

    Expected keys: ``name`` (str), ``label`` (str), ``terms`` (a non-empty list of
    ``{kind: <TermKind>, weight: <number>}``) and optionally ``description`` (str) and
    ``dataset_goal_stop`` (bool, see :attr:`HumanBehaviour.dataset_goal_stop`).

    Parameters
    ----------
    mapping : Mapping
        The behaviour's config (the top level of a ``conf/human/*.yaml`` file).
    source : str
        Where ``mapping`` came from; repeated in every error message.

    Returns
    -------
    HumanBehaviour

    Raises
    ------
    BehaviourError
        On a missing or unknown key, an unknown term kind, a weight that is missing, not a number
        (strings and booleans included) or not finite, a negative weight where the kind forbids
        it, or a cost that is not strictly convex (see the module docstring).
    """
    check = Checker(source, BehaviourError)
    top = check.mapping(mapping, "<top level>")
    check.keys(top, "", _REQUIRED_KEYS, _OPTIONAL_KEYS)
    name = check.string(top["name"], "name")
    label = check.string(top["label"], "label")
    description = check.string(top["description"], "description") if "description" in top else ""
    goal_stop = top.get("dataset_goal_stop", True)
    if not isinstance(goal_stop, bool):
        raise check.fail("dataset_goal_stop", goal_stop, "expected true or false")
    raw_terms = top["terms"]
    if not isinstance(raw_terms, list | tuple) or not raw_terms:
        raise check.fail("terms", raw_terms, "expected a non-empty list of cost terms")
    terms = tuple(_read_term(check, raw, f"terms[{i}]") for i, raw in enumerate(raw_terms))
    behaviour = HumanBehaviour(name, label, terms, description, goal_stop)
    _check_strictly_convex(check, behaviour)
    return behaviour


def _read_term(check: Checker, raw: object, key: str) -> CostTerm:
    term = check.mapping(raw, key)
    check.keys(term, key, _TERM_KEYS)
    kind_value = term["kind"]
    try:
        kind = TermKind(kind_value)
    except ValueError:
        allowed = ", ".join(k.value for k in TermKind)
        raise check.fail(
            f"{key}.kind", kind_value, f"unknown term kind (allowed: {allowed})"
        ) from None
    weight = check.real(term["weight"], f"{key}.weight")
    if kind in _NON_NEGATIVE_KINDS and weight < 0.0:
        raise check.fail(f"{key}.weight", weight, f"a {kind.value} weight must be >= 0")
    return CostTerm(kind, weight)


def _check_strictly_convex(check: Checker, behaviour: HumanBehaviour) -> None:
    weights = behaviour.weights()
    rules = (
        (
            (TermKind.TRACKING, TermKind.ROBOT_DISTANCE),
            weights.position,
            "the position weights (tracking + robot_distance) must sum to > 0 for a strictly "
            "convex cost (S1.3: a repulsion weight must stay below the tracking weight)",
        ),
        (
            (TermKind.CONTROL_EFFORT,),
            weights.control_effort,
            "the control_effort weights must sum to > 0 for a strictly convex, well-conditioned "
            "cost",
        ),
    )
    for kinds, total, reason in rules:
        if total > 0.0:
            continue
        offending = {
            f"terms[{i}].weight": term.weight
            for i, term in enumerate(behaviour.terms)
            if term.kind in kinds
        }
        raise check.fail("terms", offending, f"{reason}; they sum to {total!r}")
