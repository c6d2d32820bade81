"""Paired, planner-independent trial seeds (S1.5).

The seed of a trial is a stable function of (base seed, environment, behaviour, trial) and of
nothing else: not the planner, not the Hydra job number, not the order in which trials run. The
three planners of a condition therefore see the same initial dataset and the same noise stream,
which is what pairs them for the signed-rank tests (S10).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

#: Bytes of the SHA-256 digest kept as the integer seed (fits numpy's SeedSequence entropy).
_SEED_BYTES = 8


def trial_seed(base_seed: int, env: str, human: str, trial: int) -> int:
    """Return the stable integer seed of one trial (S1.5).

    Parameters
    ----------
    base_seed : int
        The study's base seed (config key ``seed``).
    env, human : str
        Environment and behaviour names (config keys ``env.name``, ``human.name``).
    trial : int
        Trial index, 0-based.

    Returns
    -------
    int
        A non-negative 64-bit integer, identical on every machine and Python version
        (SHA-256 of the UTF-8 key; never Python's salted ``hash()``).
    """
    key = f"{int(base_seed)}/{env}/{human}/{int(trial)}".encode()
    return int.from_bytes(hashlib.sha256(key).digest()[:_SEED_BYTES], "big")


@dataclass(frozen=True)
class TrialGenerators:
    """Independent random streams of one trial, all spawned from its seed (S1.5).

    Attributes
    ----------
    dataset : numpy.random.Generator
        Noise of the initial non-interactive rollouts (S2.5).
    world : numpy.random.Generator
        Noise of the closed-loop world (S2.4). It draws the same number of values per step
        whatever the planner does, so paired trials share the noise of every step.
    """

    dataset: np.random.Generator
    world: np.random.Generator


def trial_generators(seed: int) -> TrialGenerators:
    """Spawn the trial's generators from its seed; no global RNG is ever used."""
    dataset_seq, world_seq = np.random.SeedSequence(seed).spawn(2)
    return TrialGenerators(
        dataset=np.random.Generator(np.random.PCG64(dataset_seq)),
        world=np.random.Generator(np.random.PCG64(world_seq)),
    )
