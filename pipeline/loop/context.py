"""What the trials of one owner share: built planners, initial models and human policies.

Building a planner takes a fraction of a second per GP buffer size (S6.1: build once, reuse),
and the three planners of one (env, behaviour, trial) get the same initial dataset and fit
(S1.5). A :class:`TrialContext` keeps both for the trials run with it. Whoever runs trials owns
one: :func:`pipeline.campaign.runner.run_chunk` for a chunk, the entry point
(:mod:`pipeline.run`) for every job of its worker process, :mod:`pipeline.tools.bench` for the
benchmark; :func:`pipeline.loop.trial.run_trial` makes a fresh one when given none. Sharing a
context changes no number a trial computes (tests/pipeline/test_trial.py).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

from envs2d.grid import Grid
from envs2d.mdp import Policy
from pipeline.loop.initial import (
    InitialModel,
    compute_initial_model,
    initial_model_key,
    trial_policy,
)
from pipeline.method.codegen import CodegenOptions
from pipeline.method.planner import Planner, PlannerSpec
from pipeline.settings.config import TrialSettings

#: Initial models kept: a chunk runs the planners of one trial back to back.
INITIAL_MODELS_KEPT = 8
#: Human policies kept (one per environment and MDP setting).
POLICIES_KEPT = 32

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class _Recent(Generic[K, V]):
    """At most ``kept`` values, the least recently used dropped first."""

    def __init__(self, kept: int) -> None:
        self.kept = kept
        self._values: OrderedDict[K, V] = OrderedDict()

    def get(self, key: K, compute: Callable[[], V]) -> V:
        """The value of ``key``, computed (and kept) if it is not there."""
        value = self._values.get(key)
        if value is None:
            value = compute()
            self._values[key] = value
            while len(self._values) > self.kept:
                self._values.popitem(last=False)
        else:
            self._values.move_to_end(key)
        return value

    def __len__(self) -> int:
        return len(self._values)


class TrialContext:
    """Built planners, initial models and human policies shared by the trials run with it.

    Planners are kept by the text of their spec, all of them (one per planner kind and GP
    buffer size a trial reaches); initial models and policies are bounded
    (:data:`INITIAL_MODELS_KEPT`, :data:`POLICIES_KEPT`), the least recently used dropped first.
    """

    def __init__(self) -> None:
        self._planners: dict[str, Planner] = {}
        self._initial_models: _Recent[str, InitialModel] = _Recent(INITIAL_MODELS_KEPT)
        self._policies: _Recent[Hashable, Policy] = _Recent(POLICIES_KEPT)

    def planner_for(self, spec: PlannerSpec, codegen: CodegenOptions | None = None) -> Planner:
        """The planner of ``spec``, built on first use (S6.1: build once, reuse)."""
        key = repr((spec, codegen))  # specs hold dicts: unhashable
        if key not in self._planners:
            self._planners[key] = Planner(spec, codegen)
        return self._planners[key]

    def built_planners(self) -> list[Planner]:
        """The planners built so far (for the benchmark's build times)."""
        return [self._planners[k] for k in sorted(self._planners)]

    def policy(self, settings: TrialSettings) -> Policy:
        """The human's MDP policy in the trial's environment (S2.1), solved once."""
        key = (settings.environment, Grid(settings.world.grid), settings.world.mdp)
        return self._policies.get(key, lambda: trial_policy(settings))

    def initial_model(self, settings: TrialSettings) -> InitialModel:
        """The trial's initial model, computed once per :func:`initial_model_key`.

        The three planners of one (env, behaviour, trial) get the same dataset and fit (S1.5),
        so the second and third reuse the first's instead of collecting and fitting again; the
        result is identical to :func:`compute_initial_model` (tests/pipeline/test_trial.py).
        """
        return self._initial_models.get(
            initial_model_key(settings),
            lambda: compute_initial_model(settings, self.policy(settings)),
        )

    @property
    def n_initial_models(self) -> int:
        """Initial models kept now (at most :data:`INITIAL_MODELS_KEPT`)."""
        return len(self._initial_models)
