"""Planner speed benchmark over realistic closed-loop problems (S6.1 PlanTime); ``make bench``.

Runs a minimal closed loop (S7 a-c, e: plan with the true human position, receding-horizon
fallback of S6.2, one pymunk world step, GP update) for every planner kind over several
environments, behaviours and seeds, and prints per kind: NLP build time, first-solve time,
median / mean / p90 PlanTime (IPOPT wall time, CasADi ``t_wall_total``) and iterations, and the
share of feasible solves. Run with ``OMP_NUM_THREADS=1``. The real trial is
:func:`pipeline.trial.run_trial`; this loop only produces the problems the planner meets.
"""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from envs2d.dataset import initial_dataset
from envs2d.files import CONF_DIR, load_behaviour_file, load_environment_file
from envs2d.world import World
from pipeline.gp import GPPosterior, fit_hyperparameters
from pipeline.planner import Planner, PlannerSpec, RecedingHorizon
from pipeline.safety import SafetyParams

#: Planner kinds of S1.4: (safety definition, Omega_max).
KINDS: dict[str, tuple[str, float]] = {
    "ca": ("ca", 0.3),
    "casi_06": ("casi", 0.6),
    "casi_03": ("casi", 0.3),
}
#: (environment, behaviour) pairs benchmarked by default (S1.2, S1.3).
CONDITIONS: tuple[tuple[str, str], ...] = (
    ("env1", "indep"),
    ("env2", "to_robot"),
    ("env3", "away_robot"),
    ("env4", "indep"),
    ("env5", "to_robot"),
)
HUMAN_START = (0.3, 0.0)  # S2.5
PERCENTILE = 90.0
MS = 1e3


@dataclass
class KindStats:
    """Solve statistics of one planner kind."""

    build_time: float
    first_solve: float = float("nan")
    plan_times: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    feasible: list[bool] = field(default_factory=list)


def closed_loop(
    planner: Planner, env: str, human: str, seed: int, max_steps: int, stats: KindStats
) -> None:
    """One minimal trial (S7 a-c, e); appends every solve to ``stats``."""
    environment = load_environment_file(CONF_DIR / "env" / f"{env}.yaml")
    behaviour = load_behaviour_file(CONF_DIR / "human" / f"{human}.yaml")
    rng = np.random.default_rng(seed)
    inputs, outputs = initial_dataset(environment, behaviour, rng)
    posterior = GPPosterior(inputs, outputs, fit_hyperparameters(inputs, outputs))
    robot = planner.spec.robot
    world = World(environment, behaviour, rng)
    world.reset(HUMAN_START, (0.0, 0.0), robot.start, (0.0, 0.0))
    fallback = RecedingHorizon(robot.horizon)
    goal = np.asarray(robot.goal)
    for _ in range(max_steps):
        state = world.state
        if np.linalg.norm(state.robot_position - goal) < robot.goal_tolerance:
            return
        started = time.perf_counter()
        result = planner.solve(
            state.robot_position,
            state.robot_velocity,
            state.human_position,
            planner.gp.pack(posterior),
        )
        if np.isnan(stats.first_solve):
            stats.first_solve = time.perf_counter() - started
        stats.plan_times.append(result.plan_time)
        stats.iterations.append(result.iterations)
        stats.feasible.append(result.feasible)
        control, _ = fallback.step(result)
        world.step(state.robot_velocity + control)  # S6.2: vR + u for the whole step
        after = world.state
        posterior = posterior.with_data(
            np.concatenate([state.human_position, state.robot_position]),
            after.human_position - state.human_position,
        )


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the figures (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds per condition")
    parser.add_argument("--max-steps", type=int, default=30, help="steps per trial")
    args = parser.parse_args(argv)
    for kind, (safety, omega_max) in KINDS.items():
        planner = Planner(PlannerSpec(safety, SafetyParams(omega_max)))  # type: ignore[arg-type]
        stats = KindStats(build_time=planner.build_time)
        failed_fits = 0
        for env, human in CONDITIONS:
            for seed in range(args.seeds):
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", RuntimeWarning)
                        closed_loop(planner, env, human, seed, args.max_steps, stats)
                except (OverflowError, np.linalg.LinAlgError):
                    failed_fits += 1  # GP fit failure (reported, not a planner figure)
        times = np.asarray(stats.plan_times) * MS
        iterations = np.asarray(stats.iterations)
        print(
            f"{kind:8s} build {stats.build_time:.3f} s  first solve {stats.first_solve * MS:.1f} ms"
            f"  solves {times.size}  PlanTime median {np.median(times):.1f} mean {times.mean():.1f}"
            f" p90 {np.percentile(times, PERCENTILE):.1f} ms  iterations median"
            f" {np.median(iterations):.0f} mean {iterations.mean():.1f}"
            f" p90 {np.percentile(iterations, PERCENTILE):.0f}"
            f"  feasible {np.mean(stats.feasible):.1%}  skipped trials {failed_fits}",
            flush=True,
        )


if __name__ == "__main__":
    main()
