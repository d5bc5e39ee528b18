"""Placeholder: being written (issue 3)."""

from grl_bench.envs import TaskSpec


def task_specs() -> list[TaskSpec]:
    """No ids yet."""
    return []
