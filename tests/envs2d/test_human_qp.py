"""The human's QP, solved exactly (S2.3)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from envs2d.behaviour import CostWeights, HumanBehaviour
from envs2d.human_qp import HumanQPError, HumanQPParams, solve_human_qp
from envs2d.mdp import Policy
from envs2d.reference import Reference, reference_trajectory

MASS = 0.5
STEP = 0.1


def _full_qp(
    weights: CostWeights, target: np.ndarray, p0: float, v0: float, robot: float
) -> tuple[np.ndarray, np.ndarray]:
    """One axis of S2.3 in the variables z = [p_1..p_N, v_1..v_N, u_1..u_N] with the dynamics as
    equality constraints: the cost matrices and constraints, written independently of the
    eliminated formulation under test."""
    n = target.size
    hessian = np.zeros((3 * n, 3 * n))
    linear = np.zeros(3 * n)
    hessian[:n, :n] = weights.position * np.eye(n)
    hessian[n : 2 * n, n : 2 * n] = weights.velocity_damping * np.eye(n)
    hessian[2 * n :, 2 * n :] = weights.control_effort * np.eye(n)
    linear[:n] = -(weights.tracking * target + weights.robot_distance * robot)
    rows, rhs = [], []
    for k in range(n):
        velocity_row = np.zeros(3 * n)  # v_k - v_{k-1} - D u_k / m = 0
        velocity_row[n + k] = 1.0
        velocity_row[2 * n + k] = -STEP / MASS
        position_row = np.zeros(3 * n)  # p_k - p_{k-1} - D v_k = 0
        position_row[k] = 1.0
        position_row[n + k] = -STEP
        if k > 0:
            velocity_row[n + k - 1] = -1.0
            position_row[k - 1] = -1.0
        rows += [velocity_row, position_row]
        rhs += [v0 if k == 0 else 0.0, p0 if k == 0 else 0.0]
    terminal = np.zeros(3 * n)
    terminal[2 * n - 1] = 1.0  # v_N = 0
    rows.append(terminal)
    rhs.append(0.0)
    constraints = np.array(rows)
    m = constraints.shape[0]
    kkt = np.block([[2 * hessian, constraints.T], [constraints, np.zeros((m, m))]])
    solution = np.linalg.solve(kkt, np.concatenate([-2 * linear, rhs]))
    return solution[: 3 * n], (hessian, linear, constraints, np.array(rhs))


@pytest.fixture(scope="module")
def reference(policies: dict[str, Policy]) -> Reference:
    return reference_trajectory(policies["env1"], (0.31, 0.01))


@pytest.mark.parametrize("name", ["indep", "to_robot", "away_robot"])
def test_matches_full_kkt_solve(
    name: str, behaviours: dict[str, HumanBehaviour], reference: Reference
) -> None:
    weights = behaviours[name].weights()
    p0, v0, robot = np.array([0.31, 0.01]), np.array([0.05, -0.02]), np.array([0.4, 0.0])
    plan = solve_human_qp(weights, reference, p0, v0, robot, MASS)
    n = plan.horizon
    assert n == round(reference.duration / STEP)
    target = reference(STEP * np.arange(1, n + 1))
    for axis in range(2):
        z, _ = _full_qp(weights, target[:, axis], p0[axis], v0[axis], robot[axis])
        np.testing.assert_allclose(plan.positions[:, axis], z[:n], atol=1e-9)
        np.testing.assert_allclose(plan.velocities[:, axis], z[n : 2 * n], atol=1e-9)
        np.testing.assert_allclose(plan.controls[:, axis], z[2 * n :], atol=1e-7)


def test_matches_generic_solver(
    behaviours: dict[str, HumanBehaviour], policies: dict[str, Policy]
) -> None:
    # A short reference (N = 15) keeps the generic solver fast.
    reference = reference_trajectory(policies["env1"], (0.36, 0.52))
    weights = behaviours["to_robot"].weights()
    p0, v0, robot = 0.36, 0.02, 0.4
    plan = solve_human_qp(weights, reference, (p0, 0.52), (v0, 0.0), (robot, 0.0), MASS)
    n = plan.horizon
    assert n == 15
    target = reference(STEP * np.arange(1, n + 1))[:, 0]
    _, (hessian, linear, constraints, rhs) = _full_qp(weights, target, p0, v0, robot)
    result = scipy.optimize.minimize(
        lambda z: z @ hessian @ z + 2 * linear @ z,
        np.zeros(3 * n),
        jac=lambda z: 2 * hessian @ z + 2 * linear,
        constraints=[
            {"type": "eq", "fun": lambda z: constraints @ z - rhs, "jac": lambda z: constraints}
        ],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )
    assert result.success
    np.testing.assert_allclose(plan.positions[:, 0], result.x[:n], atol=1e-6)
    exact = np.concatenate([plan.positions[:, 0], plan.velocities[:, 0], plan.controls[:, 0]])
    cost = lambda z: z @ hessian @ z + 2 * linear @ z  # noqa: E731
    assert cost(exact) <= cost(result.x) + 1e-12


def test_dynamics_terminal_rest_and_stationarity(
    behaviours: dict[str, HumanBehaviour], reference: Reference
) -> None:
    weights = behaviours["away_robot"].weights()
    p0, v0, robot = np.array([0.31, 0.01]), np.array([-0.03, 0.04]), np.array([0.4, 0.0])
    plan = solve_human_qp(weights, reference, p0, v0, robot, MASS)
    velocities = np.vstack([v0, plan.velocities])
    positions = np.vstack([p0, plan.positions])
    np.testing.assert_allclose(np.diff(velocities, axis=0), STEP * plan.controls / MASS, atol=1e-12)
    np.testing.assert_allclose(np.diff(positions, axis=0), STEP * plan.velocities, atol=1e-12)
    np.testing.assert_allclose(plan.velocities[-1], 0.0, atol=1e-12)
    # KKT stationarity of the full problem: grad f + A^T lambda = 0 has a solution lambda.
    target = reference(STEP * np.arange(1, plan.horizon + 1))
    for axis in range(2):
        _, (hessian, linear, constraints, _) = _full_qp(
            weights, target[:, axis], p0[axis], v0[axis], robot[axis]
        )
        z = np.concatenate(
            [plan.positions[:, axis], plan.velocities[:, axis], plan.controls[:, axis]]
        )
        gradient = 2 * hessian @ z + 2 * linear
        multipliers, *_ = np.linalg.lstsq(constraints.T, -gradient, rcond=None)
        np.testing.assert_allclose(constraints.T @ multipliers, -gradient, atol=1e-9)


def test_horizon_and_applied_controls(
    behaviours: dict[str, HumanBehaviour], policies: dict[str, Policy]
) -> None:
    at_goal = reference_trajectory(policies["env1"], (0.3, 0.5))
    plan = solve_human_qp(
        behaviours["indep"].weights(), at_goal, (0.3, 0.5), (0, 0), (0.4, 0), MASS
    )
    assert plan.horizon == HumanQPParams().min_horizon == 15
    assert plan.applied_controls.shape == (10, 2)
    np.testing.assert_allclose(plan.controls, 0.0, atol=1e-9)  # at rest on its goal


def test_not_strictly_convex_raises(reference: Reference) -> None:
    weights = CostWeights(
        tracking=1.0, robot_distance=-1.5, control_effort=1e-4, velocity_damping=0
    )
    with pytest.raises(HumanQPError, match="not strictly convex"):
        solve_human_qp(weights, reference, (0.3, 0.0), (0, 0), (0.4, 0.0), MASS)


def _generic_bounded_solution(
    problem: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], n: int, lo: float, hi: float
) -> tuple[np.ndarray, float]:
    """SLSQP on the full formulation with ``lo <= p_k <= hi``: the solution and its cost."""
    hessian, linear, constraints, rhs = problem

    def cost(z: np.ndarray) -> float:
        return float(z @ hessian @ z + 2 * linear @ z)

    result = scipy.optimize.minimize(
        cost,
        np.zeros(3 * n),
        jac=lambda z: 2 * hessian @ z + 2 * linear,
        constraints=[
            {"type": "eq", "fun": lambda z: constraints @ z - rhs, "jac": lambda z: constraints},
            {"type": "ineq", "fun": lambda z: np.concatenate([z[:n] - lo, hi - z[:n]])},
        ],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 1000},
    )
    assert result.success
    return result.x, cost(result.x)


@pytest.mark.parametrize("box", [(-0.125, 0.56), (0.32, 0.625)])
def test_position_box_matches_generic_solver(
    behaviours: dict[str, HumanBehaviour], policies: dict[str, Policy], box: tuple[float, float]
) -> None:
    """With bounds that bind (the plan wants to leave the box), the active-set solve equals a
    generic constrained solver on the full formulation, and every planned position is inside."""
    reference = reference_trajectory(policies["env1"], (0.36, 0.52))
    weights = behaviours["away_robot"].weights()  # pushed away from the robot, toward the wall
    p0, v0 = np.array([0.36, 0.52]), np.array([0.0, 0.3])
    params = HumanQPParams(position_box=box)
    free = solve_human_qp(weights, reference, p0, v0, (0.4, 0.0), MASS)
    bounded = solve_human_qp(weights, reference, p0, v0, (0.4, 0.0), MASS, params)
    assert free.positions.max() > box[1] or free.positions.min() < box[0]  # the box binds
    lo, hi = box
    assert bounded.positions.min() >= lo - 1e-12 and bounded.positions.max() <= hi + 1e-12
    n = bounded.horizon
    target = reference(STEP * np.arange(1, n + 1))
    for axis in range(2):
        _, problem = _full_qp(
            weights, target[:, axis], p0[axis], v0[axis], 0.4 if axis == 0 else 0.0
        )
        generic, generic_cost = _generic_bounded_solution(problem, n, lo, hi)
        exact = np.concatenate(
            [bounded.positions[:, axis], bounded.velocities[:, axis], bounded.controls[:, axis]]
        )
        hessian, linear = problem[0], problem[1]
        assert exact @ hessian @ exact + 2 * linear @ exact <= generic_cost + 1e-10
        np.testing.assert_allclose(bounded.positions[:, axis], generic[:n], atol=1e-5)
    assert bounded.velocities[-1] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_position_box_that_does_not_bind_changes_nothing(
    behaviours: dict[str, HumanBehaviour], reference: Reference
) -> None:
    weights = behaviours["indep"].weights()
    args = (weights, reference, (0.31, 0.01), (0.05, -0.02), (0.4, 0.0), MASS)
    free = solve_human_qp(*args)
    bounded = solve_human_qp(*args, HumanQPParams(position_box=(-0.125, 0.625)))
    np.testing.assert_array_equal(free.controls, bounded.controls)
