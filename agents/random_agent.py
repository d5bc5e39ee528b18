"""``random``: uniform actions in the box — the bottom reference of the normalised score."""

from __future__ import annotations

from dataclasses import dataclass

from grl_bench.agent import Agent, AgentConfig
from grl_bench.field.kernel import Array


@dataclass(frozen=True)
class RandomConfig(AgentConfig):
    """The random agent has no hyperparameters."""


class RandomAgent(Agent[RandomConfig]):
    """θ ~ U([low, high]^d_a) at every decision, from the run-seeded generator."""

    name = "random"
    Config = RandomConfig
    description = "uniform random actions (reference)"

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """A uniform sample from the action box (also when greedy)."""
        return self.rng.uniform(self.info.action_low, self.info.action_high, self.action_dim)
