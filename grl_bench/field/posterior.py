"""The field's GP posterior variance σ²(z) = k(z,z) − k(z,Z) P k(Z,z) and its cheap bounds (docs/design.md §3).

A mixin of :class:`grl_bench.field.reinforcement_field.ReinforcementField`: the posterior mean,
P = (K + σ_n² I)⁻¹ and α live there; this module only reads them, through the field's
``kernel``, ``memory``, ``size``, ``noise_variance``, ``prior_mean``, ``state_dim``, ``alpha``,
``cross_kernel``, ``precision_matvec``, ``_contract`` and ``_P`` (the stored P, which a field that
keeps no P replaces by overriding :meth:`PosteriorVariance._precision_blocks`).
Users: the exploration bonus of the Langevin policy and the critic (value_gradient_and_std), and
RF-Dyna's trust gate (posterior_variance_below).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grl_bench.field.kernel import Array

VARIANCE_BOUND_PARTICLES = 32
"""|S| of :meth:`PosteriorVariance.posterior_variance_bounds`'s lower bound: the particles nearest a query,
whose block of P enters exactly (32 settles every row of RF-Dyna's plan at PointMass-d8, 8 settles 94 %)."""


class PosteriorVariance:
    """σ², ∇σ and the trust decision σ² < bound for a field that keeps P = (K + σ_n² I)⁻¹ (see the module)."""

    kernel: Any
    memory: Any
    noise_variance: float
    prior_mean: float
    state_dim: int
    _P: Array

    def posterior_variance(self, Z: Array) -> Array:
        """GP posterior variance k(z,z) − k(z,Z) P k(Z,z) (an exploration bonus)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        prior = self.kernel.diag(Z)
        if self.size == 0:
            return prior
        return self._variance_given_kernel_rows(prior, self.cross_kernel(Z))

    def _variance_given_kernel_rows(self, prior: Array, Kx: Array) -> Array:
        """k(z,z) − kᵀPk for kernel rows Kx = k(Z, z_i), floored at 0 (the O(N²) product)."""
        return np.maximum(prior - (Kx * self.precision_matvec(Kx.T).T).sum(1), 0.0)

    def posterior_variance_below(self, Z: Array, bound: float) -> Array:
        """posterior_variance(Z) < ``bound`` for every row of Z (bool (n,)), the O(N²) product P k only
        for the rows that the two bounds of :meth:`posterior_variance_bounds` leave open: a lower bound
        ≥ ``bound`` settles "no", an upper bound < ``bound`` settles "yes". Rows far from every particle
        (RF-Dyna's uniform plan actions at d_a = 8) end at the first, rows next to a particle at the
        second, each in O(N + |S|²).
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return self.kernel.diag(Z) < bound
        prior, Kx, lower, upper = self.posterior_variance_bounds(Z)
        out = upper < bound
        open_rows = np.flatnonzero(~out & (lower < bound))
        if open_rows.size:
            out[open_rows] = self._variance_given_kernel_rows(prior[open_rows], Kx[open_rows]) < bound
        return out

    def posterior_variance_bounds(self, Z: Array) -> tuple[Array, Array, Array, Array]:
        """(k(z,z), k(Z, z_i), lower, upper) with lower ≤ posterior_variance(Z) ≤ upper row by row
        (a non-empty memory), from O(N + |S|²) work per row (P = (K + σ_n² I)⁻¹, k = k(z, Z), σ² = k(z,z) − kᵀPk):

        * **lower**: split k = k_S + k_R, S the ``VARIANCE_BOUND_PARTICLES`` largest |k_i|. P is positive
          definite with P ≼ I/σ_n², so kᵀPk = ‖P^½ k‖² ≤ (√(k_Sᵀ P_SS k_S) + ‖k_R‖/σ_n)², P_SS the S×S
          block of P (S = ∅ where :meth:`_precision_blocks` has no cheap block: ‖k‖²/σ_n² alone);
        * **upper**: conditioning on one particle j alone leaves at least the variance of all of them, so
          σ² ≤ k(z,z) − k_j²/(k(z_j,z_j) + σ_n²) for every j, at the best j.
        """
        prior = self.kernel.diag(Z)
        Kx = self.cross_kernel(Z)
        sq = Kx * Kx
        upper = prior - np.max(sq / (self.kernel.diag(self.memory.Z) + self.noise_variance), axis=1)
        m = min(VARIANCE_BOUND_PARTICLES, self.size)
        S = np.argpartition(-np.abs(Kx), m - 1, axis=1)[:, :m]
        blocks = self._precision_blocks(S)
        if blocks is None:
            quad, rest = np.zeros(len(Z)), sq.sum(1)
        else:
            kS = np.take_along_axis(Kx, S, axis=1)
            quad = np.maximum(np.einsum("bi,bij,bj->b", kS, blocks, kS), 0.0)
            np.put_along_axis(sq, S, 0.0, axis=1)
            rest = sq.sum(1)  # ‖k_R‖², summed over R itself (no cancellation)
        lower = prior - (np.sqrt(quad) + np.sqrt(rest / self.noise_variance)) ** 2
        return prior, Kx, lower, upper

    def _precision_blocks(self, S: Array) -> Array | None:
        """P[S_b, S_b] for each row b of the index array S (B, m): shape (B, m, m), gathered from P
        (None where P is not kept: the bound then uses S = ∅)."""
        return self._P[S[:, :, None], S[:, None, :]]

    def value_gradient_and_std(self, Z: Array) -> tuple[Array, Array, Array, Array]:
        """(Q⁺, ∇_θ Q⁺, σ, ∇_θ σ) at every row of Z, σ² the posterior variance, from one Gram block.

        With k = k(z, Z) and v = P k, σ² = k(z, z) − kᵀ v and, P being symmetric,
        ∂σ²/∂θ = −2 Σ_i v_i ∇_θ k_i — :meth:`_contract` at weights v, as the mean's gradient is
        at weights α; ∇σ = ∇σ²/(2σ) (σ floored at 1e-12).
        Cost O(n N²) for the P k product, against O(n N) for the mean alone.
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        n_q, d_a = Z.shape[0], self.kernel.dim - self.state_dim
        prior = self.kernel.diag(Z)
        if self.size == 0:
            zero = np.zeros((n_q, d_a))
            return np.full(n_q, self.prior_mean), zero, np.sqrt(prior), zero.copy()
        K = self.cross_kernel(Z)
        (s, grad_q), (w, grad_kv) = self._contract(Z, K, [self.alpha[None, :], self.precision_matvec(K.T).T])
        std = np.sqrt(np.maximum(prior - w, 0.0))
        return self.prior_mean + s, grad_q, std, -grad_kv / np.maximum(std, 1e-12)[:, None]
