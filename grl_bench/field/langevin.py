"""Batched Langevin sampling of actions from the field (Ch. 7a §2.1–2.2, docs/design.md §3).

    θ_k = reflect(θ_{k−1} + ε ∇_θ Q⁺(s, θ_{k−1}) + √(2ελ) ξ_k),   ξ_k ~ N(0, I)

This is the unadjusted Langevin algorithm for π(θ|s) ∝ exp(Q⁺(s, θ)/λ) with step
h = ελ on log π. ``reflect`` folds a point back into the action box [low, high]^d
(mirror images), so chains never leave it. With ``metropolis=True`` each proposal is
accepted with the MALA probability, which makes π exactly stationary; the proposal
density of the reflected Gaussian is the sum over its nearest mirror images in each
dimension (images further than one box width away are dropped, negligible while
√(2ελ) is small against the box).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from grl_bench.field.kernel import Array

ValueAndGrad = Callable[[Array], tuple[Array, Array]]
"""θ (C, d) → (Q⁺ (C,), ∇_θ Q⁺ (C, d)) at a fixed state."""


def reflect(theta: Array, low: float | Array, high: float | Array) -> Array:
    """Fold points into [low, high] by mirror reflection at the bounds (any distance)."""
    theta = np.asarray(theta, dtype=np.float64)
    width = np.asarray(high) - np.asarray(low)
    t = np.mod(theta - low, 2.0 * width)
    folded = low + np.where(t > width, 2.0 * width - t, t)
    # exactly the identity inside (the fold alone moves interior points by an ulp)
    return np.where((theta >= low) & (theta <= high), theta, np.clip(folded, low, high))


_IMAGE_SIGNS = np.array([1.0, -1.0, -1.0, 1.0, 1.0])


def _log_reflected_normal(x: Array, mean: Array, std: float, low: float, high: float) -> Array:
    """log density at x of reflect(N(mean, std² I)), summed over dims (nearest images).

    The images of x are x, its mirrors 2·low − x and 2·high − x, and x ± 2w (w = high − low),
    formed as sign·x + offset in one broadcast: the same numbers as stacking them one by one,
    with fewer NumPy calls (the arrays are small, so the calls are the cost)."""
    w = high - low
    x = np.asarray(x)
    lead = (5,) + (1,) * x.ndim
    images = _IMAGE_SIGNS.reshape(lead) * x + np.array([0.0, 2 * low, 2 * high, 2 * w, -2 * w]).reshape(lead)
    dens = np.exp(-0.5 * ((images - mean) / std) ** 2).sum(0)
    return (np.log(np.maximum(dens, 1e-300)) - np.log(std * np.sqrt(2 * np.pi))).sum(-1)


@dataclass(frozen=True)
class LangevinChain:
    """A sampled chain: points (K+1, C, d), field values (K+1, C), MALA acceptance rate."""

    points: Array
    values: Array
    acceptance: float

    @property
    def final(self) -> Array:
        """The chains' last points θ_K, shape (C, d)."""
        return self.points[-1]


@dataclass(frozen=True)
class LangevinSampler:
    """Batched (MA)LA sampler in a box.

    Attributes:
        step_size: ε (the gradient step; the noise scale is √(2ελ)).
        temperature: λ of π ∝ exp(Q⁺/λ).
        n_steps: K, Langevin steps per action.
        metropolis: apply the MALA accept/reject correction.
        low: lower bound of every action coordinate.
        high: upper bound of every action coordinate.
    """

    step_size: float = 0.05
    temperature: float = 0.1
    n_steps: int = 10
    metropolis: bool = False
    low: float = -1.0
    high: float = 1.0

    def __post_init__(self) -> None:
        if self.step_size <= 0 or self.temperature <= 0:
            raise ValueError(f"step_size and temperature must be > 0, got {self.step_size}, {self.temperature}")
        if self.n_steps < 0:
            raise ValueError(f"n_steps must be >= 0, got {self.n_steps}")
        if not self.low < self.high:
            raise ValueError(f"need low < high, got [{self.low}, {self.high}]")

    def sample(self, value_and_grad: ValueAndGrad, theta0: Array, rng: np.random.Generator,
               start: tuple[Array, Array] | None = None) -> LangevinChain:
        """Run K steps from ``theta0`` (C, d); returns the whole chain.

        ``start``: (Q⁺, ∇Q⁺) at ``theta0`` if the caller has evaluated them already (``theta0``
        must then lie in the box), which saves one evaluation.
        """
        eps, lam = self.step_size, self.temperature
        std = float(np.sqrt(2 * eps * lam))
        theta = reflect(np.asarray(theta0, dtype=np.float64), self.low, self.high)
        q, g = value_and_grad(theta) if start is None else start
        pts = [theta]
        vals = [q]
        accepted = 0
        for _ in range(self.n_steps):
            mean = theta + eps * g
            prop = reflect(mean + std * rng.standard_normal(theta.shape), self.low, self.high)
            q_p, g_p = value_and_grad(prop)
            if self.metropolis:
                # forward q(prop | theta) and backward q(theta | prop) in one call: rows [prop; theta]
                log_fwd, log_bwd = np.split(_log_reflected_normal(
                    np.concatenate([prop, theta]), np.concatenate([mean, prop + eps * g_p]), std,
                    self.low, self.high), 2)
                log_a = (q_p - q) / lam + log_bwd - log_fwd
                acc = np.log(rng.random(theta.shape[0])) < log_a
                theta = np.where(acc[:, None], prop, theta)
                q = np.where(acc, q_p, q)
                g = np.where(acc[:, None], g_p, g)
                accepted += int(acc.sum())
            else:
                theta, q, g = prop, q_p, g_p
                accepted += theta.shape[0]
            pts.append(theta)
            vals.append(q)
        total = self.n_steps * theta.shape[0]
        return LangevinChain(np.stack(pts), np.stack(vals), accepted / total if total else 1.0)
