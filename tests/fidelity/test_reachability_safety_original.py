"""Ellipsoids and safety constraint values against the original's, for the fixtures' fixed plan.

Under the original profile (power-iteration radius, CA jitter) every number is the original's to
1e-8; under the corrected profile the only difference is the one S11.5 predicts: the exact
``lambda_max`` (the fixtures' ``NOT_ORIGINAL_exact_lambda_max_variant``, which is the original's
code with that one helper swapped).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pytest

from pipeline.method.ellipsoids import ReachabilityParams, predict_horizon, to_numpy
from pipeline.method.gp import GPPosterior
from pipeline.method.safety import (
    SafetyParams,
    ca_constraint,
    si_constraints,
    surrogate_constraints,
)
from tests.fidelity.fixtures import TAGS, load, original_posterior, relative_error

ORIGINAL = ReachabilityParams(
    radius="power_iteration", power_iterations=8, minkowski_sum="original"
)
CORRECTED = ReachabilityParams()


def _gp_eval(posterior: GPPosterior) -> Any:
    def evaluate(z: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        point = to_numpy(z)
        return posterior.mean(point), posterior.std(point), posterior.mean_jacobian(point)[:, :2]

    return evaluate


def _prediction(tag: str, params: ReachabilityParams) -> dict[str, np.ndarray]:
    fixture = load(f"reachability_{tag}")
    inputs = fixture["inputs"]
    plan = np.vstack([inputs["pR0"], np.array(inputs["pR_plan_1_to_4"])[:3]])
    positions, velocities = predict_horizon(
        inputs["pH0"], plan, _gp_eval(original_posterior(tag)), params
    )
    return {
        "Ep_centres": np.array([e.numeric().centre for e in positions]),
        "Ep_shapes": np.array([e.numeric().shape for e in positions]),
        "Ev_centres": np.array([e.numeric().centre for e in velocities]),
        "Ev_shapes": np.array([e.numeric().shape for e in velocities]),
    }


@pytest.mark.parametrize("tag", TAGS)
def test_original_ellipsoids(tag: str) -> None:
    """E_p^1..4 and E_v^1..4 under the original profile equal the original's to 1e-8."""
    fixture = load(f"reachability_{tag}")
    ours = _prediction(tag, ORIGINAL)
    for name, value in ours.items():
        assert relative_error(value, np.array(fixture[name])) < 1e-8, name


@pytest.mark.parametrize("tag", TAGS)
def test_corrected_ellipsoids_differ_only_by_the_exact_radius(tag: str) -> None:
    """Corrected = the original with the exact lambda_max (S11.5) and the symmetric Minkowski
    guard (ORIGINAL 4.1), and nothing else."""
    fixture = load(f"reachability_{tag}")
    variant = fixture["NOT_ORIGINAL_exact_lambda_max_variant"]
    exact_radius_only = _prediction(tag, ReachabilityParams(minkowski_sum="original"))
    for name, value in exact_radius_only.items():
        assert relative_error(value, np.array(variant[name])) < 1e-8, name
    # The corrected Minkowski guard (1e-12 on both traces) moves the shapes a little more
    # (measured 2e-6 to 2e-5 relative; most where a trace is tiny, hmdp1/to_robot's x output).
    ours = _prediction(tag, CORRECTED)
    for name, value in ours.items():
        assert relative_error(value, np.array(variant[name])) < 1e-4, name
    # E^1 is diagonal: at the step E^1 -> E^2 the power iteration returns Q_11, which is
    # lambda_max unless Q_22 > Q_11; so E_p^2 differs from the original's iff Q_22 > Q_11 (the
    # later, non-diagonal shapes always differ a little: 8 iterations do not converge).
    q1 = np.array(fixture["Ep_shapes"][0])
    original_shape = np.array(fixture["Ep_shapes"][1])
    differs = relative_error(exact_radius_only["Ep_shapes"][1], original_shape) > 1e-7
    assert differs == (q1[1, 1] > q1[0, 0])
    later = relative_error(exact_radius_only["Ep_shapes"][2], np.array(fixture["Ep_shapes"][2]))
    assert later > 1e-8


@pytest.mark.parametrize("tag", TAGS)
def test_power_iteration_radius_steps(tag: str) -> None:
    """The power-iteration r^2 of every propagation step equals the original's."""
    from pipeline.method.ellipsoids import squared_radius, squared_radius_power_iteration

    for step in load(f"reachability_{tag}")["propagation_steps"]:
        shape = np.array(step["input_shape_Q"])
        power = to_numpy(squared_radius_power_iteration(shape, 8)).item()
        assert power == pytest.approx(step["r_sqr_power_iteration_original"], rel=1e-12)
        exact = to_numpy(squared_radius(shape)).item()
        # Our closed form is smoothed upwards by at most sqrt(EIGEN_SMOOTHING) / 2 = 5e-7.
        assert 0.0 <= exact - step["lambda_max_exact"] < 5e-7


def _safety_values(tag: str, omega: str, jitter: float) -> dict[str, list[Any]]:
    fixture = load(f"safety_{tag}")[omega]
    reach = load(f"reachability_{tag}")
    params = SafetyParams(omega_max=fixture["omega_max"])
    out: dict[str, list[Any]] = {"CA_d": [], "SI_eta_rows": [], "SI_zeta": []}
    for t, entry in enumerate(fixture["per_step"]):
        position = ca.DM(entry["pR"])
        e_p = (np.array(reach["Ep_centres"][t]), np.array(reach["Ep_shapes"][t]))
        e_v = (np.array(reach["Ev_centres"][t]), np.array(reach["Ev_shapes"][t]))
        from pipeline.method.ellipsoids import Ellipsoid

        c_ca = ca_constraint(position, Ellipsoid(*e_p), jitter)
        si = si_constraints(ca.DM(entry["vR_planner"]), Ellipsoid(*e_v), params.rho)
        zeta = surrogate_constraints(si, c_ca, params.theta1, params.theta2)
        out["CA_d"].append(to_numpy(c_ca).item() + 1.0)
        # Our rows are -x, -y, +x, +y (L = [-I; I]), as the original's.
        out["SI_eta_rows"].append(to_numpy(si))
        out["SI_zeta"].append(to_numpy(zeta))
    return out


@pytest.mark.parametrize("tag", TAGS)
@pytest.mark.parametrize("omega", ["omega_0.6", "omega_0.3"])
def test_original_constraint_values(tag: str, omega: str) -> None:
    """C_CA (with the original's 1e-9 on every entry of Q), C_SI rows and the surrogate."""
    fixture = load(f"safety_{tag}")[omega]
    ours = _safety_values(tag, omega, jitter=1e-9)
    for name in ("CA_d", "SI_eta_rows", "SI_zeta"):
        expected = np.array([entry[name] for entry in fixture["per_step"]])
        assert relative_error(np.array(ours[name]), expected) < 1e-8, name


def test_corrected_ca_value_differs_by_the_jitter_only() -> None:
    """Without the 1e-9 on Q the CA distance moves by ~1e-7 relative, no more."""
    fixture = load("safety_hmdp1_indep_seed0")["omega_0.6"]
    ours = _safety_values("hmdp1_indep_seed0", "omega_0.6", jitter=0.0)
    expected = np.array([entry["CA_d"] for entry in fixture["per_step"]])
    error = relative_error(np.array(ours["CA_d"]), expected)
    assert 1e-12 < error < 1e-5
