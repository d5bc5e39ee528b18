"""Placeholder: being written (issue 3)."""

from grl_bench.envs import TaskSpec


def external_spec(task_id: str) -> TaskSpec | None:
    """No external ids yet."""
    return None
