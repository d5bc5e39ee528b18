"""``oracle``: the task's scripted controller — the top reference of the normalised score."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

from grl_bench.agent import Agent, AgentConfig, TaskUnsupportedError
from grl_bench.field.kernel import Array


@dataclass(frozen=True)
class OracleConfig(AgentConfig):
    """The oracle has no hyperparameters."""


class OracleAgent(Agent[OracleConfig]):
    """Calls ``TaskInfo.oracle(obs)``; tasks without an oracle reject it with a clear error."""

    name = "oracle"
    Config = OracleConfig
    description = "the task's scripted controller (reference)"

    def __init__(self, env: gymnasium.Env, config: OracleConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        if self.info.oracle is None:
            task = self.info.task_id or (env.spec.id if env.spec else type(env.unwrapped).__name__)
            raise TaskUnsupportedError(f"task {task} has no oracle (the own families' tasks have one: navigation, "
                                       "point_mass, reacher; `grl-bench list`); use the 'random' reference")

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """The oracle's action, clipped to the box."""
        assert self.info.oracle is not None
        a = np.asarray(self.info.oracle(np.asarray(obs)), dtype=np.float64)
        return np.clip(a, self.info.action_low, self.info.action_high)
