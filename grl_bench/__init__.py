"""grl-bench: a MuJoCo / dm_control benchmark suite for reinforcement-field agents.

Importing ``grl_bench`` registers every task id with Gymnasium (the Gymnasium 1.x
convention of ale-py and shimmy)::

    import gymnasium, grl_bench
    gymnasium.register_envs(grl_bench)
    env = gymnasium.make("grl_bench/PointMass-d4-v0")

Public entry points: :func:`make_env`, :func:`make_agent`, the ``grl-bench`` CLI.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
# One BLAS/OpenMP thread unless the user sets another count (before numpy loads its BLAS). The
# field's matrices are small: on 2 cores the demo took 77 s of CPU with 2 OpenBLAS threads and 39 s
# with one, and the thread count changes the order of the sums, so the same seed ended at 0.763
# with 2 threads and 0.823 with 1. Sweep workers set the same (harness/bench.py).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# numpy's SIMD kernels up to x86-64-v3 (AVX2, FMA3) unless the user sets the variable (again before
# numpy loads). On a machine with AVX-512, numpy 2.x dispatches exp, sums and the like to other
# kernels whose last bits differ, and a run's trajectory then diverges as with the thread count:
# on one such machine (2026-12-24) the demo ended at 0.792 (956 particles) with them and at the
# README's 0.866 (935) without, at about 1.25x the time. Machines without AVX-512 are unaffected.
# The names are numpy 2.x's dispatch targets (numpy ignores those a machine lacks).
NUMPY_SIMD_OFF = "X86_V4,AVX512_ICL,AVX512_SPR"
os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", NUMPY_SIMD_OFF)

# The task and agent packages live in the repository's top-level tasks/ and agents/ folders and
# are installed as grl_bench.tasks and grl_bench.agents (pyproject's package-dir mapping), so the
# installation claims no global name. Run from a source tree (an editable install, a worktree on
# PYTHONPATH), this package has no tasks/ or agents/ of its own: its search path then also holds
# the repository root, where Python finds them — the same tree's folders, never another's.
_ROOT = Path(__file__).resolve().parent.parent
if not (Path(__file__).parent / "tasks").is_dir() and (_ROOT / "tasks" / "__init__.py").is_file() and (
        _ROOT / "pyproject.toml").is_file():
    __path__.append(str(_ROOT))

from grl_bench.envs import TaskInfo, TaskSpec, make_env, register_gymnasium_envs, task_info, task_registry  # noqa: E402

__version__ = "0.1.0"

__all__ = ["TaskInfo", "TaskSpec", "make_env", "task_info", "task_registry", "__version__"]

register_gymnasium_envs()
