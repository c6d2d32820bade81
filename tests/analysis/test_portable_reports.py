"""A committed report checks on any x86-64 CPU: rebuilt with numpy's SIMD dispatch restricted.

numpy picks its SIMD kernels by the CPU's features (and OpenBLAS its BLAS kernels), so a CPU
with other features rounds some floats differently in their last bits (issue 17: an AMD EPYC
without AVX-512 rebuilt ``audit_collisions.csv`` with 11 lines differing in the 16th digit).
The committed reports of ``make report`` (``results/paper_original``'s among them, the one that
failed there) are rebuilt in a fresh clone with every dispatched numpy target above the baseline
disabled
(``NPY_DISABLE_CPU_FEATURES``: numpy 2.4 groups them as X86_V3 = AVX2/FMA3, X86_V4 = AVX-512,
AVX512_ICL, AVX512_SPR; the baseline X86_V2 cannot be disabled), OpenBLAS on another kernel set
(``OPENBLAS_CORETYPE``) and on one thread: a CPU that differs from the one the report was made
on in every way numpy lets a process choose. ``analysis.check_report`` must still accept them
(12 significant digits, numbers within a relative 1e-9: analysis/check_report.py). The rebuild
is ``tests/docs/test_fresh_clone.py``'s ``make report`` (one rebuild of each report serves both
checks); this module builds its environment and checks that the environment takes effect.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

#: The OpenBLAS kernels forced on the rebuild: AVX without AVX2 or AVX-512, so neither the
#: SkylakeX kernels of the committed runs' Xeon nor the Haswell kernels of an AMD Zen.
CORETYPE = "Sandybridge"
#: What the rebuilding process reports about itself.
PROBE = (
    "import json, numpy, threadpoolctl\n"
    "from numpy._core import _multiarray_umath as m\n"
    "print(json.dumps({'baseline': list(m.__cpu_baseline__), "
    "'dispatch': {f: bool(m.__cpu_features__.get(f)) for f in m.__cpu_dispatch__}, "
    "'avx': bool(m.__cpu_features__.get('AVX')), "
    "'blas': [[i.get('architecture'), i.get('num_threads')] "
    "for i in threadpoolctl.threadpool_info() if i.get('user_api') == 'blas']}))"
)


def _probe(env: dict[str, str]) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True
    )
    return dict(json.loads(done.stdout))


def restricted_environment() -> tuple[dict[str, str], list[str]]:
    """This process' environment with numpy's dispatch restricted and one-thread OpenBLAS.

    Returns
    -------
    tuple
        (the environment, the numpy features disabled: every dispatched target this CPU has).
    """
    here = _probe(dict(os.environ))
    disabled = [feature for feature, found in here["dispatch"].items() if found]
    env = {
        **os.environ,
        "NPY_DISABLE_CPU_FEATURES": " ".join(disabled),
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
    }
    if here["avx"]:
        env["OPENBLAS_CORETYPE"] = CORETYPE  # the Sandybridge kernels need AVX
    return env, disabled


def test_the_restricted_environment_takes_effect() -> None:
    """What the fresh clone's ``make report`` runs under: no dispatched numpy target left and
    OpenBLAS on one thread (and on :data:`CORETYPE` where the CPU has AVX)."""
    env, disabled = restricted_environment()
    seen = _probe(env)
    assert not any(seen["dispatch"].values()), seen
    assert seen["blas"] and all(threads == 1 for _, threads in seen["blas"]), seen
    if "OPENBLAS_CORETYPE" in env:
        assert all(arch == CORETYPE for arch, _ in seen["blas"]), seen
    assert set(disabled) <= set(seen["dispatch"])  # every target named is one numpy knows
