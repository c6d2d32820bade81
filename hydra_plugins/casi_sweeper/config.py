"""Registers the ``trials`` sweeper in Hydra's ConfigStore (``hydra/sweeper=trials``).

No ``from __future__ import annotations`` here: Hydra loads plugin modules in a way that
breaks dataclasses with string annotations.
"""

from dataclasses import dataclass
from typing import Dict, Optional  # noqa: UP035  (OmegaConf reads these annotations)

from hydra.core.config_store import ConfigStore


@dataclass
class TrialSweeperConf:
    """Settings of :class:`hydra_plugins.casi_sweeper.sweeper.TrialSweeper`."""

    _target_: str = "hydra_plugins.casi_sweeper.sweeper.TrialSweeper"
    # Sweep axes, as in Hydra's basic sweeper (experiment files set them).
    params: Optional[Dict[str, str]] = None  # noqa: UP006, UP045
    # Trials handed to the launcher at once, as chunk jobs (None: all), with a progress line
    # after each batch; progress is also reported while the jobs run.
    max_batch_size: Optional[int] = None  # noqa: UP045
    # One job per chunk of trials (pipeline/campaign/chunks.py): the planners of one (env,
    # behaviour,
    # trial) run in one process and share the initial dataset and GP fit; false: one per trial.
    chunking: bool = True
    # Skip trials whose ok record exists for the same config (resume).
    skip_done: bool = True
    # Pre-flight only: validate every job, write the manifest, print what would run, run none.
    dry_run: bool = False
    # Let the sweep replace results computed with another config: the folder's manifest of
    # another experiment or shared config, and ok records of trials whose config changed
    # (which are then recomputed). Without it such a sweep refuses, naming the differing keys.
    overwrite: bool = False


ConfigStore.instance().store(
    group="hydra/sweeper", name="trials", node=TrialSweeperConf, provider="casi-repro"
)
