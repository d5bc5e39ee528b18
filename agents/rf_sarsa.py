"""``rf_sarsa``: RF-SARSA over the task's hand-made discrete set f_A⁺ (Ch. 7, as restated in Ch. 7a §1.1).

Policy inference (Algorithm 2, step 6): for every a⁽ⁱ⁾ ∈ f_A⁺ form z⁽ⁱ⁾ = (φ(s), x_a⁽ⁱ⁾),
query Q⁺(z⁽ⁱ⁾) (one batched GPR query), and sample from the Boltzmann law
softmax(Q⁺/T). Greedy evaluation takes the argmax.

Learning: the field TD of :mod:`grl_bench.parts.critic` — δ = r + γ Q⁺(s′, a′) − Q⁺(s, a) with
a′ already chosen (SARSA order), particle ω = ((s, a), r + γ Q⁺(s′, a′)), MemoryUpdate,
periodic ARD. Rules the chapter leaves open:

* Chapter 7's "primitive SARSA update" keeps a table Q(s, a); with continuous states a
  table is meaningless, so the field itself supplies Q(s, a) (as in §2.3, Solution 2).
* The decision reward is the mean control-step reward over the action repeat (in [0, 1]).
* Target clipping, n-step replay and ARD are the critic's documented options; preset
  grl_bench.parts.critic.SEED_PRESET (chapter-literal) turns replay off.
* Ties in the Boltzmann law are broken by the generator; T is fixed (no annealing).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

from grl_bench.agent import Agent, TaskUnsupportedError
from grl_bench.config import AgentConfig, param, part
from grl_bench.field.kernel import Array
from grl_bench.parts.critic import FieldConfig, FieldCritic
from grl_bench.parts.policies import boltzmann_choice


@dataclass(frozen=True)
class RFSarsaConfig(AgentConfig):
    """RF-SARSA hyperparameters: the critic's, and the Boltzmann policy's over f_A⁺."""

    critic: FieldConfig = part(FieldConfig)
    """The particle critic."""
    temperature: float = param(0.1, gt=0)
    """T of the Boltzmann policy softmax(Q⁺/T) over f_A⁺."""
    epsilon: float = param(0.05, ge=0.0, le=1.0)
    """Probability of a uniformly random member of f_A⁺ (on top of Boltzmann)."""


class RFSarsa(Agent[RFSarsaConfig]):
    """Discrete RF-SARSA (module docstring)."""

    name = "rf_sarsa"
    Config = RFSarsaConfig
    description = "Ch. 7 baseline: Boltzmann over f_A+, field TD + MemoryUpdate"

    def __init__(self, env: gymnasium.Env, config: RFSarsaConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        if self.info.discrete_actions is None:
            raise TaskUnsupportedError("rf_sarsa needs the task's discrete action set f_A+; this task has none")
        self.actions = np.asarray(self.info.discrete_actions, dtype=np.float64)
        self.critic = FieldCritic(self.obs_dim, self.action_dim, self.config.critic, self.rng, self.info.reward_dims)

    def action_values(self, obs: Array) -> Array:
        """Q⁺(s, a⁽ⁱ⁾) for every a⁽ⁱ⁾ in f_A⁺."""
        return self.critic.value(self.features(obs), self.actions)

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """Boltzmann (or greedy) choice among f_A⁺."""
        cfg = self.config
        q = self.action_values(obs)
        return self.actions[boltzmann_choice(q, cfg.temperature, cfg.epsilon, self.rng, greedy)].copy()

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Field TD with MemoryUpdate."""
        return self.critic.update(self.features(obs), action, reward, self.features(next_obs), next_action,
                                  terminated, episode_end)

    @property
    def particle_count(self) -> int:
        """Particles in Ω."""
        return self.critic.field.size

    def state_dict(self) -> dict:
        """Generator and critic."""
        return {**super().state_dict(), "critic": self.critic.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        self.critic.load_state_dict(state["critic"])
