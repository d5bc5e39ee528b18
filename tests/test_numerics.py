"""The package's numeric defaults, set on import before numpy loads (grl_bench/__init__.py).

A seed reproduces only if the floating-point paths do: the BLAS thread count and numpy's SIMD
kernels both change the last bits of sums and exponentials, and a run's trajectory then
diverges (the demo ended at 0.792 with numpy's AVX-512 kernels and at 0.866 without, on one
machine). tests/test_cli.py checks the demo's score against the README on whatever machine runs it.
"""

from __future__ import annotations

import os
import subprocess
import sys

import grl_bench
from grl_bench.harness.bench import SINGLE_THREAD_ENV

PROBE = ("import os, grl_bench, numpy; from numpy._core._multiarray_umath import __cpu_features__ as f; "
         "print(os.environ['NPY_DISABLE_CPU_FEATURES'], os.environ['OPENBLAS_NUM_THREADS'], "
         "bool(f.get('X86_V4')), bool(f.get('AVX512_ICL')))")


def _probe(**env: str) -> list[str]:
    base = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_NUM_THREADS")}
    done = subprocess.run([sys.executable, "-c", PROBE], env=base | env, capture_output=True, text=True, check=True)
    return done.stdout.split()


def test_importing_grl_bench_first_caps_numpy_at_x86_64_v3_and_one_blas_thread() -> None:
    assert _probe() == [grl_bench.NUMPY_SIMD_OFF, "1", "False", "False"]


def test_the_capped_features_are_numpy_dispatch_targets() -> None:
    """A renamed target would be ignored silently (numpy warns only under -W error)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__

    assert set(grl_bench.NUMPY_SIMD_OFF.split(",")) <= set(__cpu_dispatch__), __cpu_dispatch__


def test_a_users_own_setting_is_kept() -> None:
    assert _probe(NPY_DISABLE_CPU_FEATURES="AVX512_SPR", OPENBLAS_NUM_THREADS="2")[:2] == ["AVX512_SPR", "2"]


def test_sweep_workers_get_the_same_default() -> None:
    assert SINGLE_THREAD_ENV["NPY_DISABLE_CPU_FEATURES"] == grl_bench.NUMPY_SIMD_OFF
