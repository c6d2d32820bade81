"""Compiled NLP functions: CasADi code generation, a C compiler and an on-disk cache (speed only).

CasADi evaluates an MX function in its virtual machine, one operation at a time; the same
function generated as C and compiled with ``-O2`` evaluates the planner's NLP about twice as fast
(the Hessian of the GP block dominates every IPOPT iteration). Compiling one planner's NLP takes
20-30 s and about 1 GB of memory, so the libraries are cached on disk and every later process
and run reuses them:

* the cache key is the NLP's own hash: SHA-256 of the serialised CasADi functions that go into
  the library (the NLP ``(x, p) -> (f, g)``, its derivatives as IPOPT calls them, the planner's
  own functions), the CasADi version, the compiler's identity and the flags. Any change to the
  formulation, a parameter baked into it, CasADi or the compiler gives another key; a stale
  library can never be loaded;
* a library is written under a temporary name and renamed into place (atomic), and one file lock
  per key makes sure that concurrent workers compile it once: the others go on interpreting and
  pick the library up when it appears;
* by default the compiler runs in the background, detached, while the planner solves with the
  interpreted functions (at most ``codegen.background_builds`` compilers at once on the machine,
  each holding a slot lock; a library waiting for a slot is tried again at the next solve). The
  compiled and the interpreted functions give bit-identical results (``-ffp-contract=off``: no
  fused multiply-add changes a rounding; checked by ``tests/pipeline/test_codegen.py``), so
  switching in the middle of a trial changes nothing;
* without a C compiler (or with ``codegen.mode=off``) everything stays interpreted: the pure
  CasADi fallback, slower, same numbers.

``python -m pipeline.tools.nlp_cache build`` compiles every NLP the planners of a config need, in
parallel, and prints how long it took (``make nlp-cache``).
"""

from __future__ import annotations

import argparse
import fcntl
import functools
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

#: ``auto``: compiled when a C compiler is found; ``off``: interpreted.
CODEGEN_MODES = ("auto", "off")
#: Environment variables that choose the cache folder when ``cache_dir`` is not set.
CACHE_ENV = "CASI_NLP_CACHE"
XDG_CACHE_ENV = "XDG_CACHE_HOME"
CACHE_SUBDIR = Path("casi-repro") / "nlp"
#: Flags every library needs whatever the configured optimisation flags are.
SHARED_FLAGS = ("-shared", "-fPIC")
#: Bumped when the layout of the generated library changes (part of every key).
LIBRARY_FORMAT = 1
LIBRARY_SUFFIX = ".so"


@dataclass(frozen=True)
class CodegenOptions:
    """How the planner's CasADi functions are evaluated (speed only, never the results).

    Attributes
    ----------
    mode : {"auto", "off"}
        ``auto``: compile the functions into a cached shared library when a C compiler is
        found, interpret them until it is ready; ``off``: always interpret (CasADi's MX virtual
        machine).
    cache_dir : str or None
        Folder of the compiled libraries. None: ``$CASI_NLP_CACHE``, else
        ``$XDG_CACHE_HOME/casi-repro/nlp``, else ``~/.cache/casi-repro/nlp``.
    compiler : str
        The C compiler (a name on ``PATH`` or a path).
    flags : tuple of str
        Compiler flags besides ``-shared -fPIC``. ``-ffp-contract=off`` keeps every floating
        point operation as CasADi's interpreter does it (no fused multiply-add), so compiled and
        interpreted solves are bit-identical.
    wait : bool
        Compile in the foreground and wait for the library (benchmarks) instead of compiling in
        the background while solving with the interpreted functions.
    background_builds : int
        Compilers that may run in the background at once on this machine, over every process
        using the cache (each takes about 1 GB for a planner's NLP); 0: never in the background.
    """

    mode: str = "off"
    cache_dir: str | None = None
    compiler: str = "cc"
    flags: tuple[str, ...] = ("-O2", "-ffp-contract=off")
    wait: bool = False
    background_builds: int = 1

    def __post_init__(self) -> None:
        if self.mode not in CODEGEN_MODES:
            raise ValueError(f"mode must be one of {', '.join(CODEGEN_MODES)}, got {self.mode!r}")
        if self.background_builds < 0:
            raise ValueError(f"background_builds must be >= 0, got {self.background_builds}")

    @property
    def enabled(self) -> bool:
        """Compilation is asked for (whether a compiler exists is checked on use)."""
        return self.mode != "off"

    def resolved_cache_dir(self) -> Path:
        """The cache folder (see :attr:`cache_dir`)."""
        if self.cache_dir:
            return Path(self.cache_dir).expanduser()
        if os.environ.get(CACHE_ENV):
            return Path(os.environ[CACHE_ENV]).expanduser()
        base = os.environ.get(XDG_CACHE_ENV) or str(Path.home() / ".cache")
        return Path(base) / CACHE_SUBDIR


@functools.cache
def compiler_identity(compiler: str) -> str | None:
    """``<path> <first line of --version> <target>`` of a C compiler, or None if there is none."""
    path = shutil.which(compiler)
    if path is None:
        return None
    try:
        version = subprocess.run(
            [path, "--version"], capture_output=True, text=True, check=True, timeout=30
        ).stdout.splitlines()
        target = subprocess.run(
            [path, "-dumpmachine"], capture_output=True, text=True, check=True, timeout=30
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{path} {version[0] if version else ''} {target}"


def library_key(functions: Sequence[ca.Function], options: CodegenOptions) -> str | None:
    """The cache key of a library of ``functions``; None without a working compiler.

    SHA-256 over the serialised functions (in name order), the CasADi version, the compiler's
    identity, the flags and :data:`LIBRARY_FORMAT`.
    """
    identity = compiler_identity(options.compiler)
    if identity is None:
        return None
    digest = hashlib.sha256()
    header = [
        f"format {LIBRARY_FORMAT}",
        f"casadi {ca.CasadiMeta.version()} {ca.CasadiMeta.git_revision()}",
        identity,
        " ".join((*SHARED_FLAGS, *options.flags)),
    ]
    digest.update("\n".join(header).encode())
    for function in sorted(functions, key=lambda f: f.name()):
        digest.update(f"\n{function.name()}\n".encode())
        digest.update(function.serialize().encode())
    return digest.hexdigest()[:40]


def generate_source(functions: Sequence[ca.Function]) -> str:
    """C source of every function, each exported under its own name."""
    names = [f.name() for f in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"function names must be unique, got {names}")
    generator = ca.CodeGenerator("library.c", {"with_header": False})
    for function in sorted(functions, key=lambda f: f.name()):
        generator.add(function)
    return str(generator.dump())


def compile_library(
    source: Path, target: Path, compiler: str, flags: Sequence[str], log_path: Path
) -> subprocess.CompletedProcess[str]:
    """Compile ``source`` into the shared library ``target``, atomically; remove the source.

    The compiler writes a temporary file beside ``target`` that is renamed to ``target`` only
    when it succeeded, so a reader sees either no library or a complete one. A failure leaves
    the compiler's output in ``log_path``.
    """
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    command = [compiler, *SHARED_FLAGS, *flags, str(source), "-o", str(temporary)]
    try:
        try:
            done = subprocess.run(command, capture_output=True, text=True, check=False)
        except OSError as error:  # the compiler vanished or cannot run
            done = subprocess.CompletedProcess(command, 127, "", str(error))
        if done.returncode == 0:
            os.chmod(temporary, 0o755)
            os.replace(temporary, target)
            log_path.unlink(missing_ok=True)
        else:
            log_path.write_text(f"$ {' '.join(command)}\n{done.stdout}{done.stderr}")
        return done
    finally:
        temporary.unlink(missing_ok=True)
        source.unlink(missing_ok=True)


class FunctionLibrary:
    """A set of CasADi functions compiled once into a shared library in the on-disk cache.

    Parameters
    ----------
    functions : sequence of casadi.Function
        The functions, exported under their names (``casadi.external(name, path)`` loads one).
    options : CodegenOptions

    Notes
    -----
    :meth:`ready` blocks only with ``options.wait``: otherwise it starts the compiler once per
    process and library, in the background and holding the key's lock, and answers whether the
    library is there yet. :meth:`compile` compiles in the foreground (for ``make nlp-cache``).
    """

    def __init__(self, functions: Sequence[ca.Function], options: CodegenOptions) -> None:
        self.options = options
        self._functions = list(functions)
        self.key = library_key(self._functions, options) if options.enabled else None
        directory = options.resolved_cache_dir()
        self.path = None if self.key is None else directory / f"{self.key}{LIBRARY_SUFFIX}"
        self._attempted = False
        self.background: subprocess.Popen[bytes] | None = None
        """The detached compiler this process started, if any (it outlives the process)."""
        if options.enabled and self.key is None:
            _warn_once(
                f"no C compiler {options.compiler!r} found: the planner's NLP is interpreted "
                "(slower, same results); set codegen.mode=off to say so"
            )

    @property
    def available(self) -> bool:
        """A library can exist (compilation enabled and a compiler found)."""
        return self.path is not None

    @property
    def cached(self) -> bool:
        """The compiled library is in the cache (checks only; never starts a build)."""
        return self.path is not None and self.path.is_file()

    def ready(self) -> bool:
        """True iff the compiled library exists; starts (or, with ``wait``, runs) its build."""
        if self.path is None:
            return False
        if self.path.is_file():
            return True
        if not self._attempted:
            self._attempted = self._build(self.options.wait)
        return self.path.is_file()

    def compile(self) -> float | None:
        """Compile now unless the library exists; seconds spent compiling (None: nothing done).

        Waits for another process that is compiling the same library.
        """
        if self.path is None or self.path.is_file():
            return None
        self._attempted = True
        started = time.perf_counter()
        self._build(wait=True)
        return time.perf_counter() - started

    def _build(self, wait: bool) -> bool:
        """Build the library (``wait``) or start its build in the background.

        Returns False when nothing was done and a later call should try again: every
        background build slot (``codegen.background_builds``, machine-wide) is taken.
        """
        assert self.path is not None
        directory = self.path.parent
        directory.mkdir(parents=True, exist_ok=True)
        log_path = directory / f"{self.key}.log"
        lock = os.open(directory / f"{self.key}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        slot: int | None = None
        try:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except BlockingIOError:
                return True  # another process is compiling it; it appears when done
            if self.path.is_file():
                return True
            if not wait:
                slot = _take_build_slot(directory, self.options.background_builds)
                if slot is None:
                    return False
            source = directory / f".{self.key}.{os.getpid()}.c"
            source.write_text(generate_source(self._functions))
            if wait:
                done = compile_library(
                    source, self.path, self.options.compiler, self.options.flags, log_path
                )
                if done.returncode != 0:
                    _warn_once(
                        f"compiling {self.path.name} failed (see {log_path}); the planner's "
                        "NLP stays interpreted (slower, same results)"
                    )
                return True
            # Detached: it outlives a short run; both locks go with it (inherited fds).
            assert slot is not None
            self.background = subprocess.Popen(
                self._background_command(source, log_path),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                pass_fds=(lock, slot),
                start_new_session=True,
            )
            return True
        finally:
            os.close(lock)
            if slot is not None:
                os.close(slot)

    def _background_command(self, source: Path, log_path: Path) -> list[str]:
        """The command line of a background build of ``source`` (``python -m ... compile``)."""
        assert self.path is not None
        return [
            sys.executable,
            "-m",
            "pipeline.method.codegen",
            "compile",
            str(source),
            str(self.path),
            f"--compiler={self.options.compiler}",
            *[f"--flag={flag}" for flag in self.options.flags],
            f"--log={log_path}",
        ]

    def building(self) -> int | None:
        """The pid of the background compiler this process started, while it still runs."""
        if self.background is None or self.background.poll() is not None:
            return None
        return self.background.pid

    def interpreted_reason(self) -> str:
        """Why the NLP is interpreted now (for the trial line and the record)."""
        if self.path is None:
            return f"no C compiler {self.options.compiler!r}"
        if self.path.is_file():
            return "the compiled NLP appeared during the trial"
        pid = self.building()
        if pid is not None:
            return (
                f"compiled NLP not in the cache {self.path.parent}; a background compiler "
                f"(pid {pid}) is still building it"
            )
        return f"compiled NLP not in the cache {self.path.parent} (its build is pending)"

    def external(self, name: str) -> ca.Function:
        """The compiled function ``name`` (call only once :meth:`ready` is True)."""
        assert self.path is not None
        return ca.external(name, str(self.path))

    def release(self) -> None:
        """Drop the symbolic functions once the library is loaded (they are only needed to build
        it): their expression graphs are most of a planner's memory."""
        self._functions = []


def compile_all(
    libraries: Sequence[tuple[str, FunctionLibrary]],
    jobs: int,
    progress: Callable[[str, float | None], None] | None = None,
) -> list[tuple[str, float | None]]:
    """Compile every library that is not cached yet, ``jobs`` compilers at a time.

    Parameters
    ----------
    libraries : sequence of (label, FunctionLibrary)
    jobs : int
        Compilers run at once (each takes about 1 GB of memory for a planner's NLP).
    progress : callable, optional
        Called with ``(label, seconds)`` as each library is done.

    Returns
    -------
    list of (label, seconds)
        Per library, in order: the compile time, or None if it was cached (or cannot be built).
    """

    def build(item: tuple[str, FunctionLibrary]) -> float | None:
        seconds = item[1].compile()
        if progress is not None:
            progress(item[0], seconds)
        return seconds

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        times = list(pool.map(build, libraries))
    return [(label, t) for (label, _), t in zip(libraries, times, strict=True)]


def _take_build_slot(directory: Path, slots: int) -> int | None:
    """A locked file descriptor of a free background build slot of the cache, or None."""
    for i in range(slots):
        fd = os.open(directory / f".build-slot-{i}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return fd
    return None


_WARNED: set[str] = set()


def _warn_once(message: str) -> None:
    if message not in _WARNED:
        _WARNED.add(message)
        log.warning("%s", message)


# ---------------------------------------------------------------------------- command line


def _compile_main(args: argparse.Namespace) -> int:
    done = compile_library(
        Path(args.source), Path(args.target), args.compiler, args.flags, Path(args.log)
    )
    return done.returncode


def main(argv: list[str] | None = None) -> int:
    """``compile SOURCE TARGET``: one background build (internal: :meth:`FunctionLibrary`
    starts it detached). Filling the cache for a config is ``python -m
    pipeline.tools.nlp_cache``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    one = commands.add_parser("compile", help="compile one generated source (internal)")
    one.add_argument("source")
    one.add_argument("target")
    one.add_argument("--compiler", default=CodegenOptions.compiler)
    one.add_argument("--flag", dest="flags", action="append", default=[], help="repeatable")
    one.add_argument("--log", required=True, help="the compiler's output if it fails")
    return _compile_main(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
