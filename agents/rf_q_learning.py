"""``rf_q_learning``: Q-learning in RKHS — the off-policy field update with a max over θ′ (Ch. 7a §7.1).

The chapter replaces SARSA's target by Q-learning's,

    δ = r + γ max_θ′ Q⁺(s′, θ′) − Q⁺(s, θ),      θ* = argmax_θ Q⁺(s′, θ)

found "by gradient ascent or Langevin sampling". One decision:

1. act with the Langevin behaviour policy (grl_bench.parts.langevin_policy, as continuous RF-SARSA);
2. θ* ← max over C starts at s′ (grl_bench.field.maximise: projected gradient ascent with
   backtracking, batched chains, best evaluated point; or low-temperature Langevin);
3. the particle ((s, θ), clip(r + γ Q⁺(s′, θ*))) goes through MemoryUpdate — the critic's
   ordinary update (grl_bench.parts.critic.FieldCritic.update) with θ* in place of the behaviour's θ′;
4. replay: ``replay_per_step`` stored transitions, their targets recomputed with the max under
   the current field — for 1-step returns sound off-policy, because the Q-learning target does
   not depend on the behaviour's θ′ (SARSA's replay is not: its stored θ′ came from an older
   policy); the default n-step return trades some of that soundness for speed (below).

Rules the chapter leaves open, chosen here:

* **Starts of the max.** Online: ``max_starts`` uniform points in the box plus the behaviour's
  θ′ at s′ (the action the runner already chose). Since the result is the best *evaluated*
  point, max_θ′ Q⁺(s′, θ′) ≥ Q⁺(s′, θ′_behaviour): the online target is never below the SARSA
  target. Replayed: the θ* cached with the transition plus ``replay_max_starts`` uniform points,
  so the target is never below Q⁺(s′, θ*) under the current field.
* **Cost.** The max is most of a decision's work: one for the online target and one per replayed
  target, each over C chains × (``max_steps`` + 1) evaluations of the whole field. Issue 39 cut it
  so that a decision costs about what the other field agents' does: the online max has 3 uniform
  starts plus the behaviour's θ′ and 5 ascent steps (were 8 and 15; 3 since, below); a transition is stored with the
  θ* its online max found, and its replayed max starts from that θ* and 2 uniform points
  (``replay_max_starts``; were 8 plus the stored θ′) — a cache: the replayed target's max is never
  below Q⁺(s′, θ*) under the current field. On PointMass-d2 at 100k env steps (seeds 0–2) the old
  maximiser scored 0.70 / 0.83 / 0.56, this one 0.71 / 0.47 / 0.87, and the cache alone (0 uniform
  starts) 0.36 / 0.59 / 0.34 at about the same cost per decision
  (leaderboards/ablations/cost39/README.md). Two amortisations are built and off
  (``max_from_chain``: the online max starts from the behaviour's own best Langevin point at s′;
  ``replay_write_back``: a replayed max writes its θ* back to the cache). Both cost score where
  measured (PointMass-d2, 100k env steps, seeds 0–2, against 0.71 / 0.47 / 0.87 for the default):
  ``max_from_chain`` with no uniform online start 0.41 / 0.33 / 0.34; with ``replay_write_back`` and 1
  uniform replay start 0.43 / 0.24 / 0.23; both with the cache alone and 3 ascent steps
  0.20 / 0.21 / 0.38 (leaderboards/ablations/cost39/round2/). The uniform starts are what the
  max needs, and they are its cost. So the cut that meets issue 39's target (≤ 2× the cheapest field
  agent per decision at d8) is precision, not starts: the search sums the field in float32
  (``max_single_precision``; in a one-off probe on a full memory at N = 3000, d_a = 8, about 2.5× faster,
  landing on the float64 search's θ* to 10⁻⁷) and the value at the θ* it found, and at the behaviour's θ′, is
  evaluated again in float64, so the target is exact and never below the SARSA target
  (docs/design.md §7). With the Langevin chains in float32 too, a decision cost 2.48× → 1.94× the
  cheapest (leaderboards/ablations/cost39/perf_agents_d8_877f32b.txt), and 1.79–2.21× over four runs:
  on the 2× line, not below it. So the ascent has 3 steps now (were 5): 1.84× against 1.97× in one run
  (perf_agents_d8_18b8c06_steps3_k128.txt against …_defaults.txt), and on PointMass-d2 at 100k env steps
  (seeds 0–5, 5 evaluation episodes) 0.56 / 0.58 / 0.48 / 0.35 / 0.87 / 0.33 (mean 0.53) against
  0.06 / 0.67 / 0.75 / 0.43 / 0.67 / 0.41 (0.50) with 5 steps (leaderboards/ablations/cost39/round3/).
* **Method.** ``max_method="ascent"`` (default): projected gradient ascent with Armijo
  backtracking (step ``max_step_size`` is an upper bound), ``max_steps`` iterations.
  ``"langevin"``: ``max_steps`` Langevin steps at temperature ``max_temperature`` from the
  same starts (grl_bench.field.langevin), best chain point.
* **Replay with n-step returns** is the *uncorrected* n-step Q-learning return
  Σ_{k<n} γ^k r_{j+k} + γ^n max_θ Q⁺(s_{j+n}, θ) (as in Rainbow/R2D2): for n > 1 the
  intermediate rewards come from the behaviour policy, so it is biased off-policy; n = 1 is
  exact Q-learning. Default n = 8 (the critic's SARSA n): normalised scores on PointMass-d2 at
  15k env steps, seeds 0–3, n = 1: 0.31/0.48/0.55/0.06; n = 4: 0.45/0.55/0.56/0.47;
  n = 8: 0.26/0.65/0.19/0.90 — n ≥ 4 propagates the reward faster than the bias costs — and
  on Navigation-Polar at 3000 decisions (seed 0) only n = 8 of the three reached the flag
  (SPL 0.24). Episode boundaries and terminals stop the
  sum (grl_bench.parts.replay.TransitionReplay's rule). The critic's own SARSA replay is switched off.
* **Greedy evaluation** (``greedy_by_max=True``) acts with θ* = argmax_θ Q⁺(s, θ) by the same
  maximiser — the greedy policy Q-learning learns the value of; ``False`` uses the Langevin
  policy's greedy mode (low-temperature chains, best point).
* **Overestimation.** A max over a noisy GP mean is biased upward; the critic's target
  clipping to [r_min/(1−γ), r_max/(1−γ)] bounds it (docs/design.md §9, lesson 2). No double-Q.
* **ARD** off, the critic's default (grl_bench.parts.critic: the marginal likelihood of bootstrapped
  targets drives the lengthscales to their lower bound). Measured here too: with ARD every 500
  updates the fit on PointMass-d2 reached every ℓ = 0.05 with σ_f² ≈ 30–300 by decision 1000
  and filled the memory; the seed-0 score at 15k env steps (n = 1) was −0.12 with ARD, 0.31 without.
* **Exploration, box, MALA** as in ``continuous_rf_sarsa`` (held random actions, reflecting
  chains, MALA off).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

from grl_bench.config import param
from grl_bench.field.kernel import Array
from grl_bench.field.langevin import LangevinSampler
from grl_bench.field.maximise import best_per_problem, exact_values, field_value_and_grad, maximise_field_batch
from grl_bench.parts.critic import FieldCritic
from grl_bench.parts.langevin_policy import LangevinAgent, LangevinAgentConfig
from grl_bench.parts.replay import TransitionReplay

MAX_METHODS = ("ascent", "langevin")


@dataclass(frozen=True)
class RFQLearningConfig(LangevinAgentConfig):
    """RF-Q-learning hyperparameters: the critic's and Langevin policy's, plus the maximiser's."""

    max_starts: int = param(3, ge=0)
    """Uniform starts of the online max over θ′, besides the behaviour's θ′ or, with ``max_from_chain``,
    the best point of its Langevin chains (module docstring, "Cost")."""
    max_from_chain: bool = False
    """The online max starts from the best point the behaviour's own Langevin chains at s′ evaluated
    (the same field, so the max is never below it) instead of θ′; a held random action has no
    chain and starts from θ′ (module docstring, "Cost")."""
    replay_max_starts: int = param(2, ge=0)
    """Uniform starts of a replayed target's max, besides the θ* cached with the transition (0: the
    cache alone, which cost the final score on PointMass-d2 0.68 → 0.43 without ``replay_write_back``;
    module docstring, "Cost")."""
    replay_write_back: bool = False
    """A replayed max writes its θ* back to the transition's cache, so the next replay of it goes on
    from there (a persistent maximiser; module docstring, "Cost")."""
    max_steps: int = param(3, ge=0)
    """Iterations of the maximiser (ascent steps or Langevin steps)."""
    max_step_size: float = param(0.05, gt=0)
    """Largest ascent step η (backtracking shrinks it); the Langevin ε for ``max_method='langevin'``."""
    max_backtracking: bool = True
    """Armijo backtracking of the ascent step (False: fixed step ``max_step_size``)."""
    max_method: str = param("ascent", choices=MAX_METHODS)
    """'ascent' (projected gradient ascent) or 'langevin' (low-temperature chains, best point)."""
    max_temperature: float = param(0.005, gt=0)
    """λ of the Langevin maximiser."""
    greedy_by_max: bool = True
    """Greedy evaluation acts with argmax_θ Q⁺(s, θ) by the maximiser (else the policy's greedy mode)."""
    max_single_precision: bool = True
    """The maximiser's search evaluates the field in float32 (about 3× faster at N = 3000, d_a = 8), and
    the value at the θ* it finds is evaluated again in float64, so every TD target is exact
    (grl_bench.field.maximise, "Single precision"; module docstring, "Cost")."""


class RFQLearning(LangevinAgent[RFQLearningConfig]):
    """Q-learning on the reinforcement field (module docstring)."""

    name = "rf_q_learning"
    Config = RFQLearningConfig
    description = "§7.1: off-policy field TD with max over θ' by gradient ascent, Langevin behaviour"

    def __init__(self, env: gymnasium.Env, config: RFQLearningConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        cfg = self.config
        self.replay = (TransitionReplay(cfg.critic.replay_capacity, self.obs_dim + self.action_dim)
                       if cfg.critic.replay_per_step else None)
        low, high = self.info.action_low, self.info.action_high
        self.max_sampler = LangevinSampler(cfg.max_step_size, cfg.max_temperature, cfg.max_steps, False, low, high)
        self.chain_state: Array | None = None

    def make_critic(self) -> FieldCritic:
        """The field critic without its own (SARSA) replay: replay here recomputes max targets."""
        return FieldCritic(self.obs_dim, self.action_dim, self.config.critic.replace(replay_per_step=0), self.rng,
                           self.info.reward_dims)

    # ------------------------------------------------------------------ the max
    def max_value(self, phi_states: Array, extra_starts: Array | None = None,
                  uniform_starts: int | None = None) -> tuple[Array, Array]:
        """(θ* (B, d_a), max_θ Q⁺ (B,)) at each row of ``phi_states`` (B, d_s), batched.

        Starts: ``uniform_starts`` (default ``max_starts``) uniform points, plus row b of
        ``extra_starts`` (B, d_a) if given (at least one start in all).
        """
        cfg = self.config
        phi_states = np.atleast_2d(phi_states)
        B = phi_states.shape[0]
        low, high = self.info.action_low, self.info.action_high
        n_uniform = cfg.max_starts if uniform_starts is None else uniform_starts
        if extra_starts is None:
            n_uniform = max(n_uniform, 1)
        starts = self.rng.uniform(low, high, (B, n_uniform, self.action_dim))
        if extra_starts is not None:
            starts = np.concatenate([np.atleast_2d(extra_starts)[:, None, :], starts], axis=1)
        C = starts.shape[1]
        field = self.critic.field
        vg = field_value_and_grad(field, phi_states, np.float32 if cfg.max_single_precision else np.float64)
        if cfg.max_method == "ascent":
            best, value = maximise_field_batch(vg, starts, cfg.max_steps, cfg.max_step_size, low, high,
                                               cfg.max_backtracking)
        else:
            chain = self.max_sampler.sample(vg, starts.reshape(B * C, self.action_dim), self.rng)
            best, value = best_per_problem(chain.points, chain.values, B)
        best = np.asarray(best, dtype=np.float64)
        if cfg.max_single_precision and field.size:
            if extra_starts is None:
                value = exact_values(field, phi_states, best)  # the target's value exact, at the θ* found
            else:  # and never below the extra start's, compared in float64 (one evaluation of both)
                extra = np.clip(np.atleast_2d(extra_starts), low, high)
                value, at_extra = exact_values(field, np.vstack([phi_states, phi_states]),
                                               np.vstack([best, extra])).reshape(2, B)
                take = at_extra > value
                best[take], value[take] = extra[take], at_extra[take]
        return best, value

    # ------------------------------------------------------------------ acting
    def act(self, obs: Array, greedy: bool = False) -> Array:
        """Training: Langevin sample of π(θ|s) (or a held random action); greedy: argmax by the maximiser."""
        cfg = self.config
        phi = self.features(obs)
        if greedy and cfg.greedy_by_max:
            self.last_chain = None
            return self.max_value(phi[None])[0][0]
        action = self.langevin_action(phi, greedy)
        self.chain_state = phi  # where last_chain ran (max_from_chain uses it only at that state)
        return action

    def online_start(self, phi2: Array, next_action: Array) -> Array:
        """The non-uniform start of the online max at s′: θ′, or with ``max_from_chain`` the best point
        of the behaviour's Langevin chains when they ran at s′ on this field."""
        chain = self.last_chain
        if (self.config.max_from_chain and chain is not None and self.chain_state is not None
                and np.array_equal(self.chain_state, phi2)):
            k, c = np.unravel_index(int(np.argmax(chain.values)), chain.values.shape)
            return chain.points[k, c]
        return next_action

    # ------------------------------------------------------------------ learning
    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Q-learning TD with MemoryUpdate at (s, θ), then replay with recomputed max targets."""
        cfg = self.config
        phi, phi2 = self.features(obs), self.features(next_obs)
        action, next_action = np.asarray(action, dtype=np.float64), np.asarray(next_action, dtype=np.float64)
        if terminated:
            theta_star = next_action
        else:
            theta_star = self.max_value(phi2[None], self.online_start(phi2, next_action)[None])[0][0]
        stats = self.critic.update(phi, action, reward, phi2, theta_star, terminated, episode_end)
        if self.replay is not None:
            # the transition keeps θ* (not the behaviour's θ′): its replayed max starts there
            rep = self.replay
            rep.add(np.concatenate([phi, action]), reward, np.concatenate([phi2, theta_star]), terminated, episode_end)
            idx = self.rng.integers(0, rep.size, size=cfg.critic.replay_per_step)
            idx = (rep.head - rep.size + idx) % rep.capacity
            G, last, boot_w = rep.nstep_returns(idx, self.critic.gamma, cfg.critic.n_step)
            ds = self.obs_dim
            Zb = rep.z_next[last]
            if self.critic.field.size:
                best, value = self.max_value(Zb[:, :ds], Zb[:, ds:], cfg.replay_max_starts)
                if cfg.replay_write_back:
                    rep.z_next[last, ds:] = best
            else:
                value = np.full(last.size, self.critic.field.prior_mean)
            for zj, yj in zip(rep.z[idx], np.atleast_1d(self.critic.clip(G + boot_w * value)), strict=True):
                self.critic.reinforce(zj, float(yj))
        return stats

    def state_dict(self) -> dict:
        """Generator, critic, replay, warm start and exploration state."""
        rep = None
        if self.replay is not None:
            r = self.replay
            rep = {k: getattr(r, k).copy() for k in ("z", "z_next", "r", "terminal", "boundary")}
            rep.update(size=r.size, head=r.head)
        return {**super().state_dict(), "replay": rep}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        if state["replay"] is not None and self.replay is not None:
            for k, v in state["replay"].items():
                setattr(self.replay, k, v.copy() if isinstance(v, np.ndarray) else v)
