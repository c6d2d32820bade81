"""Loading the original implementation's numbers (tests/fidelity/data, described in its README)."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.method.gp import GPY_INFERENCE_JITTER, GPHyperparameters, GPPosterior, PosteriorJitter

DATA = Path(__file__).parent / "data"

#: The three datasets of the fixtures: (tag, our env, our behaviour).
DATASETS = (
    ("hmdp1_indep_seed0", "env1", "indep"),
    ("hmdp1_move_to_seed60", "env1", "to_robot"),
    ("hmdp2_avoid_seed30", "env2", "away_robot"),
)
TAGS = tuple(tag for tag, _, _ in DATASETS)

#: The original's noise_diag (the 1e-5 added to the fitted noise, and again after updates).
NOISE_DIAG = 1e-5


@cache
def load(name: str) -> dict[str, Any]:
    """One fixture file, parsed."""
    with (DATA / f"{name}.json").open() as handle:
        data: dict[str, Any] = json.load(handle)
    return data


def dataset(tag: str) -> tuple[np.ndarray, np.ndarray]:
    """The original's initial dataset ``(Z, Y)`` of ``tag``."""
    d = load(f"initial_dataset_{tag}")
    return np.array(d["Z"]), np.array(d["Y"])


def original_hyperparameters(tag: str) -> GPHyperparameters:
    """The original's fitted hyper-parameters (noise already fixed at optimum + 1e-5)."""
    outputs = load(f"gp_fit_{tag}")["hyperparameters"]
    return GPHyperparameters(
        signal_variance=np.array([o["signal_variance"] for o in outputs]),
        lengthscales=np.array([o["lengthscales"] for o in outputs]),
        noise_variance=np.array([o["noise_variance_fixed"] for o in outputs]),
    )


#: The original's posterior jitter (ORIGINAL 3): GPy's 1e-8 in both factors after the fit,
#: its own 1e-5 more in the variance's after every update.
ORIGINAL_JITTER = PosteriorJitter(GPY_INFERENCE_JITTER, GPY_INFERENCE_JITTER, NOISE_DIAG)


def original_posterior(tag: str) -> GPPosterior:
    """The posterior the original's MPC embeds right after the fit, rebuilt by
    pipeline.method.gp."""
    z, y = dataset(tag)
    return GPPosterior(z, y, original_hyperparameters(tag), jitter=ORIGINAL_JITTER)


def relative_error(actual: np.ndarray, expected: np.ndarray) -> float:
    """``max |actual - expected| / max |expected|`` (scale-relative, robust to zero entries)."""
    expected = np.asarray(expected, dtype=float)
    return float(np.max(np.abs(np.asarray(actual) - expected)) / np.max(np.abs(expected)))
