"""``successor_field``: successor features represented over particles in the RKHS (Ch. 7a §7.3).

The chapter's successor representation

    ψ(s, θ) = E[Σ_t γ^t φ_sf(s_t) | s_0 = s, θ_0 = θ],        Q⁺(s, θ) = ψ(s, θ)ᵀ w

with ψ "represented via particles in RKHS": ψ(z) = k(z, Z) A, one multi-output particle GP
over the augmented points z = (φ(s), θ), A = P Ψ ∈ ℝ^{N × d_sf}
(grl_bench.parts.iterative_multi_output — one residual matrix solved by block Gauss–Southwell steps, or
grl_bench.parts.dynamics_model.MultiOutputField — one exact P shared by every feature). One decision:

1. act with the Langevin policy on Q⁺ = ψᵀw: ∇_θ Q⁺ = Σ_i (A w)_i ∇_θ k(z, z_i) — the scalar
   field's gradient with α replaced by A w (the kernel's weighted input gradient);
2. reward weights: r_t ≈ f_tᵀ w, refitted by ridge regression on a window of recent rewards;
3. SARSA-style TD on ψ (θ′ the behaviour's next action): target f_t + γ ψ(s′, θ′) (no bootstrap
   at a terminal s′), vector error δ = target − ψ(s, θ), MemoryUpdate with the vector target
   (associate: Ψ_i += η a_i δ; else insert);
4. replay of stored transitions with n-step vector returns Σ_k γ^k f_{j+k} + γ^m ψ(z_{j+m}).

Transfer (the chapter's "reuse ψ for new reward functions"): ψ does not depend on the reward.
:meth:`SuccessorField.reset_reward` forgets w and its data (ψ kept), after which w is refitted
from the new rewards; :meth:`SuccessorField.set_reward_weights` installs a known w and freezes
it. ψᵀw_new is then at once the value of the *current* policy under the new reward (no TD);
acting greedily on it is one step of generalised policy improvement, and TD on ψ continues from
the old ψ. tests/test_agent_successor_field.py shows this exactly on a chain with a moved goal
(ψᵀw_new equals the closed-form value of the policy under the new reward, ψ untouched). On
PointMass-d2 with the goal moved 8 cm (15k env steps on the task's reward, then 4k on the new
one, greedy return under the new reward, 10 episodes) the benefit was not robust: seed 0 —
ψ kept with TD 673, ψ frozen and only w refitted 463, a fresh agent 225; seed 1 — 160, 391, 407
(measured with the features' fixed width, before the data rule; not re-measured).

Rules the chapter leaves open, chosen here:

* **State features** φ_sf(s) = [1, exp(−½‖(φ(s) − c_k)/ℓ_sf‖²)]_{k<K}: a constant (so constant
  rewards are representable; its ψ is 1/(1−γ)) and K Gaussian bumps whose centres c_k are a
  dictionary grown from visited feature states — a state becomes a centre when no centre is
  active above ``feature_threshold`` — until ``n_features`` centres exist, then frozen. The
  task gives no reward features, and fixed grids do not scale with d_s; a new centre's ψ
  column starts at 0 and TD fills it. Features are in [0, 1], so ψ ∈ [0, 1/(1−γ)].
* **The features' width** (``feature_scale="data"``, default): ℓ_sf,j = ``feature_width`` · σ_j · √d_s,
  σ_j the spread of coordinate j over the feature states of the first episode (or of a full reward
  window, if that comes first); no centre is made before. Then E‖(x − y)/ℓ_sf‖² = 2/width² for two
  states of that spread at every d_s, so a typical activation is e^{−1/width²} ≈ 0.37 at width 1
  whatever the dimension. A width fixed in φ units (``feature_scale="fixed"``, ``feature_lengthscale``;
  the rule before issue 39's diagnosis, 1.5) makes the bumps vanish as d_s grows: at PointMass-d8
  (d_s = 16) the median activation between first-episode states was 0.04 (0.36 at d2), the
  visited states' best activation fell to 0.05 by 30k env steps, and the ridge fit of the reward
  explained R² = 0.01 of it (0.96 at d2): Q⁺ = ψᵀw was the constant feature plus noise. With the
  data rule the fit explains R² = 0.70 there, but the score did not follow: PointMass-d8 at 100k env
  steps −0.06 / −0.06 / 0.05 against −0.06 / −0.06 / −0.07 for the fixed width, and an exact ψ
  solver does no better, so the reward fit was one cause, not the only one. The other is that the
  reward reaches Q⁺ only through 65 ridge-weighted ψ columns: with the reward itself as a feature
  (``reward_feature``) d8 ends at 0.09 / 0.08 / 0.00, but that option breaks transfer, so it is off.
  At d2 the data rule's width 1 gives ℓ_sf ≈ 1.6, near the hand-set 1.5, and scores 0.60 / 0.48 / 0.34 against
  0.60 / 0.54 / 0.50 (docs/results.md, "successor_field at d_a = 8: the features' width").
* **Whose features.** ``feature_of="next"`` (default, Barreto et al. 2017's φ(s, a, s′)
  restricted to s′): f_t = φ_sf(s_{t+1}), r_t ≈ φ_sf(s_{t+1})ᵀw — the decision reward r̄ is
  earned *during* the held action, so it depends on where the action leads; then
  ψ(s, θ) = E[Σ_t γ^t φ_sf(s_{t+1})]. ``"current"``: f_t = φ_sf(s_t), r_t ≈ φ_sf(s_t)ᵀw,
  ψ(s, θ) = φ_sf(s) + γ E ψ(s′, θ′) (the chapter's formula). Both make Q⁺ = ψᵀw exact when the
  reward lies in the features' span.
* **Reward fit**: ridge (λ = ``reward_ridge``) on the last ``reward_window`` (feature state,
  r) pairs, refitted every ``reward_refit_every`` updates with the current dictionary.
* **Clipping**: ψ targets clipped to [0, 1/(1−γ)] per feature (``clip_targets``), the vector form
  of the critic's value clipping (docs/design.md §9, lesson 2).
* **ARD** (off by default, as in grl_bench.parts.critic; seed-0 score on PointMass-d2 at 15k env steps
  −0.17 with ARD every 500 updates, 0.71 without) fits the kernel on the scalar Q⁺ values Ψ w
  of a random particle subset — the kernel is shared by all features; the value is what the
  policy needs resolved.
* Kernel, MemoryUpdate (τ, η), eviction, Langevin policy, held random exploration: as in
  ``continuous_rf_sarsa`` (grl_bench.parts.critic / grl_bench.parts.langevin_policy options).
* **Cost** (issue 39: at most 2× the cheapest field agent per decision at PointMass-d8, same memory).
  ψ has 1 + K outputs, so every settle step, prediction and value change costs 1 + K times a scalar
  field's. At K = 128 and two Gauss–Southwell blocks per decision a decision cost 2.6–3.2× the
  cheapest. The defaults are now K = 64 and one block per decision (``critic.solver_steps=1``):
  1.45× and 1.62× in two runs, against 2.17× with one block alone and 1.97× with K = 64 alone
  (leaderboards/ablations/cost39/perf_agents_d8_3f3eb88.txt, perf_agents_d8_18b8c06_*.txt; the
  residual's update is one in-place BLAS call). What the cut costs in score, PointMass-d2 at 100k env steps,
  final normalised score for seeds 0 / 1 / 2 (5 evaluation episodes; ``benchmarks/ablate.py``,
  leaderboards/ablations/cost39/round3/): K = 128 with two blocks 0.56 / 0.83 / 0.40 (mean 0.60),
  one block 0.65 / 0.64 / 0.85 (0.71), K = 64 0.87 / 0.65 / 0.53 (0.68), both 0.60 / 0.54 / 0.50 (0.55) —
  all within the seeds' spread. At PointMass-d8 every variant ends near random at 100k
  (−0.10 to −0.01).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from grl_bench.config import param, part
from grl_bench.field.ard import ARDBounds, fit_ard
from grl_bench.field.kernel import ARDRBFKernel, Array, state_action_points
from grl_bench.field.langevin import ValueAndGrad
from grl_bench.field.scale import StateScale
from grl_bench.parts.critic import (
    DATA_RULES,
    FieldConfig,
    episode_discount,
    kernel_lengthscales,
    kernel_summary,
    resolution,
    rule_lengthscales,
)
from grl_bench.parts.dynamics_model import MultiOutputField
from grl_bench.parts.iterative_multi_output import IterativeMultiOutputField
from grl_bench.parts.langevin_policy import LangevinAgent, LangevinAgentConfig

FEATURE_OF = ("next", "current")
FEATURE_SCALES = ("data", "fixed")
SPREAD_FLOOR = 0.25
"""The 'data' rule's floor on a coordinate's spread, as a fraction of the RMS spread (RBFStateFeatures.set_scale)."""


@dataclass(frozen=True)
class SuccessorFieldConfig(LangevinAgentConfig):
    """Successor-field hyperparameters: the critic's and Langevin policy's, plus features and reward fit."""

    critic: FieldConfig = part(FieldConfig, solver_steps=1)
    """ψ's field and its TD options. ψ is a multi-output field over one memory: ``field_solver='iterative'``
    (default) keeps its residual and solves it by block Gauss–Southwell steps once per decision
    (grl_bench.parts.iterative_multi_output), here one block per decision (module docstring, "Cost");
    ``'exact'`` keeps one P for every feature (grl_bench.parts.dynamics_model.MultiOutputField), O(N²)
    per insert."""
    n_features: int = param(64, ge=1)
    """K, the most RBF state features (centres); φ_sf has K + 1 entries with the constant (64, was 128:
    module docstring, "Cost")."""
    feature_scale: str = param("data", choices=FEATURE_SCALES)
    """How ℓ_sf is set: 'data' from the first episode's spread × ``feature_width`` · √d_s; 'fixed'
    ``feature_lengthscale`` (module docstring, "The features' width")."""
    feature_width: float = param(1.0, gt=0)
    """The 'data' rule's width, in units of the first episode's spread × √d_s."""
    feature_lengthscale: float = param(1.5, gt=0)
    """The 'fixed' rule's ℓ_sf, in φ units (the task's observation scale)."""
    feature_threshold: float = param(0.4, gt=0.0, le=1.0)
    """A feature state becomes a new centre when no centre's activation reaches this."""
    feature_of: str = param("next", choices=FEATURE_OF)
    """'next': f_t = φ_sf(s_{t+1}) (reward of arriving); 'current': f_t = φ_sf(s_t) (module docstring)."""
    reward_feature: bool = param(False)
    """Append the reward r_t itself to f_t, so the reward lies in the features' span by construction:
    ψ's last column is then the behaviour's value, and w can put all its weight on it (a diagnostic
    of how Q⁺ is built from ψ; docs/results.md, "successor_field at d_a = 8: the features' width")."""
    reward_ridge: float = param(1e-3, gt=0)
    """λ of the ridge fit of w."""
    reward_window: int = param(4000, ge=1)
    """Most recent (feature state, reward) pairs the fit of w uses."""
    reward_refit_every: int = param(10, ge=1)
    """Refit w every this many updates."""

    def _check(self) -> None:
        super()._check()
        self._require(self.critic.novelty_reward == 0, "critic.novelty_reward",
                      "novelty_reward == 0 (psi's TD is not FieldCritic's)")
        self._require(self.critic.eviction != "project", "critic.eviction",
                      "eviction in ('lru', 'loo', 'redundant') (psi's multi-output field has no projection)")


class RBFStateFeatures:
    """φ_sf(s) = [1, exp(−½‖(φ(s) − c_k)/ℓ‖²)]_{k<K} with a grown, then frozen, dictionary of centres.

    ``lengthscale=None`` defers ℓ to :meth:`set_scale` (the 'data' rule): no centre grows before it.
    """

    def __init__(self, state_dim: int, max_centres: int, lengthscale: float | None, threshold: float) -> None:
        self.kernel = ARDRBFKernel.from_lengthscales(np.full(state_dim, lengthscale or 1.0), 1.0)
        self.scaled = lengthscale is not None
        self.threshold = float(threshold)
        self.centres = np.zeros((max_centres, state_dim))
        self.count = 0

    def set_scale(self, states: Array, width: float) -> None:
        """ℓ_j = width · σ_j · √d_s from the spread σ_j of ``states`` (n, d_s). σ_j is floored at a quarter of
        the RMS spread over the coordinates, so a coordinate that hardly moved in the first episode does
        not make every later value of it a new centre (PointMass's first episodes: σ_j ≥ 0.30 RMS, so the
        floor leaves them alone); every σ_j = 0: ℓ_j = width · √d_s."""
        sd = np.asarray(states, dtype=np.float64).std(axis=0)
        rms = float(np.sqrt(np.mean(sd**2)))
        floor = SPREAD_FLOOR * rms if rms > 0 else 1.0
        d = sd.shape[0]
        self.kernel = ARDRBFKernel.from_lengthscales(width * np.sqrt(d) * np.maximum(sd, floor), 1.0)
        self.scaled = True

    @property
    def dim(self) -> int:
        """1 + K (the constant and every possible centre; unused centres read 0)."""
        return 1 + self.centres.shape[0]

    def __call__(self, phi_states: Array) -> Array:
        """φ_sf for every row of ``phi_states`` (B, d_s), shape (B, 1 + K)."""
        phi_states = np.atleast_2d(phi_states)
        out = np.zeros((phi_states.shape[0], self.dim))
        out[:, 0] = 1.0
        if self.count:
            out[:, 1 : 1 + self.count] = self.kernel(phi_states, self.centres[: self.count])
        return out

    def grow(self, phi_s: Array) -> bool:
        """Make ``phi_s`` a centre if it is novel and the dictionary has room; True if it did."""
        if not self.scaled or self.count == self.centres.shape[0]:
            return False
        if self.count and self.kernel(phi_s[None], self.centres[: self.count]).max() >= self.threshold:
            return False
        self.centres[self.count] = phi_s
        self.count += 1
        return True


class SuccessorFeatureCritic:
    """ψ over particles, w by ridge, Q⁺ = ψᵀw; SARSA TD on ψ with MemoryUpdate (module docstring).

    Offers ``value_and_grad_fn`` like grl_bench.parts.critic.FieldCritic, so LangevinPolicy can sample on Q⁺.
    """

    def __init__(self, state_dim: int, action_dim: int, config: SuccessorFieldConfig,
                 rng: np.random.Generator, reward_dims: tuple[int, ...] = ()) -> None:
        self.config = config
        self.rng = rng
        self.state_dim, self.action_dim = state_dim, action_dim
        c = config
        self.features = RBFStateFeatures(state_dim, c.n_features,
                                         c.feature_lengthscale if c.feature_scale == "fixed" else None,
                                         c.feature_threshold)
        self.dim = self.features.dim + int(c.reward_feature)  # ψ's outputs: the state features (+ r)
        ls = kernel_lengthscales(c.critic, state_dim, action_dim, reward_dims)
        self.initial_lengthscales = ls
        self.scale = StateScale(state_dim, c.critic.rescale_every)
        cc = c.critic
        kernel = ARDRBFKernel.from_lengthscales(ls, cc.signal_variance)
        if cc.field_solver == "iterative":
            self.psi: MultiOutputField = IterativeMultiOutputField(
                kernel, state_dim, cc.capacity, self.dim, cc.noise_variance, 0.0,
                cc.eviction, block_size=cc.solver_block, relax_blocks=cc.solver_steps)  # type: ignore[arg-type]
        else:
            self.psi = MultiOutputField(kernel, state_dim, cc.capacity, self.dim, cc.noise_variance, 0.0,
                                        cc.eviction)  # type: ignore[arg-type]
        self.w = np.zeros(self.dim)
        self.gamma = cc.gamma  # the discount in use (critic.gamma_rule; set_episode_decisions)
        self.tau = cc.fill_tau if cc.tau_rule == "budget" else cc.tau  # ψ's association threshold (critic.tau_rule)
        self.resolution_due = 0
        self.reward_frozen = False
        self.reward_states = np.zeros((c.reward_window, state_dim))
        self.rewards = np.zeros(c.reward_window)
        self.reward_size = self.reward_head = 0
        dz = state_dim + action_dim
        R = c.critic.replay_capacity if c.critic.replay_per_step else 1
        self.replay = {"z": np.zeros((R, dz)), "f_state": np.zeros((R, state_dim)), "reward": np.zeros(R),
                       "z_next": np.zeros((R, dz)),
                       "terminal": np.zeros(R, dtype=bool), "boundary": np.zeros(R, dtype=bool)}
        self.replay_size = self.replay_head = 0
        self.updates = 0
        self.inserts = 0

    # ------------------------------------------------------------------ field queries
    def successor_features(self, Z: Array) -> Array:
        """ψ(z) for every row of Z, shape (n, dim): 1 + K, and 2 + K with ``reward_feature``."""
        return self.psi.predict(Z)

    def value(self, phi_s: Array, theta: Array) -> Array:
        """Q⁺(φ(s), θ) = ψᵀw for a batch of actions at one state (θ: (C, d_a))."""
        theta = np.atleast_2d(theta)
        Z = state_action_points(phi_s, theta)
        return self.psi.predict(Z) @ self.w

    def value_and_action_gradient(self, Z: Array) -> tuple[Array, Array]:
        """(Q⁺(Z), ∇_θ Q⁺(Z)) with ∇_θ Q⁺ = Σ_i (A w)_i ∇_θ k(z, z_i)."""
        return self.psi.weighted_value_and_action_gradient(Z, self.w)

    def value_and_grad_fn(self, phi_s: Array, dtype: type = np.float64) -> ValueAndGrad:
        """θ (C, d_a) → (Q⁺, ∇_θ Q⁺) at a fixed state, for the Langevin sampler (``dtype`` float32: in
        single precision, grl_bench.field.maximise)."""

        return self.psi.weighted_value_and_grad_at(phi_s, self.w, dtype)

    # ------------------------------------------------------------------ reward weights
    def observe_reward(self, feature_state: Array, r: float) -> None:
        """Store one (feature state, reward) pair for the fit of w."""
        h = self.reward_head
        self.reward_states[h], self.rewards[h] = feature_state, r
        self.reward_head = (h + 1) % self.rewards.shape[0]
        self.reward_size = min(self.reward_size + 1, self.rewards.shape[0])

    def refit_reward(self) -> None:
        """w = argmin Σ (r − φ_sfᵀw)² + λ‖w‖² over the window (skipped while w is frozen)."""
        if self.reward_frozen or self.reward_size == 0:
            return
        n = self.reward_size
        F = self.transition_features(self.reward_states[:n], self.rewards[:n])
        G = F.T @ F
        G[np.diag_indices_from(G)] += self.config.reward_ridge
        self.w = scipy.linalg.solve(G, F.T @ self.rewards[:n], assume_a="pos", check_finite=False)

    def reset_reward(self) -> None:
        """Forget w and its data (ψ is kept): the next rewards define a new task."""
        self.w = np.zeros(self.dim)
        self.reward_size = self.reward_head = 0
        self.reward_frozen = False

    def set_reward_weights(self, w: Array) -> None:
        """Install known reward weights (length ``dim``: 1 + K, 2 + K with ``reward_feature``) and freeze them."""
        w = np.asarray(w, dtype=np.float64).reshape(-1)
        if w.shape[0] != self.dim or not np.all(np.isfinite(w)):
            raise ValueError(f"reward weights must be {self.dim} finite values, got shape {w.shape}")
        self.w = w.copy()
        self.reward_frozen = True

    # ------------------------------------------------------------------ TD on ψ
    def transition_features(self, feature_states: Array, rewards: Array) -> Array:
        """f_t for rows of feature states (B, d_s) and their rewards (B,): φ_sf, and r when ``reward_feature``."""
        F = self.features(feature_states)
        return np.column_stack([F, rewards]) if self.config.reward_feature else F

    def clip(self, target: Array) -> Array:
        """Clip ψ targets to [0, 1/(1−γ)] (features are in [0, 1]), when enabled; a reward column is
        not clipped (a reward has no sign or bound)."""
        if not self.config.critic.clip_targets:
            return target
        out = np.clip(target, 0.0, 1.0 / (1.0 - self.gamma))
        if self.config.reward_feature:
            out[..., -1] = target[..., -1]
        return out

    def reinforce(self, z: Array, target: Array) -> Array:
        """MemoryUpdate of ψ with the particle (z, target); returns the vector TD error δ."""
        psi = self.psi
        if psi.size:  # one kernel row gives both ψ(z) and the association
            k = psi.structure.cross_kernel(z)[0]
            delta = target - (psi.prior_mean + k @ psi.coefficients)
            a = k / psi.kernel.signal_variance
        else:
            delta, a = target - psi.predict(z)[0], None
        self.tau, self.resolution_due = resolution(psi.structure, self.config.critic, self.tau, self.resolution_due,
                                                   self.updates, self.rng)
        report = psi.memory_update(z, target, self.tau, self.config.critic.eta, delta, a)
        self.inserts += report.kind == "insert"
        return delta

    def feature_state(self, phi_s: Array, phi_s2: Array) -> Array:
        """The state whose features f_t are: s′ (``feature_of="next"``) or s."""
        return phi_s2 if self.config.feature_of == "next" else phi_s

    def update(self, phi_s: Array, theta: Array, r: float, phi_s2: Array, theta2: Array, terminated: bool,
               episode_end: bool) -> dict[str, float]:
        """One decision: dictionary, reward fit, TD on ψ, replay, ARD schedule."""
        if not np.isfinite(r):
            raise ValueError(f"reward must be finite, got {r}")
        cfg = self.config
        if cfg.critic.lengthscale_rule in DATA_RULES and self.scale.observe(phi_s):
            self.rescale()
        fs = self.feature_state(phi_s, phi_s2)
        self.features.grow(fs)
        self.observe_reward(fs, r)
        if not self.features.scaled and (episode_end or self.reward_size == self.rewards.shape[0]):
            self.features.set_scale(self.reward_states[: self.reward_size], cfg.feature_width)
        if self.updates % cfg.reward_refit_every == 0:
            self.refit_reward()
        z, z2 = np.concatenate([phi_s, theta]), np.concatenate([phi_s2, theta2])
        f = self.transition_features(fs[None], np.array([r]))[0]
        boot = 0.0 if terminated else self.gamma * self.psi.predict(z2)[0]
        delta = self.reinforce(z, self.clip(f + boot))
        if cfg.critic.replay_per_step:
            self._store(z, fs, r, z2, terminated, episode_end)
            self._replay()
        self.psi.settle()
        self.updates += 1
        if cfg.critic.ard_every and self.updates % cfg.critic.ard_every == 0:
            self.fit_hyperparameters()
        return {"td_error": float(delta @ self.w), "td_error_psi": float(np.linalg.norm(delta)),
                "particles": float(self.psi.size), "features": float(self.features.count)}

    def _store(self, z: Array, fs: Array, r: float, z2: Array, terminal: bool, boundary: bool) -> None:
        h, rep = self.replay_head, self.replay
        rep["z"][h], rep["f_state"][h], rep["reward"][h], rep["z_next"][h] = z, fs, r, z2
        rep["terminal"][h], rep["boundary"][h] = terminal, boundary or terminal
        cap = rep["terminal"].shape[0]
        self.replay_head = (h + 1) % cap
        self.replay_size = min(self.replay_size + 1, cap)

    def _replay(self) -> None:
        """``replay_per_step`` stored decisions, each reinforced with its n-step vector return."""
        cfg, rep = self.config, self.replay
        cap = rep["terminal"].shape[0]
        newest = (self.replay_head - 1) % cap
        idx = self.rng.integers(0, self.replay_size, size=cfg.critic.replay_per_step)
        idx = (self.replay_head - self.replay_size + idx) % cap
        chains: list[list[int]] = []
        boot_rows, boot_w = [], []
        for j in idx:  # the index chains j, j+1, … up to n, an episode end or the newest slot
            chain, weight = [], 0.0
            for k in range(cfg.critic.n_step):
                i = int((j + k) % cap)
                chain.append(i)
                if rep["terminal"][i]:
                    break
                if rep["boundary"][i] or k == cfg.critic.n_step - 1 or i == newest:
                    weight = self.gamma ** (k + 1)
                    break
            chains.append(chain)
            boot_rows.append(chain[-1])
            boot_w.append(weight)
        flat = np.concatenate(chains)
        F = self.transition_features(rep["f_state"][flat], rep["reward"][flat])
        disc = np.concatenate([self.gamma ** np.arange(len(c)) for c in chains])
        owner = np.repeat(np.arange(len(chains)), [len(c) for c in chains])
        G = np.zeros((len(chains), F.shape[1]))
        np.add.at(G, owner, disc[:, None] * F)
        G += np.asarray(boot_w)[:, None] * self.psi.predict(rep["z_next"][boot_rows])
        for j, target in zip(idx, self.clip(G), strict=True):
            self.reinforce(rep["z"][j], target)

    def rescale(self) -> None:
        """The 'data' rule's state lengthscales for ψ from the visited spread (one rebuild; as
        FieldCritic.rescale, without the prior-mean rule: ψ is a vector of feature sums, m₀ = 0)."""
        ls = rule_lengthscales(self.config.critic, self.scale, self.initial_lengthscales, self.action_dim)
        self.psi.set_kernel(dataclasses.replace(self.psi.kernel, log_lengthscales=np.log(ls)))
        self.scale.rescales += 1

    def kernel_summary(self) -> dict[str, object]:
        """The scale of ψ's kernel now, per block (as FieldCritic.kernel_summary)."""
        return kernel_summary(self.psi.kernel, self.state_dim, self.psi.noise_variance, 0.0, self.scale.rescales)

    def fit_hyperparameters(self) -> float | None:
        """ARD on the Q⁺ values Ψ w of a random particle subset; returns the LML or None."""
        n = self.psi.size
        if n < 10 or not np.any(self.w):
            return None
        m = min(n, self.config.critic.ard_subset)
        sub = self.rng.choice(n, size=m, replace=False)
        y = self.psi.values[sub] @ self.w
        cfg = self.config
        bounds = ARDBounds(lengthscale=(cfg.critic.ard_min_lengthscale, 20.0),
                           signal_variance=(1e-2, cfg.critic.ard_max_signal_variance))
        kernel, _, lml = fit_ard(self.psi.kernel, self.psi.noise_variance, self.psi.points[sub], y, bounds)
        self.psi.set_kernel(kernel)
        return lml

    # ------------------------------------------------------------------ state
    def set_episode_decisions(self, decisions: int) -> None:
        """As grl_bench.parts.critic.FieldCritic.set_episode_decisions (the same discount rule)."""
        if decisions < 1:
            raise ValueError(f"episode length must be >= 1 decision, got {decisions}")
        if self.config.critic.gamma_rule == "episode":
            self.gamma = episode_discount(decisions)

    def state_dict(self) -> dict[str, object]:
        """ψ field, dictionary, reward weights and data, replay, counters."""
        return {"psi": self.psi.state_dict(), "centres": self.features.centres.copy(),
                "n_centres": self.features.count, "features_scaled": self.features.scaled,
                "feature_log_lengthscales": self.features.kernel.log_lengthscales.copy(),
                "w": self.w.copy(), "reward_frozen": self.reward_frozen,
                "reward_states": self.reward_states.copy(), "rewards": self.rewards.copy(),
                "reward_size": self.reward_size, "reward_head": self.reward_head,
                "replay": {k: v.copy() for k, v in self.replay.items()}, "replay_size": self.replay_size,
                "replay_head": self.replay_head, "updates": self.updates, "inserts": self.inserts,
                "scale": self.scale.state_dict(), "gamma": self.gamma, "tau": self.tau,
                "resolution_due": self.resolution_due}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`; a state of another ψ width (another ``n_features`` or
        ``reward_feature``) is refused, naming both."""
        w = np.asarray(state["w"])
        if w.shape != (self.dim,):
            raise ValueError(f"saved successor_field state has {w.shape[0]} reward weights, this config "
                             f"{self.dim} (n_features, reward_feature must match)")
        self.psi.load_state_dict(state["psi"])  # type: ignore[arg-type]
        self.gamma = float(state.get("gamma", self.config.critic.gamma))  # type: ignore[arg-type]
        self.tau = float(state.get("tau", self.tau))  # type: ignore[arg-type]
        self.resolution_due = int(state.get("resolution_due", 0))  # type: ignore[call-overload]
        self.features.centres = np.asarray(state["centres"]).copy()
        self.features.count = int(state["n_centres"])  # type: ignore[call-overload]
        if "feature_log_lengthscales" in state:
            ls = np.exp(np.asarray(state["feature_log_lengthscales"]))
            self.features.scaled = bool(state["features_scaled"])
        else:  # saved before the 'data' rule: its centres were made at the fixed width
            ls = np.full(self.state_dim, self.config.feature_lengthscale)
            self.features.scaled = True
        self.features.kernel = ARDRBFKernel.from_lengthscales(ls, 1.0)
        self.w = w.copy()
        self.reward_frozen = bool(state["reward_frozen"])
        self.reward_states = np.asarray(state["reward_states"]).copy()
        self.rewards = np.asarray(state["rewards"]).copy()
        self.reward_size, self.reward_head = int(state["reward_size"]), int(state["reward_head"])  # type: ignore[call-overload]
        self.replay = {k: v.copy() for k, v in state["replay"].items()}  # type: ignore[attr-defined]
        self.replay.setdefault("reward", np.zeros(self.replay["terminal"].shape[0]))  # saved before reward_feature
        self.replay_size, self.replay_head = int(state["replay_size"]), int(state["replay_head"])  # type: ignore[call-overload]
        self.updates, self.inserts = int(state["updates"]), int(state["inserts"])  # type: ignore[call-overload]
        if "scale" in state:  # states saved before issue 22 lack the scale's statistics
            self.scale.load_state_dict(state["scale"])  # type: ignore[arg-type]


class SuccessorField(LangevinAgent[SuccessorFieldConfig]):
    """Successor features over particles with a Langevin policy on Q⁺ = ψᵀw (module docstring)."""

    name = "successor_field"
    Config = SuccessorFieldConfig
    description = "§7.3: successor features ψ(s,θ) as a multi-output particle GP, Q+ = ψᵀw, Langevin policy"

    def make_critic(self) -> SuccessorFeatureCritic:
        """ψ as a multi-output particle GP and the reward weights w (module docstring)."""
        return SuccessorFeatureCritic(self.obs_dim, self.action_dim, self.config, self.rng, self.info.reward_dims)

    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Reward fit and SARSA TD on ψ (module docstring)."""
        return self.critic.update(self.features(obs), np.asarray(action, dtype=np.float64), reward,
                                  self.features(next_obs), np.asarray(next_action, dtype=np.float64),
                                  terminated, episode_end)

    def reset_reward(self) -> None:
        """A new reward: forget w and its data, keep ψ (transfer)."""
        self.critic.reset_reward()

    def set_reward_weights(self, w: Array) -> None:
        """Install known reward weights w (length 1 + n_features, one more with ``reward_feature``) and freeze them."""
        self.critic.set_reward_weights(w)

    @property
    def particle_count(self) -> int:
        """Particles of the ψ field."""
        return self.critic.psi.size
