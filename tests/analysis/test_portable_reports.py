"""A committed report checks on any x86-64 CPU: rebuilt with numpy's SIMD dispatch restricted.

numpy picks its SIMD kernels by the CPU's features (and OpenBLAS its BLAS kernels), so a CPU
with other features rounds some floats differently in their last bits (issue 17: an AMD EPYC
without AVX-512 rebuilt ``audit_collisions.csv`` with 11 lines differing in the 16th digit).
Here the committed ``results/paper_original`` report (the one that failed there) is rebuilt in a
subprocess with every dispatched numpy target above the baseline disabled
(``NPY_DISABLE_CPU_FEATURES``: numpy 2.4 groups them as X86_V3 = AVX2/FMA3, X86_V4 = AVX-512,
AVX512_ICL, AVX512_SPR; the baseline X86_V2 cannot be disabled), OpenBLAS on another kernel set
(``OPENBLAS_CORETYPE``) and on one thread: a CPU that differs from the one the report was made
on in every way numpy lets a process choose. ``analysis.check_report`` must still accept it
(12 significant digits, numbers within a relative 1e-9: analysis/check_report.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
RECORDS = REPO / "results" / "paper_original" / "records"
REPORT = REPO / "results" / "paper_original" / "report"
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


@pytest.mark.skipif(
    not (RECORDS / "compact.json").is_file(), reason="needs the committed paper_original records"
)
def test_committed_report_checks_with_simd_dispatch_restricted_and_one_blas_thread() -> None:
    env, disabled = restricted_environment()
    seen = _probe(env)
    # The variables took effect: no dispatched target left, OpenBLAS on one thread.
    assert not any(seen["dispatch"].values()), seen
    assert seen["blas"] and all(threads == 1 for _, threads in seen["blas"]), seen
    if "OPENBLAS_CORETYPE" in env:
        assert all(arch == CORETYPE for arch, _ in seen["blas"]), seen
    started = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "analysis.check_report", str(RECORDS), str(REPORT)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    seconds = time.perf_counter() - started
    assert done.returncode == 0, f"disabled {disabled}:\n{done.stdout}{done.stderr[-4000:]}"
    assert "nothing written" in done.stdout
    print(f"restricted rebuild ({' '.join(disabled) or 'no feature'} disabled): {seconds:.0f} s")
