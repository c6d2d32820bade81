"""make bench-solver's harness (pipeline.tools.bench_solver): in shadow mode the second backend
solves every NLP the trial solves and the trial is IPOPT's own; the harness leaves the planner
as it found it."""

from __future__ import annotations

from pipeline.loop.context import TrialContext
from pipeline.loop.trial import run_trial
from pipeline.method.planner import Planner
from pipeline.settings.compose import compose_settings
from pipeline.tools.bench_solver import itr_table, run, solve_table

ONE = {"envs": ("env1",), "humans": ("indep",), "planners": ("casi_06",)}


def test_shadow_solves_pair_every_solve_and_leave_the_trial_as_ipopt_makes_it() -> None:
    original = Planner._create_solver
    rows, trials = run("sqp_qpoases", "ipopt", 1, **ONE)
    assert Planner._create_solver is original  # restored after the block
    plain = run_trial(
        compose_settings(["env=env1", "human=indep", "planner=casi_06", "codegen.mode=off"]),
        context=TrialContext(),
    )
    assert trials == [{"env": "env1", "human": "indep", "planner": "casi_06", "trial": 0,
                       "n_itr": plain.summary.n_itr}]  # fmt: skip
    solves = sum(step.plan is not None for step in plain.steps)
    assert len(rows) >= solves > 0  # every step's solve was paired (the first plan too)
    table = solve_table(rows)
    assert table.loc["casi 0.6", "solves"] == len(rows)
    assert 0 <= table.loc["casi 0.6", "differ_1e6"] <= 1 and table.loc["casi 0.6", "ipopt_ms"] > 0
    same = itr_table(trials, trials)
    assert same.loc["casi_06", "changed"] == 0 and same.loc["casi_06", "p"] == 1.0
