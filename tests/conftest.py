"""Shared test setup: headless MuJoCo, quiet numpy threads and numpy's SIMD default (grl_bench sets
it on import, before numpy loads; tests/test_numerics.py checks it)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import grl_bench  # noqa: E402,F401  (before any test module loads numpy: the package's numeric defaults)
