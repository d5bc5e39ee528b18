"""The particle critic shared by the field agents: TD on Q⁺ with MemoryUpdate (Ch. 7a §2.3–2.4).

One decision's update (SARSA order, Ch. 7a §2.4 steps 4–6):

    Q_t = Q⁺(s_t, θ_t),  Q_{t+1} = Q⁺(s_{t+1}, θ_{t+1})
    y_t = clip(r_t + γ Q_{t+1})          (no bootstrap when s_{t+1} is terminal)
    δ_t = y_t − Q_t
    Ω ← MemoryUpdate(((s_t, θ_t), y_t), δ_t, k, τ, Ω)

Departures from the chapter's pseudocode, all options of :class:`FieldConfig` (the
chapter-literal preset turns the optional ones off):

* **Target clipping** to [r_min/(1−γ), r_max/(1−γ)], with r_min/r_max the decision
  rewards seen so far: the GP mean is not an averaging operator and unclipped
  bootstrapping diverged in the prototype (docs/design.md §9, lesson 2).
* **Replay with n-step returns** (:class:`~grl_bench.parts.replay.TransitionReplay`): after the
  online update, ``replay_per_step`` stored transitions are drawn uniformly and reinforced with
  their n-step SARSA return Σ_k γ^k r_{j+k} + γ^n Q⁺(s_{j+n}, θ_{j+n}) under the current field
  (lesson 5).
* **Periodic ARD** every ``ard_every`` updates on a random subset of ``ard_subset``
  particles, noise σ_n² held fixed (a fitted σ_n² fell to where bootstrapping diverged).
  **Off by default**: fitted to the particles' TD targets — non-stationary, bootstrapped
  values, not samples of a fixed function — the marginal likelihood drove the lengthscales
  to their lower bound and σ_f² up, and the score fell, bounded or not (measured:
  docs/agent_notes.md#critic). The task-supplied observation scales set the resolution
  instead (docs/design.md §9, lesson 1). The chapter-literal preset turns ARD on.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from grl_bench.config import AgentConfig, Choice, Range, param
from grl_bench.field import (
    EVICTION_RULES,
    AdditiveActionField,
    AssociateOrInsert,
    ReinforcementField,
    StateBaselineField,
)
from grl_bench.field.ard import ARDBounds, LengthscalePrior, fit_ard
from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import (
    AdditiveActionKernel,
    ARDRBFKernel,
    Array,
    StateBaselineKernel,
    state_action_points,
)
from grl_bench.field.maximise import field_value_and_grad
from grl_bench.field.scale import StateScale
from grl_bench.parts.replay import TransitionReplay

LENGTHSCALE_RULES: tuple[str, ...] = ("data", "data_per_dim", "fixed", "sqrt_dim", "sqrt_rest")
DATA_RULES: tuple[str, ...] = ("data", "data_per_dim")
"""The lengthscale rules that follow the visited states (FieldCritic.rescale)."""
PRIOR_MEAN_RULES: tuple[str, ...] = ("data", "fixed")

ACTION_KERNELS: tuple[str, ...] = ("product", "baseline", "additive")
TAU_RULES: tuple[str, ...] = ("fixed", "budget")
GAMMA_RULES: tuple[str, ...] = ("fixed", "episode")
FIELD_SOLVERS: tuple[str, ...] = ("exact", "iterative")


@dataclass(frozen=True)
class FieldConfig(AgentConfig):
    """Hyperparameters of the particle critic (shared by every field agent)."""

    gamma: float = param(0.95, ge=0.0, lt=1.0, search=Range(0.8, 0.995, when=("gamma_rule", "fixed")))
    """Discount per decision under ``gamma_rule='fixed'`` (and until the episode length is known)."""
    gamma_rule: str = param("episode", choices=GAMMA_RULES, search=Choice(GAMMA_RULES))
    """'fixed': γ = ``gamma``; 'episode': γ = 1 − 1/H with the effective horizon H = T/5 decisions for
    episodes of T decisions (the task's control steps per episode over the run's action repeat),
    clipped to [0.9, 0.99]: 0.99 at T = 500 (dm_control at action repeat 2), 0.96 at T = 125
    (the point mass), 0.98 at T = 250 (the reacher) (issue 37; FieldCritic.set_episode_decisions)."""
    capacity: int = param(3000, ge=1, search=Choice((1000, 3000)))
    """N_max, particles kept in memory: under ``tau_rule='budget'`` the one resolution knob (issue 37:
    3000 is the size the iterative field keeps within ``sac``'s cost per decision; docs/design.md §3.2)."""
    noise_variance: float = param(0.5, gt=0, search=Range(0.1, 2.0, log=True))
    """σ_n² of the GP, in value units (≈0.5 keeps bootstrapping stable)."""
    signal_variance: float = param(4.0, gt=0, search=Range(0.5, 16.0, log=True))
    """Initial σ_f² of the kernel (ARD refits it)."""
    prior_mean: float = 0.0
    """m₀ under ``prior_mean_rule='fixed'`` (and before the first rescale under 'data')."""
    prior_mean_rule: str = param("data", choices=PRIOR_MEAN_RULES)
    """'data': at every rescale m₀ becomes the mean of the particle values, so that away from the
    particles Q⁺ is the average value and ∇_θQ⁺ points to better-than-average actions, not to where
    particles are dense (issue 22; docs/design.md §3.1); 'fixed': m₀ = ``prior_mean``."""
    state_lengthscale: float = param(1.0, gt=0)
    """Base lengthscale of every state dim: in units of the task's observation scale under 'fixed'
    (times √(dim φ(s)) under 'sqrt_dim'); under 'data_per_dim' the factor on Scott's bandwidth
    std_d·N^(−1/(D+4)) of the visited spread (kernel_lengthscales)."""
    action_lengthscale: float = param(0.5, gt=0)
    """Initial lengthscale of every action dim, the box being [-1, 1] (multiplied by √d_a under
    ``lengthscale_rule='sqrt_dim'``)."""
    data_lengthscale: float = param(0.5, gt=0)
    """c of the 'data' rule: every state dim's lengthscale is c·√(dim φ(s))·(RMS visited spread of
    φ(s)) (grl_bench.field.scale.block_lengthscales)."""
    lengthscale_rule: str = param("data", choices=LENGTHSCALE_RULES)
    """'data' (the default, issue 22): the √d rule on the state block divided by the RMS spread of
    the states visited so far (running moments, refreshed every ``rescale_every`` decisions;
    grl_bench.field.scale), the action block as under 'sqrt_dim'; 'data_per_dim': every state
    dim by Scott's bandwidth rule on its own visited spread; 'fixed': the two lengthscales as
    given; 'sqrt_dim': each block's lengthscale grows with the square root of its dimension, so
    that two random points of a block stay at a comparable kernel distance as the dimension grows;
    'sqrt_rest': as 'sqrt_dim',
    except that the state dims the task marks as deciding the reward (TaskInfo.reward_dims) keep
    ``state_lengthscale`` and only the rest of φ(s) is widened, by √(their number)
    (kernel_lengthscales)."""
    rescale_every: int = param(1000, ge=1)
    """Decisions between two rescales under the 'data' rules (the first ones come at decisions
    100, 250 and 500); each costs one O(N³) rebuild of the precision matrix."""
    scale_fit_width: float = param(0.0, ge=0)
    """s > 0: at every rescale, a MAP fit of the lengthscales and σ_f² on standardised states and
    standardised particle values, with a log-normal prior of width s centred at the 'data' rule's
    lengthscales (field.ard; the product or the baseline kernel); 0 = no fit."""
    tau: float = param(0.6, gt=0.0, le=1.0, search=Range(0.3, 0.95, when=("tau_rule", "fixed")))
    """Association threshold τ of MemoryUpdate under ``tau_rule='fixed'``."""
    tau_rule: str = param("budget", choices=TAU_RULES, search=Choice(TAU_RULES))
    """'fixed': τ = ``tau``; 'budget': the memory's budget sets the resolution (issue 37; docs/design.md
    §3.2): until the memory is full τ = ``fill_tau`` (only near-duplicates associate, so it fills), then
    τ = the median nearest-particle association of the memory (re-estimated every ``rescale_every``
    decisions on 64 particles), so a point is inserted when it is less covered than the typical particle
    is by its neighbour, and the capacity alone decides how fine the field is."""
    fill_tau: float = param(0.95, gt=0.0, le=1.0, search=Range(0.8, 0.99, when=("tau_rule", "budget")))
    """τ of ``tau_rule='budget'`` while the memory is not full (and its upper bound after)."""
    field_solver: str = param("iterative", choices=FIELD_SOLVERS)
    """How α = (K + σ_n² I)⁻¹(q − m₀) is kept: 'exact', the precision matrix (O(N²) memory and insert);
    'iterative', its residual and block Gauss–Southwell steps (O(N d) memory, O(N B d) per change;
    grl_bench.field.iterative_field; the product kernel only)."""
    solver_block: int = param(32, ge=1)
    """B of the iterative field: a particle and its B − 1 most coupled neighbours per step."""
    solver_steps: int = param(2, ge=0)
    """Gauss–Southwell steps of the iterative field per decision (IterativeField.settle)."""
    eta: float = param(0.5, gt=0.0, le=1.0, search=Range(0.1, 1.0))
    """Step η of associated particles toward the target."""
    novelty: float = param(0.0, ge=0.0, lt=1.0)
    """ν ∈ [0, 1): insert an unassociated point only if its posterior variance ratio exceeds ν,
    else project the update onto the particles (grl_bench.field.AssociateOrInsert; 0 = off)."""
    novelty_reward: float = param(0.0, ge=0)
    """β ≥ 0 of the count-based novelty reward over the particles: every decision's reward gains
    β (1 − max_i k(z, z_i)/σ_f²), 0 at a point the memory already holds and β far from it, so that TD
    carries optimism toward what the memory has not seen (issue 37, directed exploration; 0 = off)."""
    eviction: str = param("redundant", choices=EVICTION_RULES)
    """Eviction rule at capacity: 'lru', 'loo', 'redundant' or 'project' (grl_bench.field.memory: what each
    forgets, measured)."""
    action_kernel: str = param("product", choices=ACTION_KERNELS)
    """'product': one RBF over z = (φ(s), θ); 'baseline': the product RBF plus a state-only term,
    k = σ_f² k_s (c + k_a)/(1 + c), so that a state's value level does not pull the action gradient
    toward stored actions (grl_bench.field.kernel.StateBaselineKernel; issue 22); 'additive': the
    state RBF times the mean of one-dimensional RBFs over the action coordinates
    (grl_bench.field.kernel.AdditiveActionKernel; no ARD; the lengthscale rules then widen only the
    state block; docs/design.md §3)."""
    baseline_weight: float = param(1.0, ge=0, lt=1e6)
    """c of ``action_kernel='baseline'``: the prior weight of the state-only term against the
    state-action term (grl_bench.field.kernel.StateBaselineKernel)."""
    clip_targets: bool = True
    """Clip TD targets to the value range implied by the rewards seen."""
    replay_per_step: int = param(4, ge=0)
    """Replayed transitions per decision (0 = the chapter's purely online update)."""
    n_step: int = param(8, ge=1)
    """n of the replayed n-step returns."""
    replay_capacity: int = param(20000, ge=1)
    """Transitions kept for replay."""
    ard_every: int = param(0, ge=0)
    """Run ARD every this many updates (0 = never; the chapter-literal preset uses 500)."""
    ard_subset: int = param(200, ge=2)
    """Particles used by one ARD fit."""
    ard_min_lengthscale: float = param(0.05, gt=0, lt=20.0)
    """Lower ARD bound of every lengthscale (state dims in observation-scale units)."""
    ard_max_signal_variance: float = param(1000.0, gt=1e-2)
    """Upper ARD bound of σ_f²."""
    ard_prior_width: float = param(0.0, ge=0)
    """s of a log-normal hyperprior on every lengthscale, centred at its initial value (the
    lengthscale rule's), in log units: ARD becomes a MAP fit (grl_bench.field.ard.LengthscalePrior).
    0 = no prior, plain type-II maximum likelihood."""

    def _check(self) -> None:
        if self.field_solver == "iterative" and self.action_kernel != "product":
            raise ValueError(f"invalid field_solver='iterative' in {type(self).__name__} with "
                             f"action_kernel={self.action_kernel!r}: the iterative field is of the product kernel "
                             f"(need field_solver='exact' or action_kernel='product')")
        if self.field_solver == "iterative" and self.eviction == "loo":
            raise ValueError(f"invalid eviction='loo' in {type(self).__name__} with field_solver='iterative': "
                             f"'loo' reads diag P, which the iterative field does not keep "
                             f"(valid: 'lru', 'project', 'redundant')")
        if self.action_kernel != "product" and self.ard_every:
            raise ValueError(f"invalid ard_every={self.ard_every!r} in {type(self).__name__} with "
                             f"action_kernel={self.action_kernel!r}: ARD fits the product kernel only "
                             f"(need ard_every=0)")
        if self.action_kernel == "additive" and self.scale_fit_width:
            raise ValueError(f"invalid scale_fit_width={self.scale_fit_width!r} in {type(self).__name__} with "
                             f"action_kernel='additive': the fit is of the product and baseline kernels only "
                             f"(need scale_fit_width=0)")

    @property
    def rescales(self) -> bool:
        """Whether the critic rescales from the data (a 'data' lengthscale or prior-mean rule)."""
        return self.lengthscale_rule in DATA_RULES or self.prior_mean_rule == "data"


def budget_tau(field: ReinforcementField, fill_tau: float, rng: np.random.Generator) -> float:
    """τ of ``tau_rule='budget'`` (FieldConfig): ``fill_tau`` until ``field``'s memory is full, then the
    median, over 64 particles drawn at random, of each one's largest association with another
    particle (capped at ``fill_tau``): the memory's own resolution, which its capacity sets."""
    n = field.size
    if n < field.memory.capacity or n < 2:
        return fill_tau
    sample = rng.choice(n, size=min(n, 64), replace=False)
    a = field.cross_kernel(field.memory.Z[sample]) / field.kernel.signal_variance
    a[np.arange(sample.size), sample] = -np.inf
    return float(min(fill_tau, np.median(a.max(1))))


def resolution(field: ReinforcementField, config: FieldConfig, tau: float, due: int, clock: int,
               rng: np.random.Generator) -> tuple[float, int]:
    """(τ, due) of ``config.tau_rule`` at ``clock`` (the learner's count of its updates), given the τ in
    use and the clock ``due`` at which 'budget' re-estimates it: 'fixed' keeps ``tau``; 'budget' takes
    :func:`budget_tau` at every call until the memory is full, then once per ``rescale_every`` ticks."""
    if config.tau_rule == "budget" and (field.size < field.memory.capacity or clock >= due):
        tau = budget_tau(field, config.fill_tau, rng)
        if field.size >= field.memory.capacity:
            due = clock + config.rescale_every
    return tau, due


def episode_discount(decisions: int) -> float:
    """γ of ``gamma_rule='episode'`` for episodes of ``decisions`` decisions: 1 − 1/H with H = T/5,
    clipped to [0.9, 0.99] (FieldConfig.gamma_rule)."""
    return float(np.clip(1.0 - 5.0 / decisions, 0.9, 0.99))


def kernel_lengthscales(config: FieldConfig, state_dim: int, action_dim: int,
                        reward_dims: tuple[int, ...] = ()) -> Array:
    """The initial lengthscales of z = (φ(s), θ), shape (state_dim + action_dim,).

    ``fixed``: ℓ_s = ``state_lengthscale`` on every state dim, ℓ_a = ``action_lengthscale`` on every
    action dim. ``sqrt_dim``: ℓ_s = ``state_lengthscale``·√state_dim and ℓ_a =
    ``action_lengthscale``·√action_dim. Why: for two independent points of a d-dimensional block the
    expected squared scaled distance is Σ_d E(Δ_d²)/ℓ² ∝ d/ℓ², so with a fixed ℓ the kernel between
    two random actions decays as e^(−c·d) — at d_a = 8 and ℓ_a = 0.5 it is ≈ e^(−10.7): the field sits
    at its prior away from a particle and ∇_θQ⁺ ≈ 0. Scaling ℓ² with d keeps that distance constant
    (the dimension-scaled lengthscale prior of high-dimensional Bayesian optimisation, Hvarfner et
    al. 2024). Either block may be empty (0 dims).

    ``data`` and ``data_per_dim``: ``sqrt_dim`` until the first rescale; from then on
    (:meth:`FieldCritic.rescale`) every state dim gets ``data_lengthscale``·√state_dim·s̄, s̄ the
    RMS visited spread of φ(s) (``data``; grl_bench.field.scale.block_lengthscales), or Scott's
    bandwidth on its own visited spread, ``state_lengthscale``·std_d·N^(−1/(D+4)) for N =
    ``capacity`` particles in D = state_dim + action_dim dims (``data_per_dim``;
    grl_bench.field.scale.data_lengthscales). The action block keeps ``sqrt_dim``'s (the box is known).

    ``sqrt_rest``: the state dims in ``reward_dims`` (those that decide the reward on their own,
    e.g. the reacher's target − fingertip) keep ℓ_s, the other R state dims get ℓ_s·√R, actions as
    under ``sqrt_dim``. The hypothesis it tests: widening the reward-deciding dims by √state_dim
    blurs the reward zone, while the redundant dims (joint angles, velocities) are what make two
    states look far apart. With no ``reward_dims`` it equals ``sqrt_dim``.

    Under ``action_kernel='additive'`` every action coordinate is a block of its own (the kernel
    is a mean of one-dimensional RBFs), so the rules leave ℓ_a as given.
    """
    bad = [j for j in reward_dims if not 0 <= j < state_dim]
    if bad:
        raise ValueError(f"reward_dims {bad} are not state dims (valid: 0..{state_dim - 1})")
    rule = config.lengthscale_rule
    ls_s, ls_a = config.state_lengthscale, config.action_lengthscale
    state = np.full(state_dim, ls_s)
    if rule != "fixed":
        widened = np.ones(state_dim, dtype=bool)  # sqrt_dim: every state dim
        if rule == "sqrt_rest":
            widened[list(reward_dims)] = False
        state[widened] *= np.sqrt(max(int(widened.sum()), 1))
        if config.action_kernel != "additive":
            ls_a *= np.sqrt(max(action_dim, 1))
    return np.concatenate([state, np.full(action_dim, ls_a)])


def rule_lengthscales(config: FieldConfig, scale: StateScale, initial: Array, action_dim: int) -> Array:
    """A 'data' rule's lengthscales now: ``initial`` (kernel_lengthscales) with the state block from
    the visited spread in ``scale`` — the block rule, or Scott's per dim under 'data_per_dim' for a
    smoother over ``capacity`` particles in state_dim + action_dim dims."""
    ls = np.array(initial, dtype=np.float64)
    d_s = scale.moments.dim
    if config.lengthscale_rule == "data_per_dim":
        ls[:d_s] = scale.lengthscales(config.state_lengthscale, True, config.capacity, d_s + action_dim)
    else:
        ls[:d_s] = scale.lengthscales(config.data_lengthscale)
    return ls


def kernel_summary(kernel: ARDRBFKernel | StateBaselineKernel | AdditiveActionKernel, state_dim: int,
                   noise_variance: float, prior_mean: float, rescales: int) -> dict[str, object]:
    """A field's scale, per block, as result files and recordings carry it (Evaluation.kernel)."""
    ls = kernel.lengthscales
    return {"state_lengthscales": [float(x) for x in ls[:state_dim]],
            "action_lengthscales": [float(x) for x in ls[state_dim:]],
            "signal_variance": float(kernel.signal_variance), "noise_variance": float(noise_variance),
            "prior_mean": float(prior_mean), "rescales": int(rescales)}


SEED_PRESET = {"replay_per_step": 0, "n_step": 1, "ard_every": 500}
"""Overrides that make a field agent follow the chapter's pseudocode literally (online, 1-step)."""


class FieldCritic:
    """Q⁺ over particles, trained by field TD with MemoryUpdate (module docstring)."""

    def __init__(self, state_dim: int, action_dim: int, config: FieldConfig, rng: np.random.Generator,
                 reward_dims: tuple[int, ...] = ()) -> None:
        self.config = config
        self.rng = rng
        self.state_dim = state_dim
        self.action_dim = action_dim
        ls = kernel_lengthscales(config, state_dim, action_dim, reward_dims)
        self.initial_lengthscales = ls
        if config.action_kernel == "baseline":
            self.field = StateBaselineField(
                StateBaselineKernel.from_lengthscales(ls, config.signal_variance, state_dim, config.baseline_weight),
                config.capacity, config.noise_variance, config.prior_mean, config.eviction)  # type: ignore[arg-type]
        elif config.action_kernel == "additive":
            self.field = AdditiveActionField(
                AdditiveActionKernel.from_lengthscales(ls, config.signal_variance, state_dim), config.capacity,
                config.noise_variance, config.prior_mean, config.eviction)  # type: ignore[arg-type]
        elif config.field_solver == "iterative":
            self.field = IterativeField(
                ARDRBFKernel.from_lengthscales(ls, config.signal_variance), state_dim, config.capacity,
                config.noise_variance, config.prior_mean, config.eviction,  # type: ignore[arg-type]
                block_size=config.solver_block, relax_blocks=config.solver_steps)
        else:
            self.field = ReinforcementField(
                ARDRBFKernel.from_lengthscales(ls, config.signal_variance), state_dim, config.capacity,
                config.noise_variance, config.prior_mean, config.eviction)  # type: ignore[arg-type]
        tau = config.fill_tau if config.tau_rule == "budget" else config.tau
        self.memory_update = AssociateOrInsert(tau, config.eta, config.novelty)
        self.resolution_due = 0  # the update at which tau_rule='budget' re-estimates τ
        self.gamma = config.gamma  # the discount in use (gamma_rule; set_episode_decisions)
        self.replay = (TransitionReplay(config.replay_capacity, state_dim + action_dim)
                       if config.replay_per_step else None)
        self.r_min = np.inf
        self.r_max = -np.inf
        self.updates = 0
        self.inserts = 0
        self.scale = StateScale(state_dim, config.rescale_every)

    def value(self, phi_s: Array, theta: Array) -> Array:
        """Q⁺(φ(s), θ) for a batch of actions at one state (θ: (C, d_a))."""
        theta = np.atleast_2d(theta)
        return self.field.value(state_action_points(phi_s, theta))

    def value_and_grad_fn(self, phi_s: Array, dtype: type = np.float64):  # noqa: ANN201
        """θ (C, d_a) → (Q⁺, ∇_θ Q⁺) at a fixed state, for the Langevin sampler: the chains stay at one
        state, so the product kernel's state factor is formed once per decision
        (grl_bench.field.maximise.field_value_and_grad, whose ``dtype`` float32 sums in single
        precision; other kernels as they are)."""
        return field_value_and_grad(self.field, phi_s, dtype)

    def optimistic_value_and_grad_fn(self, phi_s: Array, beta: float):  # noqa: ANN201
        """θ (C, d_a) → (Q⁺ + β σ, ∇_θ(Q⁺ + β σ)) at a fixed state, σ the field's posterior std
        (the directed-exploration energy of LangevinPolicy's ``ucb_bonus``)."""

        def f(theta: Array) -> tuple[Array, Array]:
            Z = state_action_points(phi_s, theta)
            q, gq, std, gstd = self.field.value_gradient_and_std(Z)
            return q + beta * std, gq + beta * gstd

        return f

    def clip(self, y: float | Array) -> float | Array:
        """Clip targets to [r_min/(1−γ), r_max/(1−γ)] (when enabled and rewards were seen)."""
        if not self.config.clip_targets or not np.isfinite(self.r_min):
            return y
        g = 1.0 - self.gamma
        return np.clip(y, min(self.r_min, 0.0) / g, max(self.r_max, 0.0) / g)

    def td_target(self, r: float, phi_s2: Array, theta2: Array, terminated: bool) -> float:
        """y = clip(r + γ Q⁺(s′, θ′)), without bootstrap at a terminal state."""
        boot = 0.0 if terminated else self.gamma * float(self.value(phi_s2, theta2)[0])
        return float(self.clip(r + boot))

    def set_episode_decisions(self, decisions: int) -> None:
        """The run's episode length T in decisions: under ``gamma_rule='episode'`` γ = clip(1 − 5/T, 0.9,
        0.99) (the config's docstring); under 'fixed' nothing changes."""
        if decisions < 1:
            raise ValueError(f"episode length must be >= 1 decision, got {decisions}")
        if self.config.gamma_rule == "episode":
            self.gamma = episode_discount(decisions)

    def association_threshold(self, clock: int) -> float:
        """τ of the memory update now: ``tau``, or under ``tau_rule='budget'`` :func:`budget_tau`,
        re-estimated at every call until the memory is full and then once per ``rescale_every``
        ticks of ``clock`` (the caller's count of its updates)."""
        tau, self.resolution_due = resolution(self.field, self.config, self.memory_update.tau, self.resolution_due,
                                              clock, self.rng)
        if tau != self.memory_update.tau:
            self.memory_update = dataclasses.replace(self.memory_update, tau=tau)
        return tau

    def reinforce(self, z: Array, y: float, row: Array | None = None) -> tuple[float, str]:
        """MemoryUpdate with the particle (z, y); returns (δ, what was done). ``row``: k(z, Z) if the
        caller has it from a batch (valid while no particle was inserted or removed since)."""
        f = self.field
        f.memory.now = self.updates  # an insert's birth stamp (memory_horizon)
        self.association_threshold(self.updates)
        if f.size:
            k = f.cross_kernel(z)[0] if row is None else row  # one kernel row: both Q⁺(z) and the association
            delta = y - (f.prior_mean + float(k @ f.alpha))
            report = self.memory_update(f, z, y, delta, association=k / f.kernel.signal_variance)
        else:
            delta = y - f.prior_mean
            report = self.memory_update(f, z, y, delta)
        self.inserts += report.kind == "insert"
        return delta, report.kind

    @property
    def memory_horizon(self) -> int:
        """How many decisions back the oldest particle still in memory was inserted (1: in the latest
        update) — how far back the field remembers; a FIFO of N particles that all came from inserts
        has horizon N."""
        n = self.field.size
        return int(self.updates - self.field.memory.born[:n].min()) if n else 0

    def update(
        self, phi_s: Array, theta: Array, r: float, phi_s2: Array, theta2: Array, terminated: bool, episode_end: bool
    ) -> dict[str, float]:
        """One SARSA decision update, then replay and the ARD schedule."""
        if not np.isfinite(r):
            raise ValueError(f"reward must be finite, got {r}")
        z = np.concatenate([phi_s, theta])
        r += self.novelty_reward(z)
        self.r_min, self.r_max = min(self.r_min, r), max(self.r_max, r)
        self.observe_state(phi_s)
        y = self.td_target(r, phi_s2, theta2, terminated)
        delta, _ = self.reinforce(z, y)
        cfg = self.config
        if self.replay is not None:
            self.replay.add(z, r, np.concatenate([phi_s2, theta2]), terminated, episode_end)
            idx = self.rng.integers(0, self.replay.size, size=cfg.replay_per_step)
            # the newest slots are replayed from their stored position in the ring
            idx = (self.replay.head - self.replay.size + idx) % self.replay.capacity
            Zr, Yr = self.replay.nstep_targets(idx, self.field, self.gamma, cfg.n_step)
            for zj, yj in zip(Zr, np.atleast_1d(self.clip(Yr)), strict=True):
                self.reinforce(zj, float(yj))
        self.field.settle()
        self.updates += 1
        if cfg.ard_every and self.updates % cfg.ard_every == 0:
            self.fit_hyperparameters()
        return {"td_error": delta, "particles": float(self.field.size), "memory_horizon": float(self.memory_horizon)}

    def novelty_reward(self, z: Array) -> float:
        """β (1 − max_i k(z, z_i)/σ_f²) of ``novelty_reward`` (β with an empty memory; 0 when off)."""
        beta = self.config.novelty_reward
        if beta == 0.0:
            return 0.0
        f = self.field
        return beta * (1.0 - float(f.association(z).max())) if f.size else beta

    # ------------------------------------------------------------ the scale from the data
    def observe_state(self, phi_s: Array) -> bool:
        """Add φ(s) to the visited-state moments; rescale when one is due. Returns whether it rescaled."""
        if not self.config.rescales or not self.scale.observe(phi_s):
            return False
        self.rescale()
        return True

    def rescale(self) -> None:
        """Set the kernel's scale from the data (issue 22; docs/design.md §3.1), then rebuild P once.

        Under ``lengthscale_rule='data'`` the state lengthscales follow the visited spread; under
        ``prior_mean_rule='data'`` m₀ becomes the mean particle value; with ``scale_fit_width`` a MAP
        fit around the rule's lengthscales follows. The particles themselves do not move.
        """
        cfg, f = self.config, self.field
        kernel = f.kernel
        if cfg.lengthscale_rule in DATA_RULES:
            ls = rule_lengthscales(cfg, self.scale, self.initial_lengthscales, self.action_dim)
            kernel = dataclasses.replace(kernel, log_lengthscales=np.log(ls))
        if cfg.prior_mean_rule == "data" and f.size >= 2:
            f.prior_mean = float(f.memory.q.mean())
        if cfg.scale_fit_width > 0 and f.size >= 10:
            kernel = self._standardised_fit(kernel)
        f.set_kernel(kernel)
        self.scale.rescales += 1

    def _standardised_fit(self, kernel: ARDRBFKernel | StateBaselineKernel) -> ARDRBFKernel | StateBaselineKernel:
        """MAP fit of ℓ and σ_f² on a subset of the memory in standardised units: states divided by
        their visited spread, values centred at m₀ and divided by their spread; σ_n² held at the
        field's value in those units. The prior's centre is ``kernel``'s lengthscales (the rule's)."""
        f, cfg = self.field, self.config
        n = f.size
        sub = self.rng.choice(n, size=min(n, cfg.ard_subset), replace=False)
        q = f.memory.q
        sd_q = float(q.std())
        if not sd_q > 1e-8:
            return kernel
        unit = np.ones(kernel.dim)
        unit[: self.state_dim] = self.scale.units()
        Z = f.memory.Z[sub] / unit
        y = (q[sub] - f.prior_mean) / sd_q
        centre = kernel.lengthscales / unit
        start = dataclasses.replace(kernel, log_lengthscales=np.log(centre),
                                    log_signal_variance=float(np.log(kernel.signal_variance / sd_q**2).clip(-4.6, 6.9)))
        bounds = ARDBounds(lengthscale=(cfg.ard_min_lengthscale, 20.0 * max(1.0, centre.max())),
                           signal_variance=(1e-2, cfg.ard_max_signal_variance))
        fitted, _, _ = fit_ard(start, f.noise_variance / sd_q**2, Z, y, bounds,
                               prior=LengthscalePrior(centre, cfg.scale_fit_width))
        return dataclasses.replace(fitted, log_lengthscales=fitted.log_lengthscales + np.log(unit),
                                   log_signal_variance=fitted.log_signal_variance + 2 * np.log(sd_q))

    def kernel_summary(self) -> dict[str, object]:
        """The scale the field uses now, per block (for the result file and the recording)."""
        f = self.field
        out = kernel_summary(f.kernel, self.state_dim, f.noise_variance, f.prior_mean, self.scale.rescales)
        out["tau"] = float(self.memory_update.tau)
        out["gamma"] = float(self.gamma)
        if isinstance(f, IterativeField) and f.size:  # how far from solved the iterative field is (F12)
            out["residual_max"] = float(np.abs(f.residual).max())
            out["residual_rms"] = float(np.sqrt(np.mean(f.residual ** 2)))
        return out

    def fit_hyperparameters(self) -> float | None:
        """ARD on a random subset of the memory (docs/design.md §3); returns the LML or None."""
        n = self.field.size
        if n < 10:
            return None
        m = min(n, self.config.ard_subset)
        sub = self.rng.choice(n, size=m, replace=False)
        Z = self.field.memory.Z[sub]
        y = self.field.memory.q[sub] - self.field.prior_mean
        bounds = ARDBounds(lengthscale=(self.config.ard_min_lengthscale, 20.0),
                           signal_variance=(1e-2, self.config.ard_max_signal_variance))
        prior = (LengthscalePrior(self.initial_lengthscales, self.config.ard_prior_width)
                 if self.config.ard_prior_width > 0 else None)
        kernel, _, lml = fit_ard(self.field.kernel, self.field.noise_variance, Z, y, bounds, prior=prior)
        self.field.set_kernel(kernel)
        return lml

    def state_dict(self) -> dict[str, object]:
        """Field, replay and counters."""
        rep = None
        if self.replay is not None:
            r = self.replay
            rep = {k: getattr(r, k).copy() for k in ("z", "z_next", "r", "terminal", "boundary")}
            rep.update(size=r.size, head=r.head)
        return {"field": self.field.state_dict(), "replay": rep, "r_min": self.r_min, "r_max": self.r_max,
                "updates": self.updates, "inserts": self.inserts,
                "tau": self.memory_update.tau, "resolution_due": self.resolution_due, "gamma": self.gamma,
                "scale": self.scale.state_dict()}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.field.load_state_dict(state["field"])  # type: ignore[arg-type]
        rep = state["replay"]
        if rep is not None and self.replay is not None:
            for k, v in rep.items():  # type: ignore[attr-defined]
                setattr(self.replay, k, v.copy() if isinstance(v, np.ndarray) else v)
        self.r_min, self.r_max = float(state["r_min"]), float(state["r_max"])  # type: ignore[arg-type]
        self.updates, self.inserts = int(state["updates"]), int(state["inserts"])  # type: ignore[call-overload]
        if "tau" in state:  # states saved before issue 37 lack the budget rule's τ
            self.memory_update = dataclasses.replace(self.memory_update, tau=float(state["tau"]))  # type: ignore[arg-type]
            self.resolution_due = int(state["resolution_due"])  # type: ignore[call-overload]
            self.gamma = float(state["gamma"])  # type: ignore[arg-type]
        if "born" in state and "born" not in state["field"]:  # states of before the memory kept birth stamps
            self.field.memory.born[: self.field.size] = np.asarray(state["born"])[: self.field.size]  # type: ignore[index]
        if "scale" in state:  # states saved before issue 22 lack the scale's statistics
            self.scale.load_state_dict(state["scale"])  # type: ignore[arg-type]
