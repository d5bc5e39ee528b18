"""Langevin action inference on a critic's field, shared by every Langevin-based agent
(continuous RF-SARSA, RF-Q-learning, Dyna, successor field, the staged hybrid).

C chains start uniformly in the box (one warm-started at the previous training action),
run K steps of grl_bench.field.langevin, and the action is the end of one chain drawn
uniformly (a sample of π ∝ exp(Q⁺/λ)). Greedy mode samples at λ·greedy_temperature_factor
without the warm start and returns the chain point of highest Q⁺.

Three options of issue 12, all off by default (docs/design.md §3):

* **Directed exploration** (``ucb_bonus`` β > 0): the training chains sample
  π ∝ exp((Q⁺ + β σ)/λ), σ(s, θ) the field's posterior standard deviation
  (ReinforcementField.value_gradient_and_std), so they drift toward actions the memory has
  not seen — the GP-UCB energy. Greedy mode keeps Q⁺ alone. Each step then costs an
  O(C N²) product instead of O(C N).
* **Amortised starts** (``elite_starts`` E > 0): E further chains start at the E points of
  highest energy of the previous training decision's chains (the planner's elites of
  TD-MPC2 / AQL), instead of uniform starts; forgotten at the end of an episode.
* **Spread-relative temperature** (``temperature_spread`` κ > 0): each decision's λ is κ times
  the standard deviation of the energy over the chains' starts, so π ∝ exp(Q⁺/λ) has the same
  contrast whatever the field's scale (the chapter's open question 2: at d_a = 8 Q⁺ varies by
  about one λ over the box and π is nearly uniform). ε is divided by the same ratio, so the
  noise √(2ελ) keeps its configured size and the drift becomes ε λ ∇Q⁺ / (κ sd(Q⁺)), the
  gradient in units of the field's own spread. A flat energy (sd ≤ ``MIN_SPREAD``) keeps the
  configured λ and ε.

:class:`LangevinAgent` is the agent skeleton they share: a critic, this policy on it, held
random exploration while training, and the save/load of those three.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, TypeVar

import gymnasium
import numpy as np

from grl_bench.agent import Agent
from grl_bench.config import AgentConfig, Range, param, part
from grl_bench.field.kernel import Array
from grl_bench.field.langevin import LangevinChain, LangevinSampler
from grl_bench.parts.critic import FieldConfig, FieldCritic
from grl_bench.parts.exploration import ExploreConfig


@dataclass(frozen=True)
class LangevinPolicyConfig(AgentConfig):
    """Hyperparameters of Langevin action inference (a part of the Langevin agents' configs)."""

    step_size: float = param(0.01, gt=0)
    """ε, the Langevin gradient step."""
    temperature: float = param(0.1, gt=0, search=Range(0.01, 1.0, log=True))
    """λ of π(θ|s) ∝ exp(Q⁺(s, θ)/λ)."""
    langevin_steps: int = param(10, ge=0)
    """K_sample, Langevin steps per decision."""
    n_chains: int = param(8, ge=1)
    """C, chains run in one batch."""
    metropolis: bool = False
    """MALA correction of each Langevin step."""
    greedy_temperature_factor: float = param(0.1, gt=0)
    """Greedy evaluation samples at λ times this factor and takes the best chain point."""
    ucb_bonus: float = param(0.0, ge=0)
    """β of the training chains' energy Q⁺ + β σ (σ the field's posterior std; 0 = Q⁺ alone)."""
    elite_starts: int = 0
    """Chains started at the previous training decision's best chain points (0 = none; < n_chains)."""
    temperature_spread: float = param(0.0, ge=0)
    """κ: λ of each decision = κ · sd of the energy over the chains' starts, ε scaled by the same
    ratio so the noise stays √(2ελ) (0 = the fixed λ = ``temperature``)."""
    train_gradient: bool = True
    """False: the training chains drop ∇_θ (random walks from their starts, so the behaviour policy
    explores as under ``gradient_scale=0``) while greedy evaluation keeps ``gradient_scale``'s
    drift (the issue-22 ablation that separates exploration from exploitation)."""
    gradient_scale: float = 1.0
    """Factor on ∇_θ of the energy in every Langevin step: 1 is the sampler of the chapter; 0 is
    the ablation of issue 22 (the chains become random walks and only the selection by Q⁺ is left;
    MALA then targets the same law with a random-walk proposal); −1 reverses the drift."""
    single_precision: bool = True
    """The chains evaluate Q⁺ in float32 (about 2–3× faster at N = 3000; the values' relative error,
    about 10⁻⁶, is far below the chains' noise √(2ελ); grl_bench.field.maximise, "Single precision").
    The UCB energy (``ucb_bonus`` > 0) is always float64."""

    def _check(self) -> None:
        self._require(0 <= self.elite_starts < self.n_chains, "elite_starts", "0 <= elite_starts < n_chains")


@dataclass(frozen=True)
class LangevinAgentConfig(AgentConfig):
    """The config of an agent that acts by Langevin inference on a particle critic: its three parts
    (``continuous_rf_sarsa`` changes only its defaults, to its tuned values; the other Langevin agents
    add their own fields)."""

    critic: FieldConfig = part(FieldConfig)
    """The particle critic (grl_bench.parts.critic.FieldConfig)."""
    langevin: LangevinPolicyConfig = part(LangevinPolicyConfig)
    """The Langevin sampler of the actions."""
    explore: ExploreConfig = part(ExploreConfig)
    """Held random actions while training."""


MIN_SPREAD = 1e-8
"""Below this sd of the energy at the starts, ``temperature_spread`` keeps the configured λ."""


def spread_scaled(sampler: LangevinSampler, kappa: float, start_values: Array,
                  reference_temperature: float) -> LangevinSampler:
    """``sampler`` with λ → λ·r and ε → ε/r, r = κ·sd(start_values)/reference_temperature.

    The noise √(2ελ) is unchanged and the training sampler's λ becomes κ·sd exactly (the greedy
    sampler's, a fixed fraction of the training λ, keeps that fraction). r = 1 when the energy
    is flat at the starts (sd ≤ MIN_SPREAD).
    """
    sd = float(np.std(start_values))
    if sd <= MIN_SPREAD:
        return sampler
    r = kappa * sd / reference_temperature
    return replace(sampler, step_size=sampler.step_size / r, temperature=sampler.temperature * r)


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
        if config.ucb_bonus > 0 and not hasattr(critic, "optimistic_value_and_grad_fn"):
            raise ValueError(f"ucb_bonus={config.ucb_bonus} needs a critic with a posterior std; "
                             f"{type(critic).__name__} has none (valid: ucb_bonus=0)")
        self.previous: Array | None = None
        self.elites: Array | None = None

    def reset(self) -> None:
        """Forget the warm start and the elites (end of an episode)."""
        self.previous = None
        self.elites = None

    def sample(self, phi_s: Array, rng: np.random.Generator, greedy: bool = False) -> tuple[Array, LangevinChain]:
        """Run the chains at φ(s); returns (action, chain)."""
        cfg = self.config
        C, E = cfg.n_chains, cfg.elite_starts
        theta0 = rng.uniform(self.low, self.high, (C, self.action_dim))
        if not greedy:
            if self.previous is not None:
                theta0[0] = self.previous
            if self.elites is not None:
                theta0[1: 1 + len(self.elites)] = self.elites
        sampler = self.greedy_sampler if greedy else self.sampler
        if greedy or cfg.ucb_bonus == 0:
            energy = self.critic.value_and_grad_fn(phi_s, dtype=np.float32 if cfg.single_precision else np.float64)
        else:
            energy = self.critic.optimistic_value_and_grad_fn(phi_s, cfg.ucb_bonus)
        scale = cfg.gradient_scale if greedy or cfg.train_gradient else 0.0
        if scale != 1.0:
            energy = _scaled_gradient(energy, scale)
        start = None
        if cfg.temperature_spread > 0:
            theta0 = np.clip(theta0, self.low, self.high)
            start = energy(theta0)
            sampler = spread_scaled(sampler, cfg.temperature_spread, start[0], cfg.temperature)
        chain = sampler.sample(energy, theta0, rng, start)
        if E and not greedy:
            best = np.argsort(chain.values.reshape(-1))[::-1][:E]
            self.elites = chain.points.reshape(-1, self.action_dim)[best].copy()
        if greedy:
            k, c = np.unravel_index(int(np.argmax(chain.values)), chain.values.shape)
            action = chain.points[k, c].copy()
        else:
            action = chain.final[rng.integers(C)].copy()
        return action, chain


def _scaled_gradient(energy: Any, scale: float) -> Any:
    """The energy θ → (E, scale·∇E): the drift of every Langevin step times ``scale``."""

    def f(theta: Array) -> tuple[Array, Array]:
        e, g = energy(theta)
        return e, scale * g

    return f


LC = TypeVar("LC", bound=LangevinAgentConfig)
"""The config type of a Langevin agent."""


class LangevinAgent(Agent[LC]):
    """Skeleton of the agents that act by Langevin inference on a particle critic.

    It builds ``self.critic`` (:meth:`make_critic`; a :class:`FieldCritic` unless overridden),
    ``self.policy`` (a :class:`LangevinPolicy` on it) and ``self.explore`` (held random
    actions while training), in that order. :meth:`act` is the Langevin action with held
    exploration, :meth:`update` the critic's TD update; subclasses override what they change
    and extend :meth:`end_episode`, :meth:`state_dict` and :meth:`load_state_dict` with
    ``super()``.
    """

    Config = LangevinAgentConfig

    def __init__(self, env: gymnasium.Env, config: LC | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        cfg = self.config
        low, high = self.info.action_low, self.info.action_high
        self.critic = self.make_critic()
        # LangevinPolicy needs only the critic's ``value_and_grad_fn``.
        self.policy = LangevinPolicy(self.critic, cfg.langevin, self.action_dim, low, high)
        self.explore = cfg.explore.make(self.action_dim, low, high)

    def make_critic(self) -> Any:
        """The critic the policy samples from (called once, in ``__init__``)."""
        return FieldCritic(self.obs_dim, self.action_dim, self.config.critic, self.rng, self.info.reward_dims)

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """Langevin sample of π(θ|s) ∝ exp(Q⁺/λ) (or a held random action when training)."""
        return self.langevin_action(self.features(obs), greedy)

    def langevin_action(self, phi: Array, greedy: bool) -> Array:
        """The Langevin action at φ(s): held exploration first when training; records the chain."""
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
        """The critic's TD update with MemoryUpdate (§2.4 steps 4–6)."""
        return self.critic.update(self.features(obs), action, reward, self.features(next_obs), next_action,
                                  terminated, episode_end)

    def end_episode(self) -> None:
        """Forget the warm start, the elites and the held action."""
        self.policy.reset()
        self.explore.reset()

    @property
    def particle_count(self) -> int:
        """Particles in Ω."""
        return self.critic.field.size

    def state_dict(self) -> dict[str, Any]:
        """Generator, critic, warm start and exploration state."""
        return {**super().state_dict(), "critic": self.critic.state_dict(), "previous": self.policy.previous,
                "elites": self.policy.elites, "explore": self.explore.state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        self.critic.load_state_dict(state["critic"])
        self.policy.previous = state["previous"]
        self.policy.elites = state.get("elites")  # absent in checkpoints written before elite_starts
        self.explore.load_state(state["explore"])
