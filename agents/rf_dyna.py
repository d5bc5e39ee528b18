"""``rf_dyna``: Dyna-style planning with a particle-GP model of the transitions (Ch. 7a §7.2).

The chapter's Dyna-Q analogue: (1) direct learning from real experience, as continuous RF-SARSA;
(2) model learning — particles encoding (s, θ) → (r, s′); (3) planning — TD updates on
simulated experience. One real decision:

1. act with the Langevin policy (grl_bench.parts.langevin_policy);
2. direct RL: the critic's SARSA update with MemoryUpdate, n-step replay, ARD
   (grl_bench.parts.critic.FieldCritic.update);
3. model learning: the outcome (r, 1[terminated], φ(s′) − φ(s)) of z = (φ(s), θ) goes into a
   second, separate particle GP (grl_bench.parts.dynamics_model.DynamicsModel — one multi-output
   GP, one P, an N × (2 + d_s) coefficient matrix), by the same associate-or-insert rule;
4. planning: ``plan_steps`` simulated transitions — start states ŝ drawn uniformly from the
   model's particles (real states), actions θ̂ uniform in the box or from the Langevin policy,
   model-predicted (r̂, ŝ′), next actions θ̂′ from the Langevin policy at ŝ′ — each reinforced
   with the TD target clip(r̂ + γ Q⁺(ŝ′, θ̂′)) through FieldCritic.reinforce (MemoryUpdate).

Rules the chapter leaves open, chosen here:

* **What is modelled.** The decision reward r̄, termination and the displacement in feature
  space φ(s′) − φ(s) (the GP prior mean 0 then means "nothing moves" far from data, rather
  than "jump to the origin"). The chapter says "query Q⁺(s, θ) to predict r"; Q⁺ is a value,
  not a reward, so the reward is a model output of its own.
* **Model kernel**: fixed RBF, lengthscales ``model_state_lengthscale`` / ``model_action_lengthscale``
  (φ units / box units), σ_f² ``model_signal_variance``, σ_n² ``model_noise_variance`` — no ARD
  (the critic's ARD fits a value, not these outputs).
* **Model memory**: capacity ``model_capacity``, association threshold ``model_tau`` (high, so
  nearly every new input is kept: the model wants coverage), step ``model_eta``, LRU eviction —
  in effect a bounded window of recent distinct transitions.
* **Trust**: a simulated transition is used only when the model's posterior variance at (ŝ, θ̂)
  is below ``plan_max_variance`` (as a fraction of σ_f²); others are dropped (not replaced). The gate
  is decided by two exact bounds on the variance where they settle it, the O(N²) product only for the
  rest (grl_bench.field.ReinforcementField.posterior_variance_below): the same decisions, and at
  PointMass-d8, where the uniform plan actions are far from every model particle, no product at all
  (the plan's share of a decision 18 % → 8 %, leaderboards/ablations/cost39/perf_agents_d8_98c35e4_rf_dyna_pair.txt;
  with the float32 Langevin chains rf_dyna went from 2.47× to 1.62–2.11× the cheapest field agent over
  the committed runs, docs/results.md). In a one-off probe (a full model memory after 600 decisions, not
  committed) the gate dropped every planned transition at d8: uniform actions in an 8-D box are not
  near the data, so planning at d8 does little under this rule (at PointMass-d2 it kept 98 %).
  Planning starts once the model holds ``plan_min_particles``. Default 0.5; the stricter 0.2
  scored 0.29/0.56/0.51 on PointMass-d2 at 20k env steps (seeds 0–2) against 0.78/0.75/0.62,
  and on Navigation-Polar at 3000 decisions SPL 0.64/0/0/0 (seeds 0–3) against 0/0.17 (0/1).
* **Simulated termination**: predicted P(terminated) > ½ means no bootstrap. Predicted rewards
  are clipped to the range of real rewards seen; targets get the critic's clipping.
* **Simulated updates are 1-step SARSA**, θ̂′ from the behaviour's Langevin sampler (batched over
  the simulated states), targets computed under the field before the batch's MemoryUpdates.
* **Simulated transitions do not insert** (``plan_inserts=False``): they only move particles
  already associated with (ŝ, θ̂) — the model propagates values between the particles real
  experience placed, and simulated points (uniform θ̂ are mostly novel) do not compete with real
  ones for the memory's capacity under LRU eviction. ``plan_inserts=True`` lets them insert.
* **ARD** off, the critic's default (grl_bench.parts.critic); with ARD every 500 updates the seed-0
  score on PointMass-d2 at 15k env steps was −0.04, without 0.40.
* Exploration, box, MALA as in ``continuous_rf_sarsa``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

from grl_bench.config import param
from grl_bench.field.kernel import ARDRBFKernel, Array
from grl_bench.field.maximise import field_value_and_grad
from grl_bench.parts.dynamics_model import DynamicsModel
from grl_bench.parts.langevin_policy import LangevinAgent, LangevinAgentConfig

PLAN_ACTIONS = ("uniform", "policy")


@dataclass(frozen=True)
class RFDynaConfig(LangevinAgentConfig):
    """RF-Dyna hyperparameters: the critic's and Langevin policy's, plus the model's and planner's."""

    plan_steps: int = param(8, ge=0)
    """Simulated TD updates per real decision (0 = continuous RF-SARSA plus an idle model)."""
    plan_actions: str = param("uniform", choices=PLAN_ACTIONS)
    """Actions at simulated start states: 'uniform' in the box or 'policy' (Langevin samples)."""
    plan_min_particles: int = param(50, ge=1)
    """Model particles needed before planning starts."""
    plan_max_variance: float = param(0.5, gt=0.0, le=1.0)
    """Use a simulated transition only where the model's posterior variance / σ_f² is below this."""
    plan_inserts: bool = False
    """Simulated transitions may insert particles (False: they only move associated particles)."""
    model_capacity: int = param(1000, ge=1)
    """Particles of the transition model."""
    model_state_lengthscale: float = param(2.0, gt=0)
    """Model kernel lengthscale of every state dim (φ units)."""
    model_action_lengthscale: float = param(0.7, gt=0)
    """Model kernel lengthscale of every action dim (box units)."""
    model_signal_variance: float = param(1.0, gt=0)
    """σ_f² of the model kernel."""
    model_noise_variance: float = param(0.01, gt=0)
    """σ_n² of the model GP (outputs: reward, termination, φ-displacement)."""
    model_tau: float = param(0.95, gt=0.0, le=1.0)
    """Association threshold of the model's MemoryUpdate (high: keep nearly every transition)."""
    model_eta: float = param(0.5, gt=0.0, le=1.0)
    """Step of associated model particles toward an observed outcome."""


class RFDyna(LangevinAgent[RFDynaConfig]):
    """Dyna-style RF agent (module docstring)."""

    name = "rf_dyna"
    Config = RFDynaConfig
    description = "§7.2: continuous RF-SARSA + particle-GP transition model + simulated TD updates"

    def __init__(self, env: gymnasium.Env, config: RFDynaConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        cfg = self.config
        ls = np.concatenate([np.full(self.obs_dim, cfg.model_state_lengthscale),
                             np.full(self.action_dim, cfg.model_action_lengthscale)])
        self.model = DynamicsModel(ARDRBFKernel.from_lengthscales(ls, cfg.model_signal_variance), self.obs_dim,
                                   cfg.model_capacity, cfg.model_noise_variance, cfg.model_tau, cfg.model_eta)
        self.simulated = 0

    def policy_actions(self, phi_states: Array) -> Array:
        """One Langevin sample of π(θ|ŝ) per row of ``phi_states`` (B, d_s): one chain per state from a
        uniform start, all B chains in one batch. (The end of one chain picked at random among C
        independent ones has the law of one chain's end, so running one costs 1/C and samples the same.)"""
        B = phi_states.shape[0]
        low, high = self.info.action_low, self.info.action_high
        theta0 = self.rng.uniform(low, high, (B, self.action_dim))
        dtype = np.float32 if self.config.langevin.single_precision else np.float64  # as the behaviour's chains
        vg = field_value_and_grad(self.critic.field, phi_states, dtype)
        return self.policy.sampler.sample(vg, theta0, self.rng).final

    def plan(self) -> int:
        """``plan_steps`` simulated TD updates from model predictions; returns how many were used."""
        cfg = self.config
        if cfg.plan_steps == 0 or self.model.size < cfg.plan_min_particles:
            return 0
        low, high = self.info.action_low, self.info.action_high
        states = self.model.stored_states()[self.rng.integers(self.model.size, size=cfg.plan_steps)].copy()
        if cfg.plan_actions == "uniform":
            thetas = self.rng.uniform(low, high, (cfg.plan_steps, self.action_dim))
        else:
            thetas = self.policy_actions(states)
        keep = self.model.trusted(states, thetas, cfg.plan_max_variance)
        if not keep.any():
            return 0
        states, thetas = states[keep], thetas[keep]
        r_hat, term_p, next_states = self.model.mean(states, thetas)
        r_hat = np.clip(r_hat, self.critic.r_min, self.critic.r_max)
        terminal = term_p > 0.5
        next_thetas = self.policy_actions(next_states)
        boot = self.critic.field.value(np.hstack([next_states, next_thetas]))
        targets = np.atleast_1d(self.critic.clip(r_hat + self.critic.gamma * np.where(terminal, 0.0, boot)))
        used = 0
        Z = np.hstack([states, thetas])
        if cfg.plan_inserts:
            for z, y in zip(Z, targets, strict=True):
                self.critic.reinforce(z, float(y))
            used = len(Z)
        else:  # only associates: no particle moves, so one kernel block serves every check and update
            field = self.critic.field
            K = field.cross_kernel(Z)
            for z, y, k in zip(Z, targets, K, strict=True):
                if np.any(k >= self.critic.memory_update.tau * field.kernel.signal_variance):
                    self.critic.reinforce(z, float(y), k)
                    used += 1
        self.simulated += used
        return used

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Direct field TD, model learning, then planning."""
        phi, phi2 = self.features(obs), self.features(next_obs)
        stats = self.critic.update(phi, action, reward, phi2, next_action, terminated, episode_end)
        self.model.observe(phi, np.asarray(action, dtype=np.float64), reward, phi2, terminated)
        used = self.plan()
        return {**stats, "simulated": float(used), "model_particles": float(self.model.size)}

    def state_dict(self) -> dict:
        """Generator, critic, model, warm start and exploration state."""
        return {**super().state_dict(), "model": self.model.state_dict(), "simulated": self.simulated}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        self.model.load_state_dict(state["model"])
        self.simulated = int(state["simulated"])
