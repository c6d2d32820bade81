"""Hydra entry point: one trial per job (S7, S9).

    python -m pipeline.run env=env1 human=indep planner=casi_06 trial=0 results_dir=DIR
    python -m pipeline.run -m experiment=smoke

A trial whose ``ok`` record already exists for the same config is skipped (resume); a trial
that raises is recorded as ``failed`` and the sweep goes on.
"""

from __future__ import annotations

import os

# One BLAS/OpenMP thread per worker process: the parallelism comes from the workers (S9).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import dataclasses  # noqa: E402
import logging  # noqa: E402
from typing import Any, cast  # noqa: E402

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

import records  # noqa: E402
from pipeline import record as rec  # noqa: E402
from pipeline.config import TrialSettings, build_settings, group_sources  # noqa: E402
from pipeline.trial import execute  # noqa: E402

log = logging.getLogger(__name__)


def settings_from_hydra(cfg: DictConfig) -> TrialSettings:
    """Resolve the composed config and validate it (errors name the file, key and value)."""
    plain = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True))
    plain.pop("hydra", None)
    choices = HydraConfig.get().runtime.choices if HydraConfig.initialized() else None
    return build_settings(plain, group_sources(choices))


def run_one(settings: TrialSettings, skip_done: bool = True) -> dict[str, Any]:
    """Run a trial unless an ``ok`` record of the same config exists (and ``skip_done``)."""
    directory = rec.trial_dir(settings)
    if skip_done:
        found = records.check_trial(directory, settings.key)
        if found.state == "ok" and found.record is not None:
            if found.record.config_hash == records.config_hash(settings.config):
                return {"status": "skipped", "dir": str(directory)}
    record = execute(settings)
    out: dict[str, Any] = {"status": record.status, "dir": str(directory)}
    if record.summary is not None:
        out.update(dataclasses.asdict(record.summary))
    elif record.error is not None:
        out["error"] = record.error.message
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> dict[str, Any]:
    """Run the trial that ``cfg`` describes."""
    # hydra.sweeper.skip_done=false forces a rerun of finished trials (the sweeper's option).
    skip_done = True
    if HydraConfig.initialized():
        hydra_node = cast(DictConfig, HydraConfig.get())
        skip_done = bool(OmegaConf.select(hydra_node, "sweeper.skip_done", default=True))
    result = run_one(settings_from_hydra(cfg), skip_done)
    log.info("%s", result)
    return result


if __name__ == "__main__":
    main()
