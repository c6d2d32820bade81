"""Compiled NLP functions (pipeline.method.codegen): same results, one build per key, safe
fallbacks.

The planner libraries are compiled with ``-O0`` here (seconds, not the half minute of ``-O2``):
the generated C is the same, and without fused multiply-add (``-ffp-contract=off``) no
optimisation level changes a floating-point result on x86-64.
"""

from __future__ import annotations

import fcntl
import logging
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import records
from pipeline.method.codegen import CodegenOptions, FunctionLibrary, compile_all, library_key
from pipeline.method.planner import Planner, PlannerSpec, PlanResult
from pipeline.method.safety import SafetyParams
from pipeline.settings.config import SettingsError, build_settings
from tests.pipeline.conftest import compose_plain
from tests.pipeline.test_planner import HUMAN_START, ROBOT_START, _posterior

needs_compiler = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")

#: Fast compiles for tests; -ffp-contract=off as in conf/codegen/default.yaml.
TEST_FLAGS = ("-O0", "-ffp-contract=off")
BUFFER = 48
#: Longest the background build of a one-line function may take.
BACKGROUND_TIMEOUT_S = 60.0


def _options(cache: Path, **changes: object) -> CodegenOptions:
    values: dict[str, object] = {
        "mode": "auto",
        "cache_dir": str(cache),
        "flags": TEST_FLAGS,
        "wait": True,
    }
    values.update(changes)
    return CodegenOptions(**values)  # type: ignore[arg-type]


def _spec(kind: str) -> PlannerSpec:
    safety = "ca" if kind == "ca" else "casi"
    return PlannerSpec(
        safety, SafetyParams(0.6 if kind == "casi_06" else 0.3), gp_max_points=BUFFER
    )


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One cache folder for the module: each planner library is compiled once."""
    return tmp_path_factory.mktemp("nlp-cache")


def _same(a: PlanResult, b: PlanResult) -> None:
    """Bit-identical plans: every number, not within a tolerance."""
    assert (a.solver_status, a.iterations, a.violated) == (
        b.solver_status,
        b.iterations,
        b.violated,
    )
    assert a.objective == b.objective and a.max_violation == b.max_violation
    for name in ("control", "robot_velocity", "robot_position"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for x, y in zip(
        a.position_ellipsoids + a.velocity_ellipsoids,
        b.position_ellipsoids + b.velocity_ellipsoids,
        strict=True,
    ):
        np.testing.assert_array_equal(x.centre, y.centre)
        np.testing.assert_array_equal(x.shape, y.shape)


@needs_compiler
@pytest.mark.parametrize("kind", ["ca", "casi_06"])
def test_compiled_planner_solves_bit_identically(cache: Path, kind: str) -> None:
    interpreted = Planner(_spec(kind))
    compiled = Planner(_spec(kind), _options(cache))
    assert compiled.compiled and not interpreted.compiled
    for seed in range(3):
        posterior = _posterior(45, seed)
        for human in (HUMAN_START, HUMAN_START + 0.04, HUMAN_START - [0.1, 0.2]):
            a = interpreted.solve(ROBOT_START, np.zeros(2), human, interpreted.gp.pack(posterior))
            b = compiled.solve(ROBOT_START, np.zeros(2), human, compiled.gp.pack(posterior))
            _same(a, b)


@needs_compiler
def test_a_planner_picks_up_a_library_that_appears_later(cache: Path, tmp_path: Path) -> None:
    """While another process compiles, the planner solves interpreted, then switches."""
    compiled_elsewhere = Planner(_spec("ca"), _options(cache))._library
    assert compiled_elsewhere is not None and compiled_elsewhere.cached
    empty = tmp_path / "cache"
    empty.mkdir()
    background = _options(empty, wait=False)
    key = FunctionLibrary(Planner(_spec("ca")).compilable_functions(), background).key
    assert key == compiled_elsewhere.key  # the cache folder is not part of the key
    lock = os.open(empty / f"{key}.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)  # "another process" is compiling this library
        planner = Planner(_spec("ca"), background)
        assert not planner.compiled
        posterior = _posterior(45, 1)
        before = planner.solve(ROBOT_START, np.zeros(2), HUMAN_START, planner.gp.pack(posterior))
        assert not planner.compiled
        assert not list(empty.glob(".*"))  # it did not start a second build
        assert compiled_elsewhere.path is not None
        shutil.copy(compiled_elsewhere.path, empty / compiled_elsewhere.path.name)  # "done"
    finally:
        os.close(lock)
    after = planner.solve(ROBOT_START, np.zeros(2), HUMAN_START, planner.gp.pack(posterior))
    assert planner.compiled
    _same(before, after)


@needs_compiler
def test_library_key_is_the_hash_of_the_nlp_and_its_build() -> None:
    options = CodegenOptions(mode="auto")
    key = library_key(Planner(_spec("casi_06")).compilable_functions(), options)
    assert key is not None
    assert key == library_key(Planner(_spec("casi_06")).compilable_functions(), options)
    other_nlp = Planner(_spec("casi_03")).compilable_functions()  # Omega_max is baked in
    assert library_key(other_nlp, options) != key
    smaller = Planner(PlannerSpec("casi", SafetyParams(0.6), gp_max_points=56))
    assert library_key(smaller.compilable_functions(), options) != key
    flags = CodegenOptions(mode="auto", flags=("-O1",))
    assert library_key(Planner(_spec("casi_06")).compilable_functions(), flags) != key


def _square() -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function("square", [x], [x * x])


COUNTING_CC = """\
#!/bin/sh
# cc that counts the libraries it builds (not the --version questions), slowly.
case "$*" in *-shared*) echo run >> "{counter}"; sleep 1;; esac
exec cc "$@"
"""


@pytest.fixture
def counting_cc(tmp_path: Path) -> tuple[Path, Path]:
    """A compiler that counts the libraries it builds: (its path, the file it counts in)."""
    counter = tmp_path / "runs"
    compiler = tmp_path / "counting-cc"
    compiler.write_text(COUNTING_CC.format(counter=counter))
    compiler.chmod(0o755)
    return compiler, counter


@needs_compiler
def test_concurrent_processes_compile_a_library_once(
    tmp_path: Path, counting_cc: tuple[Path, Path]
) -> None:
    compiler, counter = counting_cc
    cache = tmp_path / "cache"
    script = textwrap.dedent(
        f"""
        import casadi as ca
        from pipeline.method.codegen import CodegenOptions, FunctionLibrary
        x = ca.SX.sym("x", 2)
        options = CodegenOptions(mode="auto", cache_dir={str(cache)!r},
                                 compiler={str(compiler)!r}, wait=True)
        library = FunctionLibrary([ca.Function("square", [x], [x * x])], options)
        assert library.ready()
        print(library.external("square")([1.0, 3.0]))
        """
    )
    procs = [
        subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    outputs = [p.communicate(timeout=120)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert all(out.strip() == "[1, 9]" for out in outputs)
    assert counter.read_text().count("run") == 1
    libraries = list(cache.glob("*.so"))
    assert len(libraries) == 1
    assert not [p for p in cache.iterdir() if p.name.startswith(".")]  # no temporary left


@needs_compiler
def test_background_build_detaches_and_lands_atomically(tmp_path: Path) -> None:
    options = CodegenOptions(mode="auto", cache_dir=str(tmp_path), flags=TEST_FLAGS)
    library = FunctionLibrary([_square()], options)
    assert library.path is not None
    started = time.monotonic()
    assert not library.ready()  # starts the compiler and returns at once
    while not library.cached and time.monotonic() - started < BACKGROUND_TIMEOUT_S:
        time.sleep(0.05)
    assert library.ready()
    assert np.array_equal(np.asarray(library.external("square")([2.0, -1.5])).ravel(), [4.0, 2.25])


def _cube() -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function("cube", [x], [x * x * x])


def _wait_until_ready(library: FunctionLibrary) -> None:
    """Ask as a planner does at every solve, until the library is there."""
    started = time.monotonic()
    while not library.ready() and time.monotonic() - started < BACKGROUND_TIMEOUT_S:
        time.sleep(0.05)
    assert library.cached


@needs_compiler
def test_background_builds_are_limited_machine_wide(
    tmp_path: Path, counting_cc: tuple[Path, Path]
) -> None:
    compiler, counter = counting_cc
    options = _options(tmp_path / "cache", compiler=str(compiler), wait=False, background_builds=1)
    square, cube = FunctionLibrary([_square()], options), FunctionLibrary([_cube()], options)
    assert not square.ready()  # its compiler starts and holds the only slot
    assert not cube.ready()  # no free slot: not started, tried again later
    assert not list((tmp_path / "cache").glob(f".{cube.key}.*"))
    _wait_until_ready(square)
    _wait_until_ready(cube)  # started once the slot is free again
    assert counter.read_text().count("run") == 2
    never = FunctionLibrary(
        [_square()], _options(tmp_path / "other", wait=False, background_builds=0)
    )
    assert not never.ready() and not never.ready()
    assert not list((tmp_path / "other").glob("*.so"))


def test_without_a_compiler_the_planner_is_interpreted(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    options = _options(tmp_path, compiler=str(tmp_path / "no-such-cc"))
    with caplog.at_level(logging.WARNING):
        planner = Planner(_spec("ca"), options)
    assert not planner.compiled
    assert "no C compiler" in caplog.text
    result = planner.solve(ROBOT_START, np.zeros(2), HUMAN_START, planner.gp.pack(_posterior()))
    assert result.feasible
    assert not list(tmp_path.iterdir())


def test_a_failing_compiler_leaves_its_log_and_the_interpreter(tmp_path: Path) -> None:
    compiler = tmp_path / "broken-cc"
    compiler.write_text(
        '#!/bin/sh\nif [ "$1" = --version ] || [ "$1" = -dumpmachine ]; then\n'
        "  echo broken 1.0; exit 0; fi\necho 'internal error' >&2; exit 1\n"
    )
    compiler.chmod(0o755)
    cache = tmp_path / "cache"
    library = FunctionLibrary([_square()], _options(cache, compiler=str(compiler)))
    assert compile_all([("square", library)], jobs=1)[0][1] is not None
    assert not library.ready()
    logs = list(cache.glob("*.log"))
    assert len(logs) == 1 and "internal error" in logs[0].read_text()
    assert not list(cache.glob("*.so")) and not list(cache.glob(".*"))


def test_codegen_settings_come_from_the_config_and_stay_out_of_its_hash(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("CASI_NLP_CODEGEN", "auto")
    monkeypatch.setenv("CASI_NLP_CACHE", "/tmp/somewhere")
    auto = build_settings(compose_plain())
    assert auto.codegen.mode == "auto"
    assert auto.codegen.resolved_cache_dir() == Path("/tmp/somewhere")
    monkeypatch.setenv("CASI_NLP_CODEGEN", "off")
    off = build_settings(compose_plain(["codegen.flags=[-O1]"]))
    assert not off.codegen.enabled and off.codegen.flags == ("-O1",)
    assert records.config_hash(auto.config) == records.config_hash(off.config)


def test_a_bad_codegen_mode_is_rejected_before_anything_runs() -> None:
    with pytest.raises(SettingsError) as error:
        build_settings(compose_plain(["codegen.mode=fast"]))
    message = str(error.value)
    assert "codegen.mode" in message and "fast" in message


# ---------------------------------------------- issue 17: interpreted solves say so, and why


@needs_compiler
def test_a_background_compiler_still_running_is_named_with_its_pid(tmp_path: Path) -> None:
    options = CodegenOptions(mode="auto", cache_dir=str(tmp_path), flags=TEST_FLAGS)
    library = FunctionLibrary([_square()], options)
    assert "its build is pending" in library.interpreted_reason()
    assert not library.ready()  # starts the detached compiler
    pid = library.building()
    if pid is not None:  # it may already have finished on a fast machine
        assert f"a background compiler (pid {pid}) is still building it" in (
            library.interpreted_reason()
        )
    _wait_until_ready(library)
    assert library.interpreted_reason() == "the compiled NLP appeared during the trial"
    assert library.background is not None
    library.background.wait(timeout=BACKGROUND_TIMEOUT_S)  # it exits just after the rename
    assert library.building() is None


def test_a_planner_says_why_it_solves_interpreted(tmp_path: Path) -> None:
    off = Planner(_spec("ca"))
    result = off.solve(ROBOT_START, np.zeros(2), HUMAN_START, off.gp.pack(_posterior()))
    assert not result.compiled and off.interpreted_reason() == "codegen.mode=off"
    missing = Planner(_spec("ca"), _options(tmp_path, compiler=str(tmp_path / "no-such-cc")))
    assert missing.interpreted_reason() == f"no C compiler {str(tmp_path / 'no-such-cc')!r}"
