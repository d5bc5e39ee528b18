"""The reinforcement field on the state-baseline kernel, :class:`StateBaselineField` (issue 22;
docs/design.md §3.1, eq. F12).

Why: under the product kernel a state's value level must be built from bumps around the stored
actions, so ∇_θQ⁺ points to where particles are dense; the state-only term of
:class:`grl_bench.field.kernel.StateBaselineKernel` carries the level flat in θ.
"""

from __future__ import annotations

import numpy as np

from grl_bench.field.kernel import Array, StateBaselineKernel
from grl_bench.field.reinforcement_field import StateBlockField


class StateBaselineField(StateBlockField):
    """The reinforcement field on :class:`grl_bench.field.kernel.StateBaselineKernel` (issue 22).

    Everything but the kernel's evaluations is the base class's. With E_s, E_a the state and
    action RBFs against the particles and c the baseline weight,

        k(z, z_i) = σ_f² E_s (c + E_a)/(1 + c),   ∇_θ k(z, z_i) = −σ_f² E_s E_a (θ − θ_i)/((1 + c) ℓ²),

    so the action gradient is the base class's contraction with the product part only.
    """

    kernel: StateBaselineKernel  # type: ignore[assignment]

    def _factors(self, Z: Array) -> tuple[Array, Array]:
        """(E_s, E_a) against every particle, each (n, N), from the cached scaled particles."""
        sd, n = self.state_dim, self.size
        A = Z * self._inv_ls
        E_s = self._particle_rbf(A[:, :sd]) if sd else np.ones((Z.shape[0], n))
        return E_s, self._particle_rbf(A[:, sd:], self.action_dims)

    def cross_kernel(self, Z: Array) -> Array:
        """k(Z, z_i) against every particle, shape (n, N)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if Z.shape[1] != self.kernel.dim:
            raise ValueError(f"points must have dim {self.kernel.dim}, got shape {Z.shape}")
        E_s, E_a = self._factors(Z)
        c = self.kernel.baseline
        E_a += c
        E_a *= E_s
        E_a *= self._sf2 / (1.0 + c)
        return E_a

    def value_and_action_gradient(self, Z: Array) -> tuple[Array, Array]:
        """(Q⁺(Z), ∇_θ Q⁺(Z)) from one pair of factors."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return np.full(Z.shape[0], self.prior_mean), np.zeros((Z.shape[0], self.kernel.dim - self.state_dim))
        ((s, grad),) = self._contract(Z, None, [self.alpha[None, :]])  # type: ignore[arg-type]
        return self.prior_mean + s, grad

    def _contract(self, Z: Array, K: Array | None, weights: list[Array]) -> list[tuple[Array, Array]]:
        """As :meth:`ReinforcementField._contract`: the sums over K, the gradient over the product part."""
        E_s, E_a = self._factors(Z)
        c, scale = self.kernel.baseline, self._sf2 / (1.0 + self.kernel.baseline)
        Kp = E_s * E_a
        Kp *= scale  # the product part σ_f² E_s E_a/(1 + c)
        K = Kp + (scale * c) * E_s
        a = self.action_dims
        out = []
        for V in weights:
            W = Kp * V
            w = W.sum(1)
            out.append(((K * V).sum(1), -(w[:, None] * Z[:, a] - W @ self.memory.Z[:, a]) * self._inv_l2_action))
        return out

    def _kernel_from_state(self, log_lengthscales: Array, log_signal_variance: float) -> StateBaselineKernel:  # type: ignore[override]
        return StateBaselineKernel(log_lengthscales, log_signal_variance, self.state_dim, self.kernel.baseline)
