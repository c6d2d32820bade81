"""Fidelity switches: where this reproduction differs from the authors' implementation (S11, S12).

One trial runs under a *fidelity profile*, the ``fidelity`` config block (``conf/fidelity/``).
``corrected`` (the default) is the method as this project implements it; ``original`` sets every
switch to what the authors' code does (docs/fidelity.md describes each one with the place in the
original it comes from). Every switch is one named key, usable alone on the command line
(``fidelity.robot_execution=original``), so that the ablation can flip one at a time.

This module holds only the switches' schema and the small pieces of logic that belong to no
other module (the original's robot execution). The allowed values of a switch that the method
implements as variants chosen by name are the method's own declarations (the names of
:data:`pipeline.method.ellipsoids.RADII`, :data:`pipeline.method.ellipsoids.MINKOWSKI_SUMS`,
:data:`pipeline.method.planner.SURROGATE_ROWS`, :data:`pipeline.method.planner.NLP_FORMULATIONS`),
so each value is written once. Each switch is applied where its mechanism lives:
the world (:mod:`envs2d.world`), the dataset (:mod:`envs2d.dataset`), the GP
(:mod:`pipeline.method.gp`),
the reachability (:mod:`pipeline.method.ellipsoids`), the safety constraints
(:mod:`pipeline.method.safety`),
the planner and its fallback (:mod:`pipeline.method.planner`), the judging of collisions
(:mod:`pipeline.method.metrics`); :func:`pipeline.settings.config.build_settings` routes them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from pipeline.method.ellipsoids import MINKOWSKI_FORMS, RADIUS_METHODS
from pipeline.method.planner import NLP_FORMS, SURROGATE_FORMS


def _two_way(values: tuple[str, ...]) -> tuple[str, str]:
    """A method's declared variants as a switch's ``(corrected, original)``: the method declares
    its default first and the original's second."""
    corrected, original = values
    return corrected, original


#: The allowed values of each two-way switch: (corrected, original).
CHOICES: dict[str, tuple[str, str]] = {
    "human_plan": ("world", "original"),
    "dataset_rule": ("fixed", "original"),
    "robot_execution": ("planned", "original"),
    "infeasible_fallback": ("stop", "infeasible_control"),
    "radius": _two_way(RADIUS_METHODS),
    "minkowski_sum": _two_way(MINKOWSKI_FORMS),
    "gp_fit": ("ours", "gpy"),
    "gp_jitter": ("single", "original"),
    "surrogate": _two_way(SURROGATE_FORMS),
    "nlp_formulation": _two_way(NLP_FORMS),
    "ca_constraint": ("exact", "original"),
    "ipopt_options": ("spec", "original"),
    "collision_judging": ("substeps", "original"),
}

#: Values a switch accepts besides its corrected and original ones.
EXTRA_CHOICES: dict[str, tuple[str, ...]] = {"human_plan": ("unaware", "box")}

#: The boolean switches and their corrected value.
BOOLEAN_SWITCHES: dict[str, bool] = {"solid_obstacles": True}


@dataclass(frozen=True)
class FidelityParams:
    """The fidelity switches of one trial (S11, S12; docs/fidelity.md).

    Each field's first value is the ``corrected`` profile's, the second the ``original``'s.
    """

    name: str = "corrected"
    """Profile label (``corrected``, ``original``, or anything a user calls a mixture)."""
    solid_obstacles: bool = True
    """S11.1, ORIGINAL 2.4: the obstacle and walls are solid in the pymunk world (True), or the
    human passes through them and is clipped into the box after every step (False)."""
    human_plan: str = "world"
    """S2.3, S2.4, ORIGINAL 2.3: what the human's trajectory optimisation knows of its static
    world, and how its plan is executed. ``world`` = every planned position inside the box
    shrunk by the human's radius and outside the obstacle grown by it (one face per step), and
    a contact that blocks the motion never turns the step's controls into a push back (the plan's
    velocity is tracked after it); ``original`` = the original's box, shrunk by
    ``original_qp_box_margin``, no obstacle, open loop. Two more values keep the earlier
    versions of this project's human for the ablation: ``unaware`` = no bound, open loop (the
    first corrected profile, whose human rebounded off walls and obstacle: docs/fidelity.md,
    "Why H-Away-R differed"); ``box`` = the box shrunk by the radius, open loop."""
    original_qp_box_margin: float = 1e-6
    """ORIGINAL 2.3: the original's bounds ``p_k in [-0.125 + 1e-6, 0.625 - 1e-6]``."""
    dataset_rule: str = "fixed"
    """S11.2, ORIGINAL 2.6: ``fixed`` = 3 rollouts x ``loop.dataset_steps``; ``original`` = each
    rollout ends in the goal cell (behaviours whose ``dataset_goal_stop`` is true) or after
    ``dataset_max_steps`` steps."""
    dataset_max_steps: int = 21
    """ORIGINAL 2.6: the original's longest rollout (its counter is tested with ``> 20`` after
    appending). Used only by ``dataset_rule: original``."""
    robot_execution: str = "planned"
    """S11.3, ORIGINAL 2.4: ``planned`` = the robot moves at ``vR + u`` for the step, as the
    planner predicts; ``original`` = ``u`` cast to float32 and applied as a constant
    acceleration (``pR + vR + u/2``), then position and velocity clipped into the robot's box
    shrunk by ``world.clip_margin``."""
    infeasible_fallback: str = "stop"
    """S11.4, ORIGINAL 6.6: when no stored plan is left (first step, or four failures in a
    row), ``stop`` executes the safety stop ``u = 0``; ``infeasible_control`` executes the first
    control of the infeasible solution, as the original's run script does."""
    radius: str = "exact"
    """S11.5, ORIGINAL 4.1: ``r^2`` of the remainder term is ``exact`` ``lambda_max(Q)``, or
    ``power_iteration``: the Rayleigh quotient after ``power_iterations`` iterations from e1
    (``Q_11`` for a diagonal ``Q``)."""
    power_iterations: int = 8
    """ORIGINAL 4.1: iterations of the power method."""
    minkowski_sum: str = "guarded"
    """ORIGINAL 4.1, 4.3: the weight ``p`` of the Minkowski sums guarded on both traces by 1e-12
    (``guarded``), or the original's ``p = sqrt(tr Q1 / (tr Q2 + 1e-9))`` with its order of
    summands (``original``). The 1e-9 is not small against the mean remainder's trace."""
    gp_fit: str = "ours"
    """ORIGINAL 3: ``ours`` = L-BFGS-B on log-parameters with analytic gradients (S3);
    ``gpy`` = GPy's procedure (Logexp transform, GPy's objective with its 1e-8 jitter,
    L-BFGS-B as paramz calls it, max 1000 iterations)."""
    gp_jitter: str = "single"
    """ORIGINAL 3, 11.1 item 5: ``single`` = mean and variance share ``K + sn^2 I``;
    ``original`` = the mean's factor carries GPy's extra 1e-8, the variance's 1e-8 after the fit
    and 1e-5 after every update."""
    surrogate: str = "rescaled"
    """ORIGINAL 6.4: the CASI surrogate reaches IPOPT ``rescaled`` (an equivalent form of the
    scale of ``C_CA``, pipeline.method.planner) or in the ``original`` form ``C_SI - max(theta1
    C_CA,
    theta2 C_CA) <= 0``. Feasibility is judged on the original form either way."""
    nlp_formulation: str = "reduced"
    """ORIGINAL 6.1-6.5: ``reduced`` = 8 scaled controls, dynamics eliminated, E^1 rows checked
    outside the NLP (pipeline.method.planner); ``original`` = the original's 24 free variables
    (positions, velocities, controls), dynamics and every bound as constraint rows with the
    original's +-1e-6 equality band, the QP guess in all 24 variables, and the original's own
    feasibility check on those rows. Same optimum, different IPOPT paths (and verdicts)."""
    ca_constraint: str = "exact"
    """ORIGINAL 6.4, 11.1 item 5: ``C_CA`` from the exact ``Q^-1`` (``exact``), or with 1e-9 added
    to every entry of ``Q`` and the CA bound ``C_CA >= 1e-6`` (``original``)."""
    ipopt_options: str = "spec"
    """ORIGINAL 6.5: ``spec`` = the IPOPT options of conf/solver; ``original`` adds the
    original's ``required_infeasibility_reduction: 0.85`` (and its explicit defaults
    ``expect_infeasible_problem: no``, ``start_with_resto: no``)."""
    collision_judging: str = "substeps"
    """S11.6, ORIGINAL 8.1: ``substeps`` = collisions and impacts judged on the simulated
    sub-steps, unsafe only at the colliding instants; ``original`` = both agents' paths are the
    cubic Hermite splines through the step's end states, sampled at 101 instants; a collision
    transition is unsafe if the impact potential exceeds Omega_max at *any* instant of the
    second."""
    original_ca_shape_jitter: float = 1e-9
    """ORIGINAL 6.4: what ``ca_constraint: original`` adds to every entry of ``Q_p``."""
    original_ca_margin: float = 1e-6
    """ORIGINAL 6.4: the CA bound of ``ca_constraint: original``, ``C_CA >= 1e-6``."""
    original_ipopt: dict[str, Any] = field(
        default_factory=lambda: {
            "required_infeasibility_reduction": 0.85,
            "expect_infeasible_problem": "no",
            "start_with_resto": "no",
        }
    )
    """ORIGINAL 6.5: the options ``ipopt_options: original`` adds."""

    def __post_init__(self) -> None:
        for key, pair in CHOICES.items():
            value = getattr(self, key)
            allowed = (*pair, *EXTRA_CHOICES.get(key, ()))
            if value not in allowed:
                raise ValueError(f"{key} must be one of {', '.join(allowed)}, got {value!r}")
        if self.dataset_max_steps < 1:
            raise ValueError(f"dataset_max_steps must be >= 1, got {self.dataset_max_steps}")
        if self.power_iterations < 1:
            raise ValueError(f"power_iterations must be >= 1, got {self.power_iterations}")

    def is_original(self, key: str) -> bool:
        """Whether switch ``key`` is set to the original's behaviour."""
        if key in BOOLEAN_SWITCHES:
            return bool(getattr(self, key)) != BOOLEAN_SWITCHES[key]
        return bool(getattr(self, key) == CHOICES[key][1])

    def differences(self) -> tuple[str, ...]:
        """The switches set to the original's behaviour, in declaration order."""
        return tuple(k for k in switch_names() if self.is_original(k))


#: Overrides a switch needs besides its own (the original's datasets need a larger GP buffer).
COMPANION_OVERRIDES: dict[str, tuple[str, ...]] = {"dataset_rule": ("gp.max_points=120",)}


def switch_names() -> tuple[str, ...]:
    """Every switch, in the order of :class:`FidelityParams`'s fields."""
    keys = {*BOOLEAN_SWITCHES, *CHOICES}
    return tuple(f.name for f in dataclasses.fields(FidelityParams) if f.name in keys)


def flip_overrides() -> dict[str, tuple[str, ...]]:
    """For the ablation: ``{switch: command-line overrides that flip it alone}``, in field order.

    Each flips one switch of the ``corrected`` profile to the original's value (plus
    :data:`COMPANION_OVERRIDES` where the switch needs them).
    """
    out: dict[str, tuple[str, ...]] = {}
    for key in switch_names():
        value = (
            str(not BOOLEAN_SWITCHES[key]).lower() if key in BOOLEAN_SWITCHES else CHOICES[key][1]
        )
        out[key] = (f"fidelity.{key}={value}", *COMPANION_OVERRIDES.get(key, ()))
    return out
