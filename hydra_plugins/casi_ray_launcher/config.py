"""Registers the ``ray_cluster`` launcher in Hydra's ConfigStore (``hydra/launcher=ray_cluster``).

No ``from __future__ import annotations`` here: Hydra loads plugin modules in a way that
breaks dataclasses with string annotations.
"""

from dataclasses import dataclass, field
from typing import Any, Dict, Optional  # noqa: UP035  (OmegaConf reads these annotations)

from hydra.core.config_store import ConfigStore


@dataclass
class RayClusterLauncherConf:
    """Settings of :class:`hydra_plugins.casi_ray_launcher.launcher.RayClusterLauncher`.

    See docs/cluster.md for how to point a sweep at a cluster.
    """

    _target_: str = "hydra_plugins.casi_ray_launcher.launcher.RayClusterLauncher"
    # Address of the running cluster, as `ray.init(address=...)` takes it: "HOST:PORT" of the
    # head's GCS, "auto" (the cluster started on this machine with `ray start`) or
    # "ray://HOST:10001" (Ray Client, needs `ray[client]`). Never starts a cluster of its own.
    address: str = "${oc.env:RAY_ADDRESS,auto}"
    # CPUs reserved per trial: one trial is one single-threaded process (S9).
    num_cpus: float = 1.0
    # Retries of a task whose worker process died (node lost, out of memory). A trial that
    # raises is not retried: it is recorded as failed and the sweep goes on.
    max_retries: int = 1
    # Ray runtime environment of the tasks (e.g. {"working_dir": "."} to ship the code to a
    # cluster without the project installed). BLAS thread variables are always set to 1.
    runtime_env: Optional[Dict[str, Any]] = None  # noqa: UP006, UP045
    # Forward the workers' stdout/stderr (warnings of the trials) to the driver's console.
    log_to_driver: bool = True
    # Further keyword arguments of `ray.init` (e.g. {namespace: casi}).
    init: Dict[str, Any] = field(default_factory=dict)  # noqa: UP006


ConfigStore.instance().store(
    group="hydra/launcher", name="ray_cluster", node=RayClusterLauncherConf, provider="casi-repro"
)
