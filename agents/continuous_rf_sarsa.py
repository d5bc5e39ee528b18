"""``continuous_rf_sarsa``: continuous RF-SARSA with Langevin action inference (seed §2.4, Solution 1).

Action sampling (§2.4 step 2): C chains θ_0 (uniform in the box; one chain warm-started
at the previous action), then K steps of

    θ_k = reflect(θ_{k−1} + ε ∇_θ Q⁺(s, θ_{k−1}) + √(2ελ) ξ_k)

on the field's analytic action gradient (grl_bench.langevin). TD (§2.4 steps 4–6): the
field supplies both Q⁺(s_t, θ_t) and Q⁺(s_{t+1}, θ_{t+1}) — no Q-table — and the particle
((s_t, θ_t), r_t + γ Q⁺(s_{t+1}, θ_{t+1})) goes through MemoryUpdate; ARD every T updates.

Rules the seed leaves open, chosen here:

* **Which sample is the action.** The seed returns θ_K of one chain. We run C chains in
  one batch and act with the end of one chain drawn uniformly — still a sample of
  π ∝ exp(Q⁺/λ) — so C only adds robustness against a chain stuck in a local optimum
  when greedy. **Greedy evaluation** runs the chains at temperature λ·``greedy_temperature_factor``
  and takes the point of highest Q⁺ among all chain points.
* **Initialisation** θ_0 ~ U(box) ("randomly", §2.4), plus a warm start at θ_{t−1}.
* **Box**: chains reflect at the bounds (the seed's update is unbounded).
* **Exploration**: the held random actions of the prototype (option, DESIGN.md §9);
  ``explore_hold_prob=0`` gives the seed's pure Langevin exploration.
* **MALA** correction off by default (the seed uses the unadjusted update).
* The critic's options (target clipping, n-step replay, ARD) as in grl_bench.critic.
"""

from __future__ import annotations

import gymnasium

from grl_bench.agent import Agent
from grl_bench.critic import FieldCritic
from grl_bench.exploration import HeldRandomExploration
from grl_bench.kernel import Array
from grl_bench.langevin_policy import LangevinPolicy, LangevinPolicyConfig


class ContinuousRFSarsa(Agent):
    """Continuous RF-SARSA (module docstring)."""

    name = "continuous_rf_sarsa"
    Config = LangevinPolicyConfig
    description = "Solution 1 (§2.4): Langevin on Q+, field TD, no Q-table"

    def __init__(self, env: gymnasium.Env, config: LangevinPolicyConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        cfg: LangevinPolicyConfig = self.config  # type: ignore[assignment]
        self.critic = FieldCritic(self.obs_dim, self.action_dim, cfg, self.rng)
        self.policy = LangevinPolicy(self.critic, cfg, self.action_dim, self.info.action_low, self.info.action_high)
        self.explore = HeldRandomExploration(cfg.explore_hold_prob, cfg.explore_hold_decisions,
                                             self.action_dim, self.info.action_low, self.info.action_high)

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """Langevin sample of π(θ|s) (or held random exploration when training)."""
        phi = self.features(obs)
        if not greedy:
            held = self.explore.next(self.rng)
            if held is not None:
                self.last_chain = None
                self.policy.previous = held
                return held
        action, self.last_chain = self.policy.sample(phi, self.rng, greedy)
        if not greedy:
            self.policy.previous = action
        return action

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Field TD with MemoryUpdate (§2.4 steps 4–6)."""
        return self.critic.update(self.features(obs), action, reward, self.features(next_obs), next_action,
                                  terminated, episode_end)

    def end_episode(self) -> None:
        """Forget the warm start and the held action."""
        self.policy.previous = None
        self.explore.reset()

    @property
    def particle_count(self) -> int:
        """Particles in Ω."""
        return self.critic.field.size

    def state_dict(self) -> dict:
        """Generator, critic, warm start and exploration state."""
        return {**super().state_dict(), "critic": self.critic.state_dict(), "previous": self.policy.previous,
                "explore": self.explore.state()}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        self.critic.load_state_dict(state["critic"])
        self.policy.previous = state["previous"]
        self.explore.load_state(state["explore"])
