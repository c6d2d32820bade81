"""The first MPC solve of a trial against the original's (ORIGINAL 6), on the fixtures' GPs.

The planner is built from the project's real configs (``fidelity=original``: the original's
24-variable NLP, its surrogate and CA forms, its IPOPT options); the GP is the original's own
(fixed hyper-parameters, its jitter), so the NLP is the original's.

What is reproducible: every CASI first solve (status and controls to 1e-4, objective to 1e-6),
the CA first solve of hmdp2/avoid, and the original's verdict at the original's own solution
(the same rows violated). What is not: the CA problem is non-convex (stay outside an
ellipsoid) and on hmdp1 IPOPT 3.14 (casadi 3.8) ends elsewhere than the original's IPOPT 3.12
(casadi 3.5.5): on hmdp1/indep a feasible plan (J = 0.1812) where the original declared the
problem infeasible after 53 iterations, on hmdp1/to_robot another local optimum (J = 0.2463
against 0.1640). Those two solves are asserted to be feasible local solutions, nothing more.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from pipeline.method.planner import Planner, RecedingHorizon
from pipeline.settings.config import build_settings
from tests.fidelity.fixtures import DATASETS, load, original_posterior
from tests.pipeline.conftest import compose_plain

BLOCKS = {"CA": "ca", "CA_SI_omega_0.6": "casi_06", "CA_SI_omega_0.3": "casi_03"}


def _planner(env: str, human: str, planner: str, profile: str) -> Planner:
    settings = build_settings(
        compose_plain([f"env={env}", f"human={human}", f"planner={planner}", f"fidelity={profile}"])
    )
    return Planner(settings.planner)


def _solve(tag: str, env: str, human: str, block: str, profile: str) -> tuple[Any, Any]:
    fixture = load(f"first_solve_{tag}")[block]
    state = fixture["initial_state"]
    planner = _planner(env, human, BLOCKS[block], profile)
    posterior = original_posterior(tag)
    result = planner.solve(
        np.array(state["pR"]),
        np.array(state["vR"]),
        np.array(state["pH"]),
        planner.gp.pack(posterior),
    )
    return fixture, result


@pytest.mark.parametrize(("tag", "env", "human"), DATASETS)
def test_human_free_initial_guess(tag: str, env: str, human: str) -> None:
    """The QP initial guess (no human constraint) equals the original's qpOASES answer."""
    fixture = load(f"first_solve_{tag}")["CA"]
    planner = _planner(env, human, "ca", "original")
    state = fixture["initial_state"]
    guess = planner.human_free_plan(np.array(state["pR"]), np.array(state["vR"]))
    np.testing.assert_allclose(
        guess.reshape(-1, 2), fixture["qp_initial_guess"]["us_1_T"], atol=2e-6
    )


#: First solves whose IPOPT path ends elsewhere than the original's (module docstring).
DIFFERENT_LOCAL_SOLUTION = {("hmdp1_indep_seed0", "CA"), ("hmdp1_move_to_seed60", "CA")}


@pytest.mark.parametrize(("tag", "env", "human"), DATASETS)
@pytest.mark.parametrize("block", sorted(BLOCKS))
def test_first_solve(tag: str, env: str, human: str, block: str) -> None:
    """Status (the original's own feasibility check) and, for a feasible plan, the controls."""
    fixture, result = _solve(tag, env, human, block, "original")
    if (tag, block) in DIFFERENT_LOCAL_SOLUTION:
        assert result.feasible and result.solver_status == "Solve_Succeeded"
        assert result.objective != pytest.approx(fixture["objective"], rel=1e-3)
        return
    assert result.feasible == (fixture["status"] == "Feasible"), result.violated
    np.testing.assert_allclose(result.control, fixture["us_1_T"], atol=1e-4)
    np.testing.assert_allclose(result.robot_position, fixture["pRs_1_T"], atol=1e-4)
    assert result.objective == pytest.approx(fixture["objective"], rel=1e-6)


#: The original's row names (first_solve fixtures) -> ours (pipeline.method.planner).
_ROW_NAMES = {
    "u_bd_i=0_dim=1": "control[t=1,y]",
    "pR_dyn_t-1_vs_t0_dim=1": "dynamics_position[t=1,y]",
    "vR_dyn_t-1_vs_t0_dim=1": "dynamics_velocity[t=1,y]",
}


@pytest.mark.parametrize(("tag", "env", "human"), DATASETS)
@pytest.mark.parametrize("block", sorted(BLOCKS))
def test_original_verdict_at_the_original_solution(
    tag: str, env: str, human: str, block: str
) -> None:
    """At the original's own solution, our rows give the original's verdict and names."""
    fixture = load(f"first_solve_{tag}")[block]
    state = fixture["initial_state"]
    planner = _planner(env, human, BLOCKS[block], "original")
    violated, _ = planner.violations_at(
        np.array(fixture["solution_x"]),
        np.array(state["pR"]),
        np.array(state["vR"]),
        np.array(state["pH"]),
        planner.gp.pack(original_posterior(tag)),
    )
    expected = fixture["violated_lower_bounds"] + fixture["violated_upper_bounds"]
    assert sorted(violated) == sorted(_ROW_NAMES[name] for name in expected)


def test_infeasible_control_is_executed_under_the_original_fallback() -> None:
    """ORIGINAL 6.6: with no stored plan, the original executes the infeasible solution's
    first control (here beyond the +-0.03 bound); the corrected fallback stops (S11.4)."""
    fixture = load("first_solve_hmdp1_indep_seed0")["CA"]
    assert fixture["status"] == "Infeasible; safe_policy"
    n_u = 8
    control = np.array(fixture["solution_x"][2 * n_u :]).reshape(2, 4).T
    np.testing.assert_allclose(control, fixture["us_1_T"], rtol=0, atol=1e-15)
    result = _infeasible_result(control)
    executed, status = RecedingHorizon(4, execute_infeasible=True).step(result)
    assert status == "stop"
    np.testing.assert_array_equal(executed, fixture["control_executed_by_run_script"])
    stopped, _ = RecedingHorizon(4).step(result)
    np.testing.assert_array_equal(stopped, [0.0, 0.0])


def _infeasible_result(control: np.ndarray) -> Any:
    from pipeline.method.planner import PlanResult

    zeros = np.zeros((4, 2))
    return PlanResult(
        feasible=False,
        solver_status="Infeasible_Problem_Detected",
        iterations=53,
        plan_time=0.0,
        control=control,
        robot_velocity=zeros,
        robot_position=zeros,
        position_ellipsoids=(),
        velocity_ellipsoids=(),
        violated=("control[t=1,y]",),
        max_violation=0.01,
    )


@pytest.mark.parametrize(("tag", "env", "human"), DATASETS)
def test_corrected_profile_finds_the_same_feasible_plans(tag: str, env: str, human: str) -> None:
    """The corrected profile's formulation (reduced NLP, rescaled surrogate, exact CA) reaches
    the same status and the same feasible CASI plans on the original's GP."""
    for block in ("CA_SI_omega_0.6", "CA_SI_omega_0.3"):
        fixture, result = _solve(tag, env, human, block, "corrected")
        assert result.feasible == (fixture["status"] == "Feasible")
        if result.feasible:
            np.testing.assert_allclose(result.control, fixture["us_1_T"], atol=1e-4)
