"""The cluster engines (S9; docs/cluster.md), for real on this machine.

* Ray: a Ray head started here on 127.0.0.1 (2 CPUs, token authentication, its own temp dir),
  and the tiny sweep sent to it with ``hydra/launcher=ray_cluster``.
* Slurm: the same submitit code path with submitit's local executor
  (``hydra/launcher=submitit_local``), and the ``slurm`` launcher config composed.
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import types
from collections.abc import Iterator
from pathlib import Path

import pytest

from hydra_plugins.casi_ray_launcher.launcher import RayClusterLauncher, redirect_problem
from pipeline.tools.bench_sweep import process_stats
from tests.pipeline.sweeping import TINY_KEYS, assert_all_ok, run_sweep, summary

RAY_START_TIMEOUT_S = 120
#: Environment of the head and of the drivers that connect to it. Ray's own switch
#: RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 makes every Ray process use and bind the loopback
#: address; without it Ray picks the machine's outward address even when told 127.0.0.1.
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _session_pids(session: int) -> list[int]:
    """Processes of one session: the ones the head's ``ray start`` made (and nothing else)."""
    return [
        pid
        for pid, _, fields in process_stats()
        if int(fields[3]) == session and pid != os.getpid()
    ]


def _stop_session(session: int, grace_s: float = 3.0) -> None:
    """SIGTERM, then SIGKILL, every process of the head's session, by id."""
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 5.0)):
        for pid in _session_pids(session):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        while _session_pids(session) and time.monotonic() < deadline:
            time.sleep(0.2)
        if not _session_pids(session):
            return


@pytest.fixture(scope="module")
def ray_head() -> Iterator[dict[str, str]]:
    """A Ray head on 127.0.0.1 with 2 CPUs; yields the environment a driver needs."""
    ray_bin = Path(sys.executable).with_name("ray")
    if not ray_bin.is_file():
        pytest.skip(f"no ray command beside {sys.executable} (install the cluster extra)")
    # Short path: Ray's socket paths under it must stay below the 107-byte Unix limit.
    temp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
    token = temp / "token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    port = _free_port()
    env = {**os.environ, **LOOPBACK_ENV, "RAY_AUTH_TOKEN_PATH": str(token)}
    log = temp / "start.log"
    with log.open("w") as out:
        head = subprocess.Popen(
            [
                str(ray_bin),
                "start",
                "--head",
                "--node-ip-address=127.0.0.1",
                "--num-cpus=2",
                f"--port={port}",
                "--disable-usage-stats",
                "--include-dashboard=false",
                f"--temp-dir={temp / 'r'}",
            ],
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # the head's processes stay in this session: stopped by id
        )
    try:
        try:
            code = head.wait(timeout=RAY_START_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            code = None
        if code != 0:
            pytest.skip(f"ray start failed here (exit {code}):\n{log.read_text()[-3000:]}")
        yield {
            **LOOPBACK_ENV,
            "RAY_AUTH_TOKEN_PATH": str(token),
            "RAY_ADDRESS": f"127.0.0.1:{port}",
        }
    finally:
        _stop_session(head.pid)
        for _ in range(3):  # a process that was still exiting may have written into it
            shutil.rmtree(temp, ignore_errors=True)
            if not temp.exists():
                break
            time.sleep(1.0)


def test_tiny_sweep_on_a_ray_cluster(ray_head: dict[str, str], tmp_path: Path) -> None:
    results = tmp_path / "results"
    proc = run_sweep(results, "hydra/launcher=ray_cluster", cwd=tmp_path, env=ray_head)
    assert_all_ok(results, TINY_KEYS)
    s = summary(results)
    assert (s["n_ok"], s["n_failed"], s["workers"]) == (4, 0, 2), proc.stdout
    # workers == 2 is the head's --num-cpus: the launcher sized the sweep by asking the cluster.
    # (A check that the 4 trials had distinct start times was dropped: it proved nothing about
    # where they ran and failed when two started in the same millisecond.)


def test_ray_sweep_resolves_a_relative_results_dir_like_the_driver(
    ray_head: dict[str, str], tmp_path: Path
) -> None:
    # Ray workers start in their own directory; the launcher runs each job in the driver's.
    run_sweep(
        Path("relative/results"),
        "hydra/launcher=ray_cluster",
        "planner=ca",
        "trial=0",
        cwd=tmp_path,
        env=ray_head,
    )
    assert_all_ok(tmp_path / "relative" / "results", [("env1", "indep", "ca", 0)])


def test_ray_launcher_refuses_a_cluster_that_is_not_there(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    token = tmp_path / "token"
    token.write_text(secrets.token_hex(32))
    port = _free_port()  # nothing listens here
    proc = run_sweep(
        tmp_path / "results",
        "hydra/launcher=ray_cluster",
        f"hydra.launcher.address=127.0.0.1:{port}",
        cwd=tmp_path,
        env={**LOOPBACK_ENV, "RAY_AUTH_TOKEN_PATH": str(token)},
        check=False,
    )
    assert proc.returncode != 0
    assert f"no Ray cluster answers at hydra.launcher.address=127.0.0.1:{port}" in proc.stderr
    assert not any((tmp_path / "results").glob("env*")), "no trial may run without the cluster"


def test_tiny_sweep_with_submitit_local_executor(tmp_path: Path) -> None:
    pytest.importorskip("submitit")
    results = tmp_path / "results"
    run_sweep(results, "hydra/launcher=submitit_local", cwd=tmp_path)
    assert_all_ok(results, TINY_KEYS)
    s = summary(results)
    assert (s["n_ok"], s["n_failed"]) == (4, 0)


def test_slurm_launcher_config_composes() -> None:
    pytest.importorskip("submitit")
    from hydra import compose, initialize_config_dir

    from tests.pipeline.sweeping import CONF

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["hydra/launcher=slurm", "hydra.launcher.partition=cpu"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert (launcher.partition, launcher.cpus_per_task) == ("cpu", 1)
    assert any("OMP_NUM_THREADS=1" in line for line in launcher.setup)


# ------------------------------------------------------ issue 17: refuse instead of hanging


@pytest.mark.parametrize(
    ("address", "environ", "platform", "named"),
    [
        # The docs' single-machine head on 127.0.0.1, the driver's shell without the switch.
        ("127.0.0.1:6380", {}, "linux", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER unset"),
        ("localhost:6380", {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1"}, "linux", "=1"),
        ("[::1]:6380", {}, "linux", "Export RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0"),
        # The switch set for a head that is elsewhere: the driver would call itself 127.0.0.1.
        ("10.0.0.5:6379", {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}, "linux", "Unset"),
        ("head:6379", {}, "darwin", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER unset"),
        # A token file that is not there.
        ("auto", {"RAY_AUTH_TOKEN_PATH": "/nonexistent/token"}, "linux", "RAY_AUTH_TOKEN_PATH="),
    ],
)
def test_a_driver_that_would_be_redirected_is_refused_naming_the_variable(
    address: str, environ: dict[str, str], platform: str, named: str
) -> None:
    problem = redirect_problem(address, environ, platform)
    assert problem is not None and named in problem, problem
    assert "\n" not in problem and "docs/cluster.md" in problem


@pytest.mark.parametrize(
    ("address", "environ", "platform"),
    [
        ("127.0.0.1:6380", {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}, "linux"),
        ("127.0.0.1:6380", {}, "darwin"),  # macOS: 127.0.0.1 is the default
        ("10.0.0.5:6379", {}, "linux"),
        ("10.0.0.5:6379", {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1"}, "darwin"),
        ("auto", {}, "linux"),
        ("ray://head:10001", {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}, "linux"),
    ],
)
def test_a_driver_that_agrees_with_its_head_is_let_through(
    address: str, environ: dict[str, str], platform: str, tmp_path: Path
) -> None:
    token = tmp_path / "token"
    token.write_text("x")
    assert (
        redirect_problem(address, {**environ, "RAY_AUTH_TOKEN_PATH": str(token)}, platform) is None
    )


def test_the_launcher_refuses_before_importing_ray_would_hang(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The refusal comes from the launcher's connect step itself, at once (no ray needed)."""
    monkeypatch.delenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: False  # type: ignore[attr-defined]
    fake.init = lambda **_: pytest.fail("ray.init must not be reached")  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "ray", fake)
    launcher = RayClusterLauncher(address="127.0.0.1:6380")
    start = time.monotonic()
    with pytest.raises(ConnectionError, match="RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"):
        launcher.n_workers()
    assert time.monotonic() - start < 10.0
