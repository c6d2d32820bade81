"""Each fidelity switch's allowed values are written once, and each variant is one object.

The switches the method implements as variants chosen by name take their allowed values from
the method's tables (``fidelity.CHOICES`` is derived from them); a value no table names is
refused with the same message wherever it is given.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from pipeline.method.ellipsoids import (
    MINKOWSKI_SUMS,
    RADII,
    Ellipsoid,
    ReachabilityParams,
    minkowski_sum,
    squared_radius,
    squared_radius_power_iteration,
)
from pipeline.method.planner import (
    NLP_FORMULATIONS,
    SURROGATE_ROWS,
    Planner,
    PlannerSpec,
    surrogate_nlp_rows,
)
from pipeline.method.safety import SafetyParams, surrogate_constraints
from pipeline.settings.fidelity import CHOICES, FidelityParams

#: fidelity switch -> the method's table of its variants.
TABLES = {
    "radius": RADII,
    "minkowski_sum": MINKOWSKI_SUMS,
    "surrogate": SURROGATE_ROWS,
    "nlp_formulation": NLP_FORMULATIONS,
}


@pytest.mark.parametrize("switch", sorted(TABLES))
def test_a_switchs_values_are_the_methods_variants(switch: str) -> None:
    assert CHOICES[switch] == tuple(TABLES[switch])


def test_every_switch_defaults_to_its_corrected_value() -> None:
    defaults = FidelityParams()
    assert {k: getattr(defaults, k) for k in CHOICES} == {k: v[0] for k, v in CHOICES.items()}


def test_each_formulation_is_named_by_its_key() -> None:
    assert {name: f.name for name, f in NLP_FORMULATIONS.items()} == {
        name: name for name in NLP_FORMULATIONS
    }


def test_a_value_no_variant_has_is_refused_everywhere() -> None:
    with pytest.raises(ValueError, match="nlp_formulation must be one of reduced, original"):
        FidelityParams(nlp_formulation="full")
    with pytest.raises(ValueError, match=r"nlp_form must be one of \('reduced', 'original'\)"):
        PlannerSpec("ca", SafetyParams(0.3), nlp_form="full")
    with pytest.raises(ValueError, match=r"surrogate_form must be one of \('rescaled', 'orig"):
        PlannerSpec("casi", SafetyParams(0.3), surrogate_form="full")
    with pytest.raises(ValueError, match=r"minkowski_sum must be one of \('guarded', 'orig"):
        ReachabilityParams(minkowski_sum="full")
    with pytest.raises(ValueError, match=r"radius must be one of \('exact', 'power_iteration'"):
        ReachabilityParams(radius="full")


def test_the_variants_are_the_functions_they_stand_for() -> None:
    """Each rule is its function, with the original's order of summands (ORIGINAL 4.3)."""
    term = Ellipsoid(np.array([0.1, 0.2]), np.array([[2e-3, 1e-4], [1e-4, 1e-3]]))
    error = Ellipsoid(np.zeros(2), np.diag([1e-7, 3e-7]))
    for rule, expected in (
        (MINKOWSKI_SUMS["guarded"], minkowski_sum(term, error)),
        (MINKOWSKI_SUMS["original"], minkowski_sum(error, term, original_guard=True)),
    ):
        found = rule(term.expr(), error.expr()).numeric()
        np.testing.assert_array_equal(found.centre, expected.numeric().centre)
        np.testing.assert_array_equal(found.shape, expected.numeric().shape)
    shape = ca.DM(term.shape)
    params = ReachabilityParams(radius="power_iteration", power_iterations=3)
    assert float(RADII["exact"](shape, params)) == float(squared_radius(shape))
    assert float(RADII["power_iteration"](shape, params)) == float(
        squared_radius_power_iteration(shape, 3)
    )
    assert SURROGATE_ROWS == {"rescaled": surrogate_nlp_rows, "original": surrogate_constraints}


@pytest.mark.parametrize("form", sorted(NLP_FORMULATIONS))
def test_a_planner_uses_the_formulation_its_spec_names(form: str) -> None:
    planner = Planner(PlannerSpec("ca", SafetyParams(0.3), gp_max_points=8, nlp_form=form))
    assert planner.formulation is NLP_FORMULATIONS[form]
    assert planner._lbx.size == (8 if form == "reduced" else 24)
