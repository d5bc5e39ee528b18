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

os.environ.setdefault("MUJOCO_GL", "egl")

from grl_bench.envs import TaskInfo, TaskSpec, make_env, register_gymnasium_envs, task_info, task_registry  # noqa: E402

__version__ = "0.1.0"

__all__ = ["TaskInfo", "TaskSpec", "make_env", "task_info", "task_registry", "__version__"]

register_gymnasium_envs()
