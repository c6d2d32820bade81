"""The S5 / S8 safety constants of a record: collision distance, restitution, masses.

Read from the record's config where present (:data:`CONFIG_PATHS`), else the spec's values.
Shared by the audit (which judges collisions) and the compact form (which must keep every
sub-step closer than the collision distance).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.records import config_value

COLLISION_DISTANCE = 0.05
"""S8: collision when the human-robot distance is below this (m)."""
RESTITUTION = 1.0
"""S5: coefficient of restitution e."""
ROBOT_MASS = 1.0
"""S5: robot mass mR (kg)."""
HUMAN_MASS = 0.5
"""S5: human mass mH (kg)."""
REFERENCE_THRESHOLDS = (0.6, 0.3)
"""S1.4: the Omega_max values of the study; every planner's collisions are counted at both."""

CONFIG_PATHS: Mapping[str, tuple[str, ...]] = {
    "collision_distance": ("safety.collision_distance",),
    "restitution": ("safety.restitution", "safety.e"),
    "robot_mass": ("safety.robot_mass", "robot.mass"),
    "human_mass": ("safety.human_mass", "human.mass"),
}
"""Where in a record's config each safety parameter is looked up (first hit wins)."""
DEFAULTS: Mapping[str, float] = {
    "collision_distance": COLLISION_DISTANCE,
    "restitution": RESTITUTION,
    "robot_mass": ROBOT_MASS,
    "human_mass": HUMAN_MASS,
}


@dataclass(frozen=True)
class SafetyParameters:
    """The S5/S8 constants used to judge one record, and where each came from."""

    collision_distance: float
    restitution: float
    robot_mass: float
    human_mass: float
    sources: Mapping[str, str]

    def impact_potential(self, relative_speed: np.ndarray) -> np.ndarray:
        """``Omega = (e + 1) ||vR - vH|| / (1/mR + 1/mH)`` (S5) of relative speeds."""
        reduced = 1.0 / self.robot_mass + 1.0 / self.human_mass
        return (self.restitution + 1.0) * np.asarray(relative_speed, dtype=float) / reduced


def positive_number(text: str) -> float:
    """Command-line value of a threshold or distance (``--omega-max``, ``--margin``): a finite
    number > 0; anything else is a one-line usage error naming the option and the value."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def safety_parameters(config: Mapping[str, Any]) -> SafetyParameters:
    """Safety constants from a record's config, falling back to S5 / S8.

    Parameters
    ----------
    config
        The record's resolved config.

    Returns
    -------
    SafetyParameters
        Values and, per value, the config path or ``"default (S5/S8)"``.
    """
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    for name, paths in CONFIG_PATHS.items():
        values[name] = DEFAULTS[name]
        sources[name] = "default (S5/S8)"
        for dotted in paths:
            found = config_value(config, dotted)
            if isinstance(found, int | float) and not isinstance(found, bool):
                values[name] = float(found)
                sources[name] = f"config.{dotted}"
                break
    return SafetyParameters(**values, sources=sources)
