"""A trial's initial model: the initial dataset (S2.5) and the GP fitted on it (S3).

The model depends on the environment, behaviour, world, dataset and GP settings, the base seed
and the trial index, never on the planner (S1.5), so the planners of one (env, behaviour,
trial) can share it (:meth:`pipeline.loop.context.TrialContext.initial_model`).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import records
from envs2d.dataset import InitialDataset, initial_dataset
from envs2d.grid import Grid
from envs2d.mdp import Policy, solve_policy
from pipeline.loop.seeds import trial_generators, trial_seed
from pipeline.method.gp import GPHyperparameters, fit_hyperparameters, fit_hyperparameters_gpy
from pipeline.settings.config import TrialSettings

#: Config blocks that cannot change the initial dataset or the GP fit: the planner's own.
PLANNER_BLOCKS = frozenset({"planner"})


class InitialModel(NamedTuple):
    """The initial dataset (S2.5) and the GP hyper-parameters fitted on it (S3)."""

    data: InitialDataset
    hyperparameters: GPHyperparameters


def initial_model_key(settings: TrialSettings) -> str:
    """What the initial model of a trial depends on: its config without the planner block.

    The dataset and the fit depend on the environment, behaviour, world, dataset and GP
    settings, the base seed and the trial index, never on the planner (S1.5). The key is the
    hash of the whole config minus the planner block (and bookkeeping), a superset of those
    inputs: no input, present or added later, can be left out of it.
    """
    return records.config_hash(
        {k: v for k, v in settings.config.items() if k not in PLANNER_BLOCKS}
    )


def trial_policy(settings: TrialSettings) -> Policy:
    """The human's MDP policy in the trial's environment (S2.1), solved from scratch."""
    world_params = settings.world
    return solve_policy(Grid(world_params.grid), settings.environment, world_params.mdp)


def compute_initial_model(settings: TrialSettings, policy: Policy | None = None) -> InitialModel:
    """Collect the initial dataset (S2.5) and fit the GP on it (S3), from the trial's seed.

    Parameters
    ----------
    settings : TrialSettings
        The trial.
    policy : Policy, optional
        The human's policy in the trial's environment (:func:`trial_policy`, solved if not
        given).

    Returns
    -------
    InitialModel
        Its arrays are read-only: the model may be shared between trials.
    """
    key = settings.key
    generators = trial_generators(trial_seed(settings.base_seed, key.env, key.human, key.trial))
    data = initial_dataset(
        settings.environment,
        settings.behaviour,
        generators.dataset,
        settings.dataset,
        settings.world,
        trial_policy(settings) if policy is None else policy,
    )
    gp_settings = settings.gp
    fit = (
        fit_hyperparameters_gpy if settings.fidelity.is_original("gp_fit") else fit_hyperparameters
    )
    hyperparameters = fit(
        data.inputs,
        data.outputs,
        initial_signal_variance=gp_settings.initial_signal_variance,
        initial_lengthscale=gp_settings.initial_lengthscale,
        initial_noise_variance=gp_settings.initial_noise_variance,
        noise_jitter=gp_settings.noise_jitter,
    )
    fitted = [getattr(hyperparameters, f.name) for f in dataclasses.fields(hyperparameters)]
    for array in (data.inputs, data.outputs, *fitted):
        array.setflags(write=False)  # shared between trials: never modified in place
    return InitialModel(data, hyperparameters)
