"""The energy policy of a reinforcement field and its score function (Ch. 7a §6, Solution 5).

The field Q⁺(z) = m₀ + k(z, Z) α, α = P (q − m₀ 1), P = (K + σ_n² I)⁻¹, induces the policy

    π_Ω(θ|s) = exp(Q⁺(s, θ)/λ) / ∫ exp(Q⁺(s, θ′)/λ) dθ′              (θ in the action box)

Its trained weights are the particle values q. Q⁺ is linear in q with

    ∂Q⁺(z)/∂q = k(z, Z) P            (a row vector, shape (N,))

so the score of the energy policy is the exponential-family identity

    ∇_q log π_Ω(θ|s) = (∂Q⁺(s, θ)/∂q − E_{θ′∼π_Ω(·|s)}[∂Q⁺(s, θ′)/∂q]) / λ
                     = (k(z, Z) − E_{θ′}[k(z′, Z)]) P / λ,    z = (φ(s), θ), z′ = (φ(s), θ′).

The same policy parametrised by the field's **weights** α (Q⁺ = m₀ + k(z, Z) α, the chapter's
"adjust weights") has ∂Q⁺(z)/∂α = k(z, Z), hence the score without P,

    ∇_α log π_Ω(θ|s) = (k(z, Z) − E_{θ′}[k(z′, Z)]) / λ,       ∇_q = P ∇_α,

which every field solver computes in O(B M N d) (``wrt='weights'``; a step is applied by
ReinforcementField.add_to_weights, again without P).

The expectation is estimated with Langevin samples of π_Ω (:func:`sample_energy_policy`,
batched over states and chains); :func:`exact_score_gradient_on_grid` computes it by
quadrature on a 1-D action grid, for tests. P is symmetric, so the product with P is taken
once after the (weighted) sum over decisions: O(B M N + N²) for B decisions with M samples.
"""

from __future__ import annotations

import numpy as np

from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import Array
from grl_bench.field.langevin import LangevinSampler
from grl_bench.field.maximise import field_value_and_grad


def _rows(field: ReinforcementField, Z: Array) -> Array:
    Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
    if Z.shape[1] != field.kernel.dim:
        raise ValueError(f"augmented points must have dim {field.kernel.dim}, got shape {Z.shape}")
    return Z


def q_sensitivity(field: ReinforcementField, Z: Array) -> Array:
    """∂Q⁺(z)/∂q = k(z, Z) P for every row z of Z, shape (n, N)."""
    Z = _rows(field, Z)
    if field.size == 0:
        return np.zeros((Z.shape[0], 0))
    return field.precision_matvec(field.cross_kernel(Z).T).T  # k(z, Z) P, P symmetric


def score_gradient(field: ReinforcementField, z: Array, samples_z: Array, lam: float) -> Array:
    """∇_q log π_Ω(θ|s) at z = (φ(s), θ), with E_π estimated by the rows of ``samples_z`` (M, d); (N,)."""
    z = _rows(field, z)
    if z.shape[0] != 1:
        raise ValueError(f"z must be one augmented point, got shape {z.shape}")
    return weighted_score_gradient(field, z, _rows(field, samples_z)[None], np.ones(1), lam)


SCORE_PARAMETERS: tuple[str, ...] = ("values", "weights")
"""What a score is the gradient with respect to: the particle values q or the weights α (module docstring)."""


def weighted_score_gradient(field: ReinforcementField, Z: Array, samples_Z: Array, weights: Array,
                            lam: float, wrt: str = "values") -> Array:
    """Σ_b w_b ∇ log π_Ω(θ_b|s_b) with respect to the values q (``wrt='values'``) or the weights α
    (``'weights'``, no product with P), shape (N,).

    Args:
        Z: the decisions' augmented points (φ(s_b), θ_b), shape (B, d).
        samples_Z: samples (φ(s_b), θ′_bm) of π_Ω(·|s_b), shape (B, M, d).
        weights: w_b (e.g. advantages), shape (B,).
        lam: the temperature λ.
        wrt: one of :data:`SCORE_PARAMETERS`.
    """
    if lam <= 0:
        raise ValueError(f"temperature must be > 0, got {lam}")
    if wrt not in SCORE_PARAMETERS:
        raise ValueError(f"wrt={wrt!r} is not one of {SCORE_PARAMETERS}")
    Z = _rows(field, Z)
    samples_Z = np.asarray(samples_Z, dtype=np.float64)
    B = Z.shape[0]
    if samples_Z.ndim != 3 or samples_Z.shape[0] != B or samples_Z.shape[2] != Z.shape[1]:
        raise ValueError(f"samples_Z must have shape ({B}, M, {Z.shape[1]}), got {samples_Z.shape}")
    weights = np.asarray(weights, dtype=np.float64).reshape(B)
    if field.size == 0:
        return np.zeros(0)
    M = samples_Z.shape[1]
    k_taken = field.cross_kernel(Z)  # (B, N), from the field's cached z_i/ℓ
    k_expected = field.cross_kernel(samples_Z.reshape(B * M, -1)).reshape(B, M, -1).mean(1)
    g = weights @ (k_taken - k_expected)
    return (g if wrt == "weights" else field.precision_matvec(g)) / lam


def sample_energy_policy(field: ReinforcementField, states: Array, sampler: LangevinSampler, n_chains: int,
                         rng: np.random.Generator, keep: int = 1) -> Array:
    """Langevin samples of π_Ω(·|s_b) for every state, shape (B, n_chains·keep, d_a).

    ``n_chains`` chains per state start uniformly in the box and run ``sampler.n_steps`` steps,
    all B·C chains in one batch (one Gram block per step); the last ``keep`` points of each
    chain are the samples. The sampler's temperature should be the policy's λ.
    """
    states = np.atleast_2d(np.asarray(states, dtype=np.float64))
    B = states.shape[0]
    d_a = field.kernel.dim - field.state_dim
    if states.shape[1] != field.state_dim:
        raise ValueError(f"states must have dim {field.state_dim}, got shape {states.shape}")
    if n_chains < 1 or not 1 <= keep <= sampler.n_steps + 1:
        raise ValueError(f"need n_chains >= 1 and 1 <= keep <= n_steps + 1, got {n_chains}, {keep}")
    value_and_grad = field_value_and_grad(field, states)  # the states' kernel factor formed once
    theta0 = rng.uniform(sampler.low, sampler.high, (B * n_chains, d_a))
    pts = sampler.sample(value_and_grad, theta0, rng).points[-keep:]  # (keep, B·C, d_a)
    return pts.reshape(keep, B, n_chains, d_a).transpose(1, 2, 0, 3).reshape(B, n_chains * keep, d_a)


def augment(states: Array, actions: Array) -> Array:
    """(φ(s_b), θ_bm) for states (B, d_s) and actions (B, M, d_a) → (B, M, d_s + d_a)."""
    states = np.atleast_2d(states)
    B, M = actions.shape[:2]
    return np.concatenate([np.broadcast_to(states[:, None, :], (B, M, states.shape[1])), actions], axis=2)


def _grid_points(field: ReinforcementField, phi_s: Array, grid: Array) -> Array:
    if field.kernel.dim - field.state_dim != 1:
        raise ValueError("the grid routines need a field with a 1-D action")
    grid = np.asarray(grid, dtype=np.float64).reshape(-1)
    return np.column_stack([np.broadcast_to(np.asarray(phi_s, dtype=np.float64), (grid.size, field.state_dim)), grid])


def _trapezoid_weights(grid: Array) -> Array:
    grid = np.asarray(grid, dtype=np.float64).reshape(-1)
    w = np.zeros(grid.size)
    dx = np.diff(grid)
    w[:-1] += dx / 2
    w[1:] += dx / 2
    return w


def log_prob_on_grid(field: ReinforcementField, phi_s: Array, theta: float, grid: Array, lam: float) -> float:
    """log π_Ω(θ|s) with the normaliser ∫ exp(Q⁺/λ) by the trapezoid rule on ``grid`` (1-D actions)."""
    q = field.value(_grid_points(field, phi_s, grid)) / lam
    top = q.max()
    log_norm = top + np.log(_trapezoid_weights(grid) @ np.exp(q - top))
    return float(field.value(_grid_points(field, phi_s, np.array([theta])))[0] / lam - log_norm)


def exact_score_gradient_on_grid(field: ReinforcementField, phi_s: Array, theta: float, grid: Array,
                                 lam: float) -> Array:
    """∇_q log π_Ω(θ|s) with E_π by quadrature on ``grid`` (the derivative of :func:`log_prob_on_grid`), (N,)."""
    Zg = _grid_points(field, phi_s, grid)
    q = field.value(Zg) / lam
    p = _trapezoid_weights(grid) * np.exp(q - q.max())
    p /= p.sum()
    zt = _grid_points(field, phi_s, np.array([theta]))
    return (q_sensitivity(field, zt)[0] - p @ q_sensitivity(field, Zg)) / lam
