"""Langevin action inference on a critic's field, shared by every Langevin-based agent
(continuous RF-SARSA, RF-Q-learning, Dyna, successor field, the staged hybrid).

C chains start uniformly in the box (one warm-started at the previous training action),
run K steps of grl_bench.langevin, and the action is the end of one chain drawn
uniformly (a sample of π ∝ exp(Q⁺/λ)). Greedy mode samples at λ·greedy_temperature_factor
without the warm start and returns the chain point of highest Q⁺.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grl_bench.critic import FieldConfig, FieldCritic
from grl_bench.kernel import Array
from grl_bench.langevin import LangevinChain, LangevinSampler


@dataclass(frozen=True)
class LangevinPolicyConfig(FieldConfig):
    """Hyperparameters of Langevin action inference on top of the critic's."""

    step_size: float = 0.01
    """ε, the Langevin gradient step."""
    temperature: float = 0.1
    """λ of π(θ|s) ∝ exp(Q⁺(s, θ)/λ)."""
    langevin_steps: int = 10
    """K_sample, Langevin steps per decision."""
    n_chains: int = 8
    """C, chains run in one batch."""
    metropolis: bool = False
    """MALA correction of each Langevin step."""
    greedy_temperature_factor: float = 0.1
    """Greedy evaluation samples at λ times this factor and takes the best chain point."""
    explore_hold_prob: float = 0.1
    """Probability per decision of starting to hold a uniform random action."""
    explore_hold_decisions: int = 10
    """How many decisions a random action is held."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name, ok in {
            "step_size": self.step_size > 0,
            "temperature": self.temperature > 0,
            "langevin_steps": self.langevin_steps >= 0,
            "n_chains": self.n_chains >= 1,
            "greedy_temperature_factor": self.greedy_temperature_factor > 0,
            "explore_hold_prob": 0.0 <= self.explore_hold_prob <= 1.0,
            "explore_hold_decisions": self.explore_hold_decisions >= 1,
        }.items():
            if not ok:
                raise ValueError(f"invalid {name}={getattr(self, name)!r} in {type(self).__name__}")


class LangevinPolicy:
    """Langevin action inference on a critic's field (shared by the Langevin-based agents)."""

    def __init__(self, critic: FieldCritic, config: LangevinPolicyConfig, action_dim: int,
                 low: float, high: float) -> None:
        self.critic = critic
        self.config = config
        self.action_dim = action_dim
        self.low, self.high = low, high
        self.sampler = LangevinSampler(config.step_size, config.temperature, config.langevin_steps,
                                       config.metropolis, low, high)
        self.greedy_sampler = LangevinSampler(
            config.step_size, config.temperature * config.greedy_temperature_factor, config.langevin_steps,
            config.metropolis, low, high)
        self.previous: Array | None = None

    def sample(self, phi_s: Array, rng: np.random.Generator, greedy: bool = False) -> tuple[Array, LangevinChain]:
        """Run the chains at φ(s); returns (action, chain)."""
        C = self.config.n_chains
        theta0 = rng.uniform(self.low, self.high, (C, self.action_dim))
        if self.previous is not None and not greedy:
            theta0[0] = self.previous
        sampler = self.greedy_sampler if greedy else self.sampler
        chain = sampler.sample(self.critic.value_and_grad_fn(phi_s), theta0, rng)
        if greedy:
            k, c = np.unravel_index(int(np.argmax(chain.values)), chain.values.shape)
            action = chain.points[k, c].copy()
        else:
            action = chain.final[rng.integers(C)].copy()
        return action, chain
