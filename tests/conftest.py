"""Shared test setup: headless MuJoCo, quiet numpy threads and numpy's SIMD default (grl_bench sets
it on import, before numpy loads; tests/test_numerics.py checks it)."""

import grl_bench  # noqa: F401  (before any test module loads numpy: its MUJOCO_GL, BLAS-thread and SIMD defaults)
