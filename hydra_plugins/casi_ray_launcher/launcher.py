"""Run the sweep's jobs as Ray tasks on a running Ray cluster (``hydra/launcher=ray_cluster``).

Hydra's own Ray launcher (``hydra-ray-launcher`` 1.2.2) cannot be installed beside our pinned
set: it requires ``cloudpickle<3`` and ``joblib`` 1.6 (the local launcher's engine) requires
``cloudpickle>=3.0`` (see docs/cluster.md). This launcher does the part the study needs: it
connects to an existing cluster (it never starts one), submits one task per job, and returns
Hydra's :class:`~hydra.core.utils.JobReturn` per job in order.

Each task composes its job's config on the worker (as the joblib launcher does), changes to the
driver's working directory so that relative paths such as ``results/paper`` mean the same thing
as on the driver (the results folder must be on a file system every node sees), and runs the
task function with Hydra's ``run_job``. A task whose worker dies is retried ``max_retries``
times and then reported as a failed job; the other jobs go on. Interrupting the driver cancels
the tasks of the batch that have not finished.
"""

import ipaddress
import logging
import os
import socket
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

log = logging.getLogger(__name__)

#: Thread-count variables set to 1 in every task: parallelism comes from the tasks (S9).
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Seconds to wait for the head's port to answer; `ray.init` itself retries for ever.
CONNECT_TIMEOUT_S = 10.0


#: Ray's switch between "this machine is 127.0.0.1" (``0``) and "this machine is its outward
#: address" (the default on Linux). The driver and the head must agree, or the driver looks for
#: its node at the other address and retries for 10 minutes.
CLUSTER_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
#: The token file of Ray's token authentication (else ``~/.ray/auth_token``).
TOKEN_PATH = "RAY_AUTH_TOKEN_PATH"
_FALSE = ("0", "false", "no", "off")
_LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost")


def _is_loopback(host: str) -> bool:
    host = host.strip("[]").lower()
    if host in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def redirect_problem(address: str, environ: Mapping[str, str], platform: str) -> str | None:
    """Why ``ray.init(address=...)`` would hang redirected to another address, or None.

    Ray names the driver's own node by ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER``: ``0`` makes it
    127.0.0.1, anything else its outward address (the default on Linux; on macOS and Windows
    the default is ``0``). A head started on 127.0.0.1 (the single-machine example of
    docs/cluster.md) is only found by a driver that says ``0`` too; a driver that says ``0``
    finds no node behind any other address. In either mismatch ``ray.init`` does not fail: it
    retries for 10 minutes. Pure: the decision of :meth:`RayClusterLauncher._connect`.

    Parameters
    ----------
    address : str
        ``hydra.launcher.address`` (``HOST:PORT``, ``auto`` or ``ray://...``).
    environ : Mapping
        The driver's environment.
    platform : str
        ``sys.platform``.

    Returns
    -------
    str or None
        The refusal, naming the variable(s) to set, or None when nothing is wrong that can be
        seen before connecting (``auto`` and ``ray://`` addresses are left to Ray).
    """
    token = environ.get(TOKEN_PATH)
    if token and not Path(token).is_file():
        return (
            f"{TOKEN_PATH}={token} names no file: this shell cannot authenticate to the cluster "
            f"(export the {TOKEN_PATH} the head was started with, docs/cluster.md)"
        )
    if address == "auto" or "://" in address or ":" not in address:
        return None
    host = address.rpartition(":")[0]
    default = "0" if platform in ("darwin", "win32") else "1"
    value = environ.get(CLUSTER_SWITCH)
    local_only = (value if value is not None else default).strip().lower() in _FALSE
    shown = f"{CLUSTER_SWITCH}={value}" if value is not None else f"{CLUSTER_SWITCH} unset"
    if _is_loopback(host) and not local_only:
        return (
            f"hydra.launcher.address={address} is this machine's loopback, but {shown}: Ray would "
            "take this machine for its outward address, find no node there and retry for 10 "
            f"minutes. Export {CLUSTER_SWITCH}=0 in this shell too, as in the shell that started "
            "the head (docs/cluster.md). No trial was started."
        )
    if not _is_loopback(host) and local_only:
        return (
            f"hydra.launcher.address={address} is not a loopback address, but {shown}: Ray would "
            "take this machine for 127.0.0.1, find no node of that cluster there and retry for "
            f"10 minutes. Unset {CLUSTER_SWITCH} in this shell (docs/cluster.md). No trial was "
            "started."
        )
    return None


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Fail fast, naming the address, if a ``HOST:PORT`` cluster address does not answer.

    ``ray.init(address="HOST:PORT")`` keeps retrying a head that is not there, so a typo in the
    address would hang the sweep. ``"auto"`` and ``"ray://..."`` addresses are left to Ray,
    which fails quickly on them.

    Raises
    ------
    ConnectionError
        Nothing accepts a TCP connection at the address within ``timeout`` seconds.
    """
    if address == "auto" or "://" in address or ":" not in address:
        return
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as error:
        raise ConnectionError(
            f"no Ray cluster answers at hydra.launcher.address={address} ({error}); start one "
            "with `ray start --head` or set RAY_ADDRESS (docs/cluster.md). No trial was started."
        ) from error


def execute_job(
    idx: int,
    overrides: Sequence[str],
    hydra_context: HydraContext,
    config: DictConfig,
    task_function: TaskFunction,
    singleton_state: dict[Any, Any],
    cwd: str,
) -> JobReturn:
    """Compose and run one job inside a Ray worker; restores the worker's state afterwards."""
    setup_globals()
    Singleton.set_state(singleton_state)
    sweep_config = hydra_context.config_loader.load_sweep_config(config, list(overrides))
    with open_dict(sweep_config):
        sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
        sweep_config.hydra.job.num = idx
    HydraConfig.instance().set_config(sweep_config)
    previous = os.getcwd()
    if Path(cwd).is_dir():  # a shared file system: relative paths as on the driver
        os.chdir(cwd)
    try:
        return run_job(
            hydra_context=hydra_context,
            task_function=task_function,
            config=sweep_config,
            job_dir_key="hydra.sweep.dir",
            job_subdir_key="hydra.sweep.subdir",
        )
    finally:
        os.chdir(previous)


class RayClusterLauncher(Launcher):
    """Hydra launcher: one Ray task per job on the cluster at ``address``."""

    def __init__(
        self,
        address: str = "auto",
        num_cpus: float = 1.0,
        max_retries: int = 1,
        runtime_env: dict[str, Any] | None = None,
        log_to_driver: bool = True,
        init: dict[str, Any] | None = None,
    ) -> None:
        if not address:
            raise ValueError(
                "hydra.launcher.address is empty: set RAY_ADDRESS or "
                "hydra.launcher.address=HOST:PORT (see docs/cluster.md)"
            )
        if not num_cpus > 0:
            raise ValueError(f"hydra.launcher.num_cpus must be > 0, got {num_cpus}")
        self.address = address
        self.num_cpus = float(num_cpus)
        self.max_retries = int(max_retries)
        self.runtime_env = dict(runtime_env or {})
        self.log_to_driver = bool(log_to_driver)
        self.init_kwargs = dict(init or {})
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None
        self.task_function: TaskFunction | None = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        """Keep what :meth:`launch` needs (called once by Hydra)."""
        self.config = config
        self.hydra_context = hydra_context
        self.task_function = task_function

    # ------------------------------------------------------------------ cluster

    def _connect(self) -> Any:
        import ray  # lazy: plugin discovery must stay fast and work without the extra

        if not ray.is_initialized():
            env_vars = {**SINGLE_THREAD_ENV, **dict(self.runtime_env.get("env_vars", {}))}
            runtime_env = {**self.runtime_env, "env_vars": env_vars}
            log.info("connecting to the Ray cluster at %s", self.address)
            problem = redirect_problem(self.address, os.environ, sys.platform)
            if problem is not None:  # ray.init would retry for 10 minutes, not fail
                raise ConnectionError(problem)
            check_reachable(self.address)
            ray.init(
                address=self.address,
                runtime_env=runtime_env,
                log_to_driver=self.log_to_driver,
                logging_level=logging.WARNING,
                **self.init_kwargs,
            )
        return ray

    def n_workers(self) -> int:
        """Trials the cluster runs at once: its CPUs divided by ``num_cpus`` (connects)."""
        ray = self._connect()
        cpus = float(ray.cluster_resources().get("CPU", 0.0))
        return max(1, int(cpus // self.num_cpus))

    # ------------------------------------------------------------------ jobs

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        """Run the jobs as Ray tasks; return their results in job order."""
        assert self.config is not None and self.hydra_context is not None
        assert self.task_function is not None
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        ray = self._connect()
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)

        remote = ray.remote(num_cpus=self.num_cpus, max_retries=self.max_retries)(execute_job)
        # Shared arguments go to the object store once per batch, not once per task.
        context_ref = ray.put(self.hydra_context)
        config_ref = ray.put(self.config)
        task_ref = ray.put(self.task_function)
        state_ref = ray.put(Singleton.get_state())
        cwd = os.getcwd()
        refs = []
        for i, overrides in enumerate(job_overrides):
            log.info("\t#%d : %s", initial_job_idx + i, " ".join(overrides))
            refs.append(
                remote.remote(
                    initial_job_idx + i,
                    list(overrides),
                    context_ref,
                    config_ref,
                    task_ref,
                    state_ref,
                    cwd,
                )
            )
        results: list[JobReturn] = []
        try:
            for overrides, ref in zip(job_overrides, refs, strict=True):
                results.append(self._result(ray, ref, overrides))
        except BaseException:  # interrupted: do not leave the batch running on the cluster
            for ref in refs[len(results) :]:
                ray.cancel(ref, force=True)
            raise
        return results

    def _result(self, ray: Any, ref: Any, overrides: Sequence[str]) -> JobReturn:
        try:
            value = ray.get(ref)
        except ray.exceptions.RayError as error:
            # The worker died or the task could not run: a failed job, not a failed sweep.
            log.warning("job %s did not finish on the cluster: %s", " ".join(overrides), error)
            failed = JobReturn(overrides=list(overrides), status=JobStatus.FAILED)
            failed.return_value = error
            return failed
        if not isinstance(value, JobReturn):
            raise TypeError(f"a Ray task returned {type(value).__name__}, not a JobReturn")
        return value


__all__ = ["RayClusterLauncher", "check_reachable", "execute_job", "redirect_problem"]
