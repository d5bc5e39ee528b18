"""``field_policy_gradient``: policy gradient on the field's energy policy (Ch. 7a §6, Solution 5).

The policy is the field's Boltzmann law π_Ω(θ|s) ∝ exp(Q⁺(s, θ)/λ), sampled by Langevin
(grl_bench.parts.langevin_policy, as in continuous RF-SARSA). No TD: the particle values q — the
field's weights (§6.1 "adjust weights to increase expected return") — ascend the REINFORCE
estimate of ∇_Ω J. With ``pg_parameters='weights'`` (default) the parameters are α of
Q⁺ = m₀ + k(z, Z) α:

    Δα = β · (1/B) Σ_t A_t ∇_α log π_Ω(θ_t|s_t),
    ∇_α log π_Ω(θ|s) = (k(z, Z) − E_{θ′∼π_Ω}[k(z′, Z)]) / λ        (grl_bench.parts.energy_policy)

applied with the field's ``add_to_weights`` (q moves to keep α the GP solve): no product with P
anywhere, O(N |J| d) per step, so the exact and the iterative field (``critic.field_solver``) cost
the same. ``pg_parameters='values'`` ascends in the particle values q instead,
∇_q = P ∇_α and ``add_to_values`` (α += P Δq); it needs products with P, which the iterative field
forms by conjugate gradients (slow). The two are the same policy class, stepped in two geometries.
Q⁺ is an energy (a logit field), not a value estimate.

Rules the chapter leaves open, chosen here:

* **Returns**: R_t = Σ_{k<H} γ^k r_{t+k}, the discounted return-to-go over at most H =
  ``return_horizon`` decisions and never past the episode's end (a time-limit truncation
  cuts the last returns short; there is no critic to bootstrap from, "no TD needed").
  Default γ = 0.884 (tuned, issue 38; the hand default was 0.8), H = 20 (γ^H = 0.085): the
  variance of R_t, not its bias, limits REINFORCE here. On PointMass-d2 (seed 0, 15k env steps,
  β = 10, trust region 2λ) γ = 0.8 reached a normalised 0.58 where γ = 0.9 (H = 30) reached
  0.48 and γ = 0.95 (H = 60) stayed near 0.1–0.2.
* **When to update**: every ``update_every`` decisions and at each episode end, on the
  decisions whose R_t is complete (H decisions followed, or the episode ended). An update
  uses the field as it is then (slightly off-policy for the older decisions of a batch).
* **Baseline and scale** (``baseline``): ``"value"`` (default) A_t = R_t − V(s_t), V a
  state-value GP over φ(s) (its own small :class:`~grl_bench.field.ReinforcementField`,
  kernel = the field's state part) regressed on the returns R_t by MemoryUpdate —
  Monte-Carlo targets, no bootstrapping, so still "no TD"; V(s_t) is read before the batch
  trains it. On the point mass the return depends far more on the state than on the action:
  greedy return at 15k env steps (best of 3 evaluations, mean of seeds 0–2) 599 with the
  value baseline, 373 with the running mean (random 222). ``"mean"``: A_t = R_t − b, b a
  running mean of the returns; ``"none"``: A_t = R_t (the chapter's formula). In every case A_t
  is divided by the running standard deviation of A (rate ``baseline_rate``), so β does not
  depend on the reward's scale.
* **E_π** in the score is estimated by ``score_chains`` Langevin chains per decision (from
  uniform starts, the policy's own sampler settings, all decisions of a batch in one batch
  of chains), using the last ``score_keep`` points of each chain.
* **Cost** (issue 39): K = 10 MALA steps, 4 action chains and 4 score chains per decision, cut from
  20, 8 and 8, so
  that a decision costs about what the other field agents' does; what the cut costs in score is in
  leaderboards/ablations/cost39/README.md.
* **Sampler**: MALA (``metropolis=True``), ε = 0.05, K = 10 (20 before the cut) — larger steps than continuous
  RF-SARSA's, because the score function assumes both the actions taken and the E_π
  samples are draws of π_Ω. On a bimodal 1-D test law (tests/test_agent_field_pg.py)
  unadjusted chains of ε = 0.01 from uniform starts missed the exact score by 13 %; MALA
  chains long enough to mix by < 1 %. Within one decision's K steps the chains still mix
  only locally, so the behaviour policy is an approximation of π_Ω.
* **Support** (§6.1 "add particles where the policy needs reinforcement"): before a batch's
  gradient, each of its points z_t = (φ(s_t), θ_t) whose largest association is below τ
  is inserted with its current value Q⁺(z_t) (τ is the critic's, ``critic.tau_rule`` included).
  Inserting the GP's own mean leaves Q⁺ unchanged everywhere (the innovation is 0) but gives the
  gradient a weight at z_t. At
  capacity the critic's eviction rule drops a particle (that does change the field).
  "Remove particles where the policy is suboptimal" is left to eviction.
* **Which particles move**: those whose |Δα_i| (or |Δq_i|) is at least ``update_threshold`` times the
  largest (the rest get numerically nothing from far-away decisions and keep their
  last-use stamp, so LRU eviction drops the particles no recent decision needed).
* **Trust region**: the step is scaled down so that the energy change |ΔQ⁺| at the batch's own
  points stays ≤ ``max_energy_step`` · λ (REINFORCE's steps are heavy-tailed); in weights that
  change is k(Z, Z_J) Δα_J, exactly. With β = 30 (the hand default; tuned 23.8) and 4λ the region is active in most
  updates, so the step is in effect "move the energy by up to 4λ along the gradient" and β
  matters little in either geometry (measured in q: at β = 1 the energies stayed within ±3λ and
  the policy near uniform; β = 30 / 4λ scored 0.83 and 0.77, seeds 0, 1, 15k and 20k env steps,
  against 0.52 and 0.59 for β = 10 / 2λ).
* **Greedy** evaluation: LangevinPolicy's greedy mode (λ·greedy_temperature_factor, best chain
  point). Training acts without the held random actions (they would make the data off-policy
  for the score function), ``explore_hold_prob`` defaults to 0; λ is the exploration.
* ARD is off by default (``ard_every=0``): the particle values are logits, not returns.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from grl_bench.config import Range, param, part
from grl_bench.field import AssociateOrInsert, ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel, Array
from grl_bench.parts.critic import DATA_RULES, FieldConfig, kernel_lengthscales
from grl_bench.parts.energy_policy import SCORE_PARAMETERS, augment, sample_energy_policy, weighted_score_gradient
from grl_bench.parts.exploration import ExploreConfig
from grl_bench.parts.langevin_policy import LangevinAgent, LangevinAgentConfig, LangevinPolicyConfig

BASELINES: tuple[str, ...] = ("value", "mean", "none")


@dataclass(frozen=True)
class FieldPolicyGradientConfig(LangevinAgentConfig):
    """The field, Langevin policy and REINFORCE hyperparameters (TD options of FieldConfig unused)."""

    tuned_by = "leaderboards/tuning/field_policy_gradient"

    critic: FieldConfig = part(FieldConfig, replay_per_step=0, prior_mean_rule="fixed", gamma=0.8842,
                               gamma_rule="fixed", capacity=1000, noise_variance=0.9942, signal_variance=1.682,
                               tau_rule="fixed", tau=0.3499, eta=0.2838)
    """The field of the energy policy. No replay (no TD here), so no buffer is allocated. m₀ stays 0,
    because the particle values are logits of π_Ω, not returns, so their mean is no value level
    (the state lengthscales still follow the visited spread under ``lengthscale_rule='data'``).
    γ discounts the returns-to-go, fixed (``gamma_rule='fixed'``): REINFORCE's variance grows
    with the horizon, and ``return_horizon`` cuts the return at H decisions whatever the task's
    episode length (module docstring, "Returns"). γ, capacity, σ_n², σ_f², τ (fixed rule) and η
    are the tuned values (``tuned_by``; hand: γ 0.8, capacity 3000, σ_n² 0.5, σ_f² 4, the budget
    rule with fill τ 0.95, η 0.5)."""
    langevin: LangevinPolicyConfig = part(LangevinPolicyConfig, step_size=0.05, langevin_steps=10, metropolis=True,
                                          n_chains=4, temperature=0.183)
    """ε = 0.05, larger than continuous RF-SARSA's, because the chains must mix over π_Ω. K = 10 steps
    per decision and per score chain, C = 4 action chains (20 and 8 until issue 39's cost cut; module
    docstring, "Cost").
    MALA is on, so that π_Ω is the chains' stationary law (the score assumes samples of π_Ω).
    λ = 0.183 is tuned (hand 0.1)."""
    explore: ExploreConfig = part(ExploreConfig, explore_hold_prob=0.0)
    """Held random actions off: they would make the data off-policy for the score function."""
    pg_parameters: str = param("weights", choices=SCORE_PARAMETERS)
    """'weights': ascend in α (no product with P); 'values': ascend in the particle values q (module docstring)."""
    pg_lr: float = param(23.82, gt=0, search=Range(3.0, 300.0, log=True))
    """β, the step of the parameters along the policy gradient (before the trust region)."""
    return_horizon: int = param(20, ge=1)
    """H, decisions summed into a return-to-go (γ^H = 0.085 at the defaults)."""
    update_every: int = param(25, ge=1)
    """Decisions between policy-gradient updates (and one at every episode end)."""
    baseline: str = param("value", choices=BASELINES)
    """'value' (a state-value GP regressed on returns), 'mean' (running mean of returns) or 'none'."""
    baseline_rate: float = param(0.01, gt=0.0, le=1.0)
    """Rate of the running mean of the returns and of the running variance of A, per decision."""
    value_capacity: int = param(300, ge=1)
    """Particles of the state-value baseline's GP."""
    score_chains: int = param(4, ge=1)
    """Langevin chains per decision for E_π in the score."""
    score_keep: int = 5
    """Last points of each score chain used as samples."""
    max_energy_step: float = param(4.0, gt=0)
    """Trust region: largest |ΔQ⁺| at a batch's points per update, in units of λ."""
    update_threshold: float = param(1e-3, ge=0.0, lt=1.0)
    """Particles with |Δq_i| below this fraction of max |Δq| are not updated."""

    def _check(self) -> None:
        lv = self.langevin
        self._require(1 <= self.score_keep <= lv.langevin_steps + 1, "score_keep",
                      "1 <= score_keep <= langevin_steps + 1")
        self._require(self.critic.novelty_reward == 0, "critic.novelty_reward",
                      "novelty_reward == 0 (no TD here: the field is trained by REINFORCE)")
        # the score function assumes the actions were drawn from π_Ω ∝ exp(Q⁺/λ) itself
        self._require(lv.ucb_bonus == 0, "langevin.ucb_bonus", "ucb_bonus == 0 (actions must be samples of pi_Omega)")
        self._require(lv.temperature_spread == 0, "langevin.temperature_spread",
                      "temperature_spread == 0 (actions must be samples of pi_Omega at the fixed lambda)")


class FieldPolicyGradient(LangevinAgent[FieldPolicyGradientConfig]):
    """REINFORCE on the particle values of the energy policy (module docstring)."""

    name = "field_policy_gradient"
    Config = FieldPolicyGradientConfig
    description = "Solution 5 (§6): energy policy exp(Q+/λ), particle values trained by REINFORCE"

    def __init__(self, env: gymnasium.Env, config: FieldPolicyGradientConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)  # self.critic is only the container of Ω: no TD here
        cfg = self.config
        self.field = self.critic.field
        self.traj_z: list[Array] = []  # decisions of the current episode not yet used
        self.traj_r: list[float] = []
        self.since_update = 0
        self.ret_mean = 0.0
        self.adv_var = 1.0
        self.ret_count = 0
        ls = kernel_lengthscales(cfg.critic, self.obs_dim, 0, self.info.reward_dims)
        kernel = ARDRBFKernel.from_lengthscales(ls, cfg.critic.signal_variance)
        self.value_field = ReinforcementField(kernel, 0, cfg.value_capacity, cfg.critic.noise_variance, 0.0,
                                              cfg.critic.eviction)  # type: ignore[arg-type]
        self.value_update = AssociateOrInsert(cfg.critic.tau, cfg.critic.eta)
        self.pg_updates = 0

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Record the decision; every ``update_every`` decisions (and at episode ends) a REINFORCE step."""
        if not np.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward}")
        phi = self.features(obs)
        if self.critic.observe_state(phi) and self.config.critic.lengthscale_rule in DATA_RULES:
            # the baseline's GP is over the states alone: it takes the critic's state lengthscales
            ls = self.critic.field.kernel.lengthscales[: self.obs_dim]
            self.value_field.set_kernel(dataclasses.replace(self.value_field.kernel, log_lengthscales=np.log(ls)))
        self.traj_z.append(np.concatenate([phi, np.asarray(action, dtype=np.float64)]))
        self.traj_r.append(float(reward))
        self.since_update += 1
        stats: dict[str, float] = {"particles": float(self.field.size)}
        if episode_end or self.since_update >= self.config.update_every:
            stats.update(self._policy_gradient_step(episode_end))
            self.since_update = 0
        return stats

    # ------------------------------------------------------------ REINFORCE
    def _returns(self, episode_end: bool) -> tuple[int, Array]:
        """(B, R_0..R_{B−1}) for the leading decisions whose return-to-go is complete."""
        cfg = self.config
        T, H = len(self.traj_r), cfg.return_horizon
        B = T if episode_end else max(T - H, 0)
        r = np.asarray(self.traj_r)
        disc = self.critic.gamma ** np.arange(H)
        R = np.array([r[t:t + H] @ disc[: min(H, T - t)] for t in range(B)])
        return B, R

    def _advantages(self, S: Array, R: Array) -> Array:
        """A_t = (R_t − baseline(s_t)) / running std of A; trains the baseline on the batch."""
        cfg = self.config
        if cfg.baseline == "value":
            A = R - self.value_field.value(S)
            for s, y in zip(S, R, strict=True):  # Monte-Carlo regression of V on the returns
                self.value_update(self.value_field, s, float(y), float(y - self.value_field.value(s)[0]))
        elif cfg.baseline == "mean":
            A = np.empty_like(R)
            for t, x in enumerate(R):  # running mean, one return at a time
                A[t] = x - self.ret_mean
                self.ret_mean += max(cfg.baseline_rate, 1.0 / (self.ret_count + 1)) * A[t]
                self.ret_count += 1
        else:
            A = R.copy()
        for a in A:  # running second moment of A (uncentred: A is centred by the baseline)
            self.adv_var += cfg.baseline_rate * (a * a - self.adv_var)
        return A / np.sqrt(self.adv_var + 1e-8)

    def _policy_gradient_step(self, episode_end: bool) -> dict[str, float]:
        cfg = self.config
        B, R = self._returns(episode_end)
        if B == 0:
            return {}
        Z = np.stack(self.traj_z[:B])
        del self.traj_z[:B], self.traj_r[:B]
        A = self._advantages(Z[:, : self.obs_dim], R)
        inserted = 0
        f = self.field
        tau = self.critic.association_threshold(self.pg_updates)
        for z in Z:  # support: the GP's own mean at a new point leaves Q⁺ unchanged
            if f.size == 0:
                f.insert(z, f.prior_mean)
                inserted += 1
                continue
            k = f.cross_kernel(z)[0]  # one kernel row gives both the association and Q⁺(z)
            if (k / f.kernel.signal_variance).max() < tau:
                f.insert(z, float(f.prior_mean + k @ f.alpha))
                inserted += 1
        ds = self.obs_dim
        samples = sample_energy_policy(self.field, Z[:, :ds], self.policy.sampler, cfg.score_chains, self.rng,
                                       cfg.score_keep)
        lam = cfg.langevin.temperature
        wrt = cfg.pg_parameters
        step = cfg.pg_lr * weighted_score_gradient(f, Z, augment(Z[:, :ds], samples), A / B, lam, wrt)
        # ΔQ⁺(Z) = k(Z, Z) Δα for weights, k(Z, Z) P Δq for values
        d_energy = np.abs(f.cross_kernel(Z) @ (step if wrt == "weights" else f.precision_matvec(step)))
        scale = 1.0
        if d_energy.max() > cfg.max_energy_step * lam:
            scale = cfg.max_energy_step * lam / d_energy.max()
        step *= scale
        idx = np.flatnonzero(np.abs(step) >= cfg.update_threshold * np.abs(step).max())
        (f.add_to_weights if wrt == "weights" else f.add_to_values)(idx, step[idx])
        f.settle()  # the iterative field's residual of this batch's inserts and evictions
        self.pg_updates += 1
        return {"pg_batch": float(B), "pg_inserted": float(inserted), "pg_scale": scale,
                "pg_energy_step": float(d_energy.max() * scale)}

    # ------------------------------------------------------------ bookkeeping
    def end_episode(self) -> None:
        """Forget the warm start, the held action and any unused decisions."""
        super().end_episode()
        self.traj_z.clear()
        self.traj_r.clear()
        self.since_update = 0

    def state_dict(self) -> dict[str, Any]:
        """Generator, field, warm start, exploration, pending decisions and baseline state."""
        return {**super().state_dict(),
                "traj_z": [z.copy() for z in self.traj_z], "traj_r": list(self.traj_r),
                "since_update": self.since_update, "ret": (self.ret_mean, self.adv_var, self.ret_count),
                "value_field": self.value_field.state_dict(),
                "pg_updates": self.pg_updates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        self.traj_z = [np.array(z) for z in state["traj_z"]]
        self.traj_r = list(state["traj_r"])
        self.since_update = int(state["since_update"])
        self.ret_mean, self.adv_var, self.ret_count = state["ret"]
        self.value_field.load_state_dict(state["value_field"])
        self.pg_updates = int(state["pg_updates"])
