"""The reinforcement field on the additive-action kernel, :class:`AdditiveActionField` (issue 12;
docs/design.md §3, eq. F2b).

Why: under the product RBF two random actions of [−1, 1]^d_a have a kernel value that decays as
e^(−c·d_a), so at large d_a a particle informs no other action; the additive kernel
(:class:`grl_bench.field.kernel.AdditiveActionKernel`) keeps it near 1/2 at any d_a.
"""

from __future__ import annotations

import numpy as np

from grl_bench.field.kernel import AdditiveActionKernel, Array
from grl_bench.field.reinforcement_field import StateBlockField

_BLOCK = 1 << 20
"""Numbers in one (rows, particles, action dims) block of the additive field's queries."""


class AdditiveActionField(StateBlockField):
    """The reinforcement field on :class:`grl_bench.field.kernel.AdditiveActionKernel` (issue 12).

    Everything but the kernel's two evaluations is the base class's: P, α, inserts, evictions,
    MemoryUpdate and the posterior variance. :meth:`cross_kernel` is the additive kernel, and
    :meth:`_contract` its action gradient, per action dim j:

        ∂k(z, z_i)/∂θ_j = −(σ_f²/d_a) k_s(s, s_i) E_j(θ_j, θ_{i,j}) (θ_j − θ_{i,j})/ℓ_j²,

    from one (n, N, d_a) block (queries are cut into row blocks to bound it). ARD is not offered
    for this kernel (the critic refuses ``ard_every`` with it).
    """

    kernel: AdditiveActionKernel  # type: ignore[assignment]

    def cross_kernel(self, Z: Array) -> Array:
        """k(Z, z_i) against every particle, shape (n, N)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        K = np.empty((Z.shape[0], self.size))
        for rows in self._row_blocks(Z.shape[0]):
            k_s, E, _ = self._factors(Z[rows])
            K[rows] = k_s * E.sum(0)
        return K

    def value_and_action_gradient(self, Z: Array) -> tuple[Array, Array]:
        """(Q⁺(Z), ∇_θ Q⁺(Z)) in one pass over the factors (the Langevin chains' hot path)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return np.full(Z.shape[0], self.prior_mean), np.zeros((Z.shape[0], self.kernel.dim - self.state_dim))
        q, grad = np.empty(Z.shape[0]), np.empty((Z.shape[0], self.kernel.dim - self.state_dim))
        for rows in self._row_blocks(Z.shape[0]):
            k_s, E, Theta_t = self._factors(Z[rows])
            q[rows], grad[rows] = self._block_moments(Z[rows], k_s, E, Theta_t, self.alpha[None, :])
        return self.prior_mean + q, grad

    def _contract(self, Z: Array, K: Array, weights: list[Array]) -> list[tuple[Array, Array]]:
        """As :meth:`ReinforcementField._contract`, with the additive kernel's gradient (:meth:`_block_moments`)."""
        n, d_a = Z.shape[0], self.kernel.dim - self.state_dim
        out = [(np.empty(n), np.empty((n, d_a))) for _ in weights]
        for rows in self._row_blocks(n):
            factors = self._factors(Z[rows])
            for (s, grad), V in zip(out, weights, strict=True):
                s[rows], grad[rows] = self._block_moments(Z[rows], *factors, V if V.shape[0] == 1 else V[rows])
        return out

    def _block_moments(self, Z: Array, k_s: Array, E: Array, Theta_t: Array, V: Array) -> tuple[Array, Array]:
        """(Σ_i K_i V_i, Σ_i V_i ∇_θ k_i) on one row block. With W = V∘k_s (σ_f²/d_a folded in),
        K_i = Σ_j W_i E_ji / V_i and Σ_i V_i ∂k_i/∂θ_j = −[θ_j Σ_i W_i E_ji − Σ_i W_i E_ji Θ_ij]/ℓ_j²."""
        EW = E * (k_s * V)[None]
        m0 = EW.sum(-1)  # Σ_i W_i E_ji, (d_a, b)
        m1 = np.matmul(EW, Theta_t[:, :, None])[..., 0]  # Σ_i W_i E_ji Θ_ij
        return m0.sum(0), -(Z[:, self.action_dims] * m0.T - m1.T) * self._inv_l2_action

    def _factors(self, Z: Array) -> tuple[Array, Array, Array]:
        """(σ_f²/d_a · k_s (b, N), E (d_a, b, N), Θᵀ (d_a, N)) against the particles, with
        E_ji = exp(−½ (θ_j − Θ_ij)²/ℓ_j²); action dims lead, so every inner loop runs over N."""
        kern = self.kernel
        sd, Zm, n = self.state_dim, self.memory.Z, self.size
        k_s = self._particle_rbf(Z[:, :sd] * self._inv_ls[:sd]) if sd else np.ones((Z.shape[0], n))
        k_s *= kern.signal_variance / (kern.dim - sd)
        Theta_t = np.ascontiguousarray(Zm[:, sd:].T)
        E = Z[:, sd:].T[:, :, None] - Theta_t[:, None, :]  # one block, then in place
        E *= E
        E *= (-0.5 * self._inv_l2_action)[:, None, None]
        np.exp(E, out=E)
        return k_s, E, Theta_t

    def _row_blocks(self, n: int) -> list[slice]:
        """Row blocks of a query batch, so that one (b, N, d_a) block stays ≤ ``_BLOCK`` numbers."""
        b = max(1, _BLOCK // max(1, self.size * (self.kernel.dim - self.state_dim)))
        return [slice(i, i + b) for i in range(0, n, b)]

    def _kernel_from_state(self, log_lengthscales: Array, log_signal_variance: float) -> AdditiveActionKernel:  # type: ignore[override]
        return AdditiveActionKernel(log_lengthscales, log_signal_variance, self.state_dim)
