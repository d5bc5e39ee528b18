"""Held random actions: the undirected exploration that made 2-D work in the prototype
(docs/design.md §9, lesson 4) — with probability ``prob`` per decision a uniform random θ is
drawn and held for ``length`` decisions. Not in the chapter; an option of the agents."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grl_bench.config import AgentConfig, param
from grl_bench.field.kernel import Array


@dataclass(frozen=True)
class ExploreConfig(AgentConfig):
    """The held-random-action schedule (a part of the agents' configs that explore this way)."""

    explore_hold_prob: float = param(0.1, ge=0.0, le=1.0)
    """Probability per decision of starting to hold a uniform random action (0 = never)."""
    explore_hold_decisions: int = param(10, ge=1)
    """How many decisions a random action is held."""

    def make(self, action_dim: int, low: float, high: float) -> HeldRandomExploration:
        """The schedule these hyperparameters describe."""
        return HeldRandomExploration(self.explore_hold_prob, self.explore_hold_decisions, action_dim, low, high)


class HeldRandomExploration:
    """State of the held-random-action schedule."""

    def __init__(self, prob: float, length: int, action_dim: int, low: float, high: float) -> None:
        if not 0.0 <= prob <= 1.0 or length < 1:
            raise ValueError(f"need 0 <= prob <= 1 and length >= 1, got prob={prob}, length={length}")
        self.prob, self.length = prob, length
        self.action_dim, self.low, self.high = action_dim, low, high
        self.remaining = 0
        self.action = np.zeros(action_dim)

    def next(self, rng: np.random.Generator) -> Array | None:
        """The held action for this decision, or None when the agent should act itself."""
        if self.remaining == 0 and self.prob > 0 and rng.random() < self.prob:
            self.remaining = self.length
            self.action = rng.uniform(self.low, self.high, self.action_dim)
        if self.remaining > 0:
            self.remaining -= 1
            return self.action.copy()
        return None

    def state(self) -> tuple[int, Array]:
        """(decisions still to hold, the held action) — for an agent's state_dict."""
        return self.remaining, self.action.copy()

    def load_state(self, state: tuple[int, Array]) -> None:
        """Inverse of :meth:`state`."""
        self.remaining, self.action = int(state[0]), np.array(state[1], dtype=np.float64)

    def reset(self) -> None:
        """Stop holding (episode end)."""
        self.remaining = 0
