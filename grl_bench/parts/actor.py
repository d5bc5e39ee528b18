"""A Gaussian actor linear in fixed state features, for the RKHS actor-critic (Ch. 7a §3, Solution 2).

The chapter's actor is "a neural network s → μ(s), σ(s)" (§3.3). Here it is linear in a fixed
feature map of φ(s) (numpy only, analytic gradients):

    f(s) = [1,  φ(s),  √(2/D) cos(Ω φ(s) + b)]                        (F = 1 + d_s + D)

the constant, the linear block φ(s) (a linear policy is already the right shape for the
PD-like controllers of the point-mass and reacher tasks) and D random Fourier features of
the RBF kernel of lengthscale ℓ on φ(s) (Rahimi & Recht 2007: Ω_ij ~ N(0, 1/ℓ²),
b_j ~ U(0, 2π)), which add smooth non-linear corrections. Ω and b are drawn once from the
generator handed in and then fixed.

Per action coordinate d, with W_μ, W_σ ∈ ℝ^{F×d_a} the trained parameters:

    μ_d(s)     = c + h tanh(f(s)·W_μ[:, d])                       c, h: centre and half-width of the box
    log σ_d(s) = log σ_min + (log σ_max − log σ_min) · sigmoid(f_σ(s)·W_σ[:, d])

f_σ(s) is f(s) with the linear block set to 0 (the rows of W_σ on it stay 0): σ(s) depends on
the bounded features only, so a large |φ(s)| cannot flip σ between floor and ceiling.
    u ~ N(μ(s), diag σ(s)²),     θ = clip(u, low, high)

* **Mean in the box**: tanh-squashed, so μ(s) is always inside the box.
* **Entropy floor**: the sigmoid keeps log σ in (log σ_min, log σ_max) whatever the
  parameters — a floor no update can break (and a ceiling: σ can never outgrow the box).
* **Log-prob** is that of the *unclipped* sample u under N(μ, σ²) (the env receives the
  clipped θ). The score-function gradient is still unbiased: θ is a deterministic function of
  u, so ∇E_u[g(clip(u))] = E_u[g(clip(u)) ∇ log N(u; μ, σ²)]. The agent must therefore keep
  the u it drew beside the θ it returned.

Analytic score (ε = (u − μ)/σ, t = tanh(f·W_μ), s = sigmoid(f·W_σ)):

    ∂ log π/∂W_μ[:, d] = f · ε_d/σ_d · h (1 − t_d²)
    ∂ log π/∂W_σ[:, d] = f_σ · (ε_d² − 1) · (log σ_max − log σ_min) s_d (1 − s_d)

Parameters are flattened as [W_μ.ravel(), W_σ.ravel()]. :meth:`GaussianActor.step` ascends
a gradient with Adam (default; the score function's scale varies over orders of magnitude
with σ and the features) or plain SGD.

The module also holds what the agents that use this actor share (``rkhs_actor_critic`` and
stage 3 of ``staged_hybrid``): :class:`ActorConfig` (their hyperparameters), :class:`SampleLedger`
(the u behind each θ until its update arrives), :func:`actor_gradient` (the advantage
estimators) and :meth:`GaussianActor.fit_mean` (ridge regression of the mean onto target actions).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from grl_bench.config import AgentConfig, Range, param
from grl_bench.field.kernel import Array

OPTIMIZERS: tuple[str, ...] = ("adam", "sgd")
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8
_LOG_2PI = float(np.log(2.0 * np.pi))


class GaussianActor:
    """π_φ(θ|s): a box-clipped Gaussian with tanh mean and floored σ, linear in f(s) (module docstring).

    Args:
        obs_dim: length of φ(s).
        action_dim: d_a.
        rng: generator for the random Fourier features (drawn once here).
        n_fourier: D, random Fourier features (0 = constant and linear features only).
        fourier_lengthscale: ℓ of the RBF kernel the Fourier features approximate, in φ units.
        init_std: σ at initialisation (every state, every coordinate).
        std_min: σ_min, the entropy floor.
        std_max: σ_max, the ceiling.
        low, high: the action box.
        optimizer: ``"adam"`` or ``"sgd"``.
    """

    def __init__(self, obs_dim: int, action_dim: int, rng: np.random.Generator, n_fourier: int = 64,
                 fourier_lengthscale: float = 3.0, init_std: float = 0.5, std_min: float = 0.05,
                 std_max: float = 1.0, low: float = -1.0, high: float = 1.0, optimizer: str = "adam") -> None:
        checks = {
            "obs_dim": obs_dim >= 1, "action_dim": action_dim >= 1, "n_fourier": n_fourier >= 0,
            "fourier_lengthscale": fourier_lengthscale > 0, "std_min": std_min > 0,
            "std_max": std_max > std_min, "init_std": std_min < init_std < std_max, "high": high > low,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"invalid GaussianActor argument {name} (obs_dim={obs_dim}, action_dim={action_dim}, "
                                 f"n_fourier={n_fourier}, fourier_lengthscale={fourier_lengthscale}, "
                                 f"init_std={init_std}, std_min={std_min}, std_max={std_max}, box=[{low}, {high}])")
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer={optimizer!r} is not one of {OPTIMIZERS}")
        self.obs_dim, self.action_dim, self.n_fourier = int(obs_dim), int(action_dim), int(n_fourier)
        self.low, self.high = float(low), float(high)
        self.centre, self.half_width = 0.5 * (low + high), 0.5 * (high - low)
        self.log_std_min, self.log_std_max = float(np.log(std_min)), float(np.log(std_max))
        self.optimizer = optimizer
        self.omega = rng.standard_normal((obs_dim, n_fourier)) / fourier_lengthscale
        self.phase = rng.uniform(0.0, 2.0 * np.pi, n_fourier)
        F = self.n_features
        self.W_mu = np.zeros((F, action_dim))
        self.W_sigma = np.zeros((F, action_dim))
        span = self.log_std_max - self.log_std_min
        frac = (np.log(init_std) - self.log_std_min) / span
        self.W_sigma[0] = np.log(frac / (1.0 - frac))  # sigmoid(bias) puts σ at init_std
        self.adam_m = np.zeros(self.n_params)
        self.adam_v = np.zeros(self.n_params)
        self.adam_t = 0

    # ------------------------------------------------------------ shapes
    @property
    def n_features(self) -> int:
        """F = 1 + d_s + D."""
        return 1 + self.obs_dim + self.n_fourier

    @property
    def n_params(self) -> int:
        """Length of the flat parameter vector, 2 F d_a."""
        return 2 * self.n_features * self.action_dim

    @property
    def params(self) -> Array:
        """The flat parameter vector [W_μ.ravel(), W_σ.ravel()] (a copy)."""
        return np.concatenate([self.W_mu.ravel(), self.W_sigma.ravel()])

    def set_params(self, flat: Array) -> None:
        """Set W_μ, W_σ from a flat vector laid out as :attr:`params`."""
        flat = np.asarray(flat, dtype=np.float64).reshape(-1)
        if flat.shape[0] != self.n_params or not np.all(np.isfinite(flat)):
            raise ValueError(f"need {self.n_params} finite parameters, got shape {flat.shape}")
        k = self.W_mu.size
        self.W_mu = flat[:k].reshape(self.W_mu.shape).copy()
        self.W_sigma = flat[k:].reshape(self.W_sigma.shape).copy()

    # ------------------------------------------------------------ the policy
    def features(self, phi: Array) -> Array:
        """f(s) for φ(s) of shape (d_s,) → (F,), or (n, d_s) → (n, F)."""
        phi = np.asarray(phi, dtype=np.float64)
        x = np.atleast_2d(phi)
        rff = np.sqrt(2.0 / max(self.n_fourier, 1)) * np.cos(x @ self.omega + self.phase)
        f = np.hstack([np.ones((x.shape[0], 1)), x, rff])
        return f[0] if phi.ndim == 1 else f

    def _sigma_mask(self) -> Array:
        """1 on the features log σ uses (constant and Fourier), 0 on the linear block."""
        m = np.ones(self.n_features)
        m[1:1 + self.obs_dim] = 0.0
        return m

    def _pre(self, phi: Array) -> tuple[Array, Array, Array]:
        f = self.features(phi)
        return f, f @ self.W_mu, (f * self._sigma_mask()) @ self.W_sigma

    def mean(self, phi: Array) -> Array:
        """μ(s) (the greedy action), inside the box."""
        _, pm, _ = self._pre(phi)
        return self.centre + self.half_width * np.tanh(pm)

    def log_std(self, phi: Array) -> Array:
        """log σ(s) ∈ (log σ_min, log σ_max)."""
        _, _, ps = self._pre(phi)
        return self.log_std_min + (self.log_std_max - self.log_std_min) / (1.0 + np.exp(-ps))

    def sample(self, phi: Array, rng: np.random.Generator) -> tuple[Array, Array]:
        """(θ, u): the unclipped sample u ~ N(μ(s), σ(s)²) and the action θ = clip(u, low, high)."""
        mu = self.mean(phi)
        u = mu + np.exp(self.log_std(phi)) * rng.standard_normal(mu.shape)
        return np.clip(u, self.low, self.high), u

    def log_prob(self, phi: Array, u: Array) -> Array | float:
        """log N(u; μ(s), σ(s)²) of the unclipped sample u (a float, or (n,) for batches)."""
        mu, ls = self.mean(phi), self.log_std(phi)
        eps = (np.asarray(u) - mu) * np.exp(-ls)
        lp = (-0.5 * eps**2 - ls - 0.5 * _LOG_2PI).sum(-1)
        return float(lp) if np.ndim(lp) == 0 else lp

    def grad_log_prob(self, phi: Array, u: Array) -> Array:
        """∇_params log π(u|s), analytic (module docstring): (P,) or (n, P) for batches."""
        phi = np.asarray(phi, dtype=np.float64)
        single = phi.ndim == 1
        f, pm, ps = self._pre(np.atleast_2d(phi))
        u = np.atleast_2d(np.asarray(u, dtype=np.float64))
        t = np.tanh(pm)
        s = 1.0 / (1.0 + np.exp(-ps))
        span = self.log_std_max - self.log_std_min
        ls = self.log_std_min + span * s
        inv_sigma = np.exp(-ls)
        eps = (u - (self.centre + self.half_width * t)) * inv_sigma
        g_pm = eps * inv_sigma * self.half_width * (1.0 - t**2)  # ∂ log π / ∂ pre_μ, (n, d_a)
        g_ps = (eps**2 - 1.0) * span * s * (1.0 - s)  # ∂ log π / ∂ pre_σ
        n = f.shape[0]
        fs = f * self._sigma_mask()
        g = np.concatenate([(f[:, :, None] * g_pm[:, None, :]).reshape(n, -1),
                            (fs[:, :, None] * g_ps[:, None, :]).reshape(n, -1)], axis=1)
        return g[0] if single else g

    # ------------------------------------------------------------ learning
    def step(self, grad: Array, beta: float, phi: Array | None = None, max_mean_step: float = 0.0) -> None:
        """Gradient *ascent* on the parameters with step β (Adam or SGD).

        With ``max_mean_step`` = ε > 0 and the update's state ``phi``, a **trust region on the mean**:
        if the step would move μ(s) at that state by more than ε in any action coordinate, the W_μ part
        of the step is scaled down so that it moves by ε (W_σ's part is kept). Why (issue 37): Adam's
        step does not shrink with the advantage's scale, so the mean runs ahead of a critic that has
        not yet evaluated where it goes, into actions the field knows nothing about, and saturates
        there, where tanh's gradient vanishes (measured on Pusher-v5, docs/design.md §3.3).
        """
        grad = np.asarray(grad, dtype=np.float64).reshape(-1)
        if grad.shape[0] != self.n_params:
            raise ValueError(f"gradient has length {grad.shape[0]}, the actor has {self.n_params} parameters")
        if not np.all(np.isfinite(grad)):
            raise ValueError("actor gradient must be finite")
        if self.optimizer == "adam":
            b1, b2 = ADAM_BETAS
            self.adam_t += 1
            self.adam_m = b1 * self.adam_m + (1 - b1) * grad
            self.adam_v = b2 * self.adam_v + (1 - b2) * grad**2
            m_hat = self.adam_m / (1 - b1**self.adam_t)
            v_hat = self.adam_v / (1 - b2**self.adam_t)
            delta = beta * m_hat / (np.sqrt(v_hat) + ADAM_EPS)
        else:
            delta = beta * grad
        if max_mean_step > 0.0 and phi is not None:
            k = self.W_mu.size
            f = self.features(np.asarray(phi, dtype=np.float64))
            pre = f @ self.W_mu
            d_pre = f @ delta[:k].reshape(self.W_mu.shape)

            def moved(c: float) -> float:
                return float((self.half_width * np.abs(np.tanh(pre + c * d_pre) - np.tanh(pre))).max())

            if moved(1.0) > max_mean_step:  # the largest c ∈ [0, 1] that moves μ by ≤ ε (bisection; monotone in c)
                lo, hi = 0.0, 1.0
                for _ in range(40):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if moved(mid) <= max_mean_step else (lo, mid)
                delta[:k] *= lo
        self.set_params(self.params + delta)

    def fit_mean(self, phis: Array, targets: Array, ridge: float = 1e-3) -> None:
        """Set W_μ so that μ(s) ≈ ``targets`` on the states ``phis`` (ridge regression on atanh).

        Targets are mapped to pre-activations atanh((θ − c)/h), clipped to |·| ≤ 0.99 so a
        target on the box boundary stays finite; W_σ is left unchanged.
        """
        F = self.features(np.atleast_2d(phis))
        y = np.clip((np.atleast_2d(targets) - self.centre) / self.half_width, -0.99, 0.99)
        A = F.T @ F + ridge * F.shape[0] * np.eye(F.shape[1])
        self.W_mu = np.linalg.solve(A, F.T @ np.arctanh(y))

    # ------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """Features, parameters and optimiser state."""
        return {"omega": self.omega.copy(), "phase": self.phase.copy(), "W_mu": self.W_mu.copy(),
                "W_sigma": self.W_sigma.copy(), "adam_m": self.adam_m.copy(), "adam_v": self.adam_v.copy(),
                "adam_t": self.adam_t}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        for k in ("omega", "phase", "W_mu", "W_sigma", "adam_m", "adam_v"):
            setattr(self, k, np.array(state[k], dtype=np.float64))
        self.adam_t = int(state["adam_t"])


class SampleLedger:
    """The unclipped samples u behind recently returned actions θ = clip(u).

    In SARSA order the runner calls act(s), act(s′), then update(s, θ, …), so the u of θ must
    outlive one more act. Up to ``size`` (θ, u) pairs are kept; :meth:`lookup` finds the u
    whose θ equals the given action, or None for an action the actor did not draw (a held
    random action, one of the staged hybrid's earlier stages).
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self.entries: list[tuple[Array, Array]] = []

    def push(self, theta: Array, u: Array) -> None:
        """Remember that θ was drawn as u."""
        self.entries.append((np.array(theta, dtype=np.float64), np.array(u, dtype=np.float64)))
        del self.entries[: -self.size]

    def lookup(self, theta: Array) -> Array | None:
        """The u that produced θ (newest match), else None."""
        theta = np.asarray(theta, dtype=np.float64)
        for t, u in reversed(self.entries):
            if t.shape == theta.shape and np.array_equal(t, theta):
                return u.copy()
        return None

    def clear(self) -> None:
        """Forget everything (episode end)."""
        self.entries.clear()

    def state_dict(self) -> list[tuple[Array, Array]]:
        """The pairs, copied."""
        return [(t.copy(), u.copy()) for t, u in self.entries]

    def load_state_dict(self, state: list[tuple[Array, Array]]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.entries = [(np.array(t), np.array(u)) for t, u in state]


ADVANTAGES: tuple[str, ...] = ("td", "q_minus_v", "expected")
"""Advantage estimators of the actor update (:func:`actor_gradient`)."""

CriticFn = Callable[[Array, Array], Array]
"""(φ(s) (d_s,), θ (M, d_a)) → Q⁺(s, θ_j) (M,): the critic at one state."""


def actor_gradient(actor: GaussianActor, phi: Array, u: Array | None, td_error: float, mode: str,
                   q_fn: CriticFn, rng: np.random.Generator, n_samples: int) -> Array:
    """The actor's ascent direction at one decision, for advantage estimator ``mode``.

    ``u`` is the unclipped sample behind the action taken, or None when the actor did not
    draw that action (exploration); the score at an action π did not sample is no policy
    gradient, so such decisions always use ``"expected"``, which needs only the state.

    * ``"td"``: ∇ log π(u|s) · δ — the chapter's pseudocode (§3.3, "use TD error as advantage").
    * ``"q_minus_v"``: ∇ log π(u|s) · (Q⁺(s, θ) − V̂(s)), V̂(s) the mean of Q⁺(s, θ_j) over
      ``n_samples`` fresh θ_j ~ π(·|s) — the chapter's A_t = Q⁺(s_t, θ_t) − V(s_t) (§3.2).
    * ``"expected"``: (1/M) Σ_j ∇ log π(u_j|s) (Q⁺(s, θ_j) − V̂(s)) over the M fresh samples
      (V̂ their mean): the same A on the critic's own samples, so the gradient is an average
      over M actions instead of the one taken (lower variance, no dependence on δ).

    ``q_fn(phi, thetas (M, d_a)) -> (M,)`` evaluates the critic at one state.
    """
    if mode not in ADVANTAGES:
        raise ValueError(f"advantage={mode!r} is not one of {ADVANTAGES}")
    if u is None:
        mode = "expected"
    if mode == "td":
        return actor.grad_log_prob(phi, u) * td_error
    mu = actor.mean(phi)
    sigma = np.exp(actor.log_std(phi))
    U = mu + sigma * rng.standard_normal((n_samples, actor.action_dim))
    q = np.asarray(q_fn(phi, np.clip(U, actor.low, actor.high)), dtype=np.float64)
    v = float(q.mean())
    if mode == "q_minus_v":
        assert u is not None
        theta = np.clip(u, actor.low, actor.high)
        return actor.grad_log_prob(phi, u) * (float(q_fn(phi, theta[None])[0]) - v)
    G = actor.grad_log_prob(np.broadcast_to(phi, (n_samples, phi.shape[-1])), U)
    return ((q - v) @ G) / n_samples


@dataclass(frozen=True)
class ActorConfig(AgentConfig):
    """Hyperparameters of the Gaussian actor and its update (a part of the agent configs that use it)."""

    actor_lr: float = param(0.002, gt=0, search=Range(3e-4, 1e-2, log=True))
    """β, the actor's step size."""
    optimizer: str = param("adam", choices=OPTIMIZERS)
    """Actor step rule: 'adam' or 'sgd' (the chapter's plain gradient step)."""
    advantage: str = param("q_minus_v", choices=ADVANTAGES)
    """A_t: 'q_minus_v' (Q⁺ − V̂, Ch. 7a §3.2), 'td' (δ, the chapter's pseudocode) or 'expected' (sample average)."""
    advantage_samples: int = param(16, ge=2)
    """Fresh actor samples per decision for V̂(s) ('q_minus_v' and 'expected')."""
    n_fourier: int = param(64, ge=0)
    """D, random Fourier features of the actor (0 = constant + linear features only)."""
    fourier_lengthscale: float = param(3.0, gt=0)
    """ℓ of the RBF kernel the Fourier features approximate, in units of φ(s)."""
    init_std: float = 0.5
    """σ of the actor at initialisation."""
    std_min: float = param(0.3, gt=0)
    """σ_min, the entropy floor of the actor (greedy acts with the mean, so a high floor costs no precision)."""
    std_max: float = 1.0
    """σ_max, the ceiling of the actor's σ."""
    actor_warmup: int = param(0, ge=0)
    """Decisions before the first actor update."""
    max_mean_step: float = param(0.01, ge=0, search=Range(1e-3, 0.1, log=True))
    """ε of the trust region on the mean: one update moves μ(s) at its state by at most ε in any action
    coordinate (GaussianActor.step; 0 = no limit). 0.01: on Pusher-v5 the stage-3 actor of staged_hybrid
    no longer saturates (return −157 → −80 at 30k steps, against −296 without), PointMass-d8 is
    unchanged (3 seeds), and 0.002 was too slow there (docs/results.md, issue 37)."""

    def _check(self) -> None:
        self._require(self.std_max > self.std_min, "std_max", "std_max > std_min")
        self._require(self.std_min < self.init_std < self.std_max, "init_std", "std_min < init_std < std_max")

    def make_actor(self, obs_dim: int, action_dim: int, rng: np.random.Generator, low: float,
                   high: float) -> GaussianActor:
        """The actor these hyperparameters describe."""
        return GaussianActor(obs_dim, action_dim, rng, self.n_fourier, self.fourier_lengthscale, self.init_std,
                             self.std_min, self.std_max, low, high, self.optimizer)
