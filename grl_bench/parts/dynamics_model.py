"""A multi-output particle GP, and the learned transition model built on it (Ch. 7a §7.2, §7.3).

:class:`MultiOutputField` is m GP posterior means that share one particle memory and one
kernel — hence one P = (K + σ_n² I)⁻¹:

    F(z) = m₀ᵀ + k(z, Z) A,        A = P (Y − 1 m₀ᵀ)   (N × m)              (GPML eq. 2.25, per output)

It is built by **composition** on :class:`grl_bench.field.ReinforcementField`, which keeps
the points, the kernel, P (its bordered-inverse inserts, rank-1 downdates, Cholesky
refactors) and the LRU stamps; that inner field carries zero values, and this class keeps
the value matrix Y and the coefficient matrix A. A is maintained incrementally *from the
inner field's P* — no insert/evict maths is repeated, only its effect on A:

* value change Y_J += ΔY:  A += P[:, J] ΔY                                   O(N |J| m)
* insert (z, y) at slot n, read off the new P (p = P[:n, n], p_nn = P[n, n]):
  a_n = P[n, :] (Y − m₀) (the new row, by A = P Y), and A[:n] += p a_nᵀ / p_nn —
  the block-inverse identity P_new[:n, :n] = P_old + p pᵀ / p_nn applied to A.   O(N m)
* removal of j, with p = P_old[:, j] read before the inner downdate:
  A −= p A[j] / p_jj, then the same swap with the last slot.                  O(N m)

A is rebuilt as P (Y − m₀) whenever the inner field refactors (kernel change) and every
``refresh_every`` structural changes, to wash out round-off. Eviction (memory full) is
decided here, before the inner field is asked to insert: ``"lru"`` (least recently
inserted or associated), ``"loo"`` (smallest leave-one-out residual norm ‖A_i‖ / P_ii,
the multi-output form of the scalar field's rule) or ``"redundant"`` (the scalar field's
rule with ‖A_i‖ in place of |α_i|: the smallest projection bound among the particles of
smallest ‖A_i‖, removed by the plain downdate).

:meth:`MultiOutputField.memory_update` is the scalar field's AssociateOrInsert with a
vector target: association a_i = k(z, z_i)/σ_f²; if max a_i ≥ τ, every associated particle
moves toward the target, Y_i += η a_i δ (δ ∈ ℝ^m the vector error at z); otherwise (z, y)
is inserted.

:class:`DynamicsModel` (Ch. 7a §7.2, "use GP to predict s′") maps z = (φ(s), θ) to the outputs
(r, 1[terminated], φ(s′) − φ(s)) — the decision reward, termination and the feature-space
displacement, one output each, all in one MultiOutputField.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from grl_bench.field import ReinforcementField, UpdateReport
from grl_bench.field.kernel import ARDRBFKernel, Array, rbf_weighted_gradient
from grl_bench.field.langevin import ValueAndGrad
from grl_bench.field.maximise import product_kernel_value_and_grad
from grl_bench.field.memory import STRUCTURE_EVICTION_RULES
from grl_bench.field.projection import smallest_bound
from grl_bench.field.reinforcement_field import default_refresh_every

NEVER = 2**62


class MultiOutputField:
    """m GP posterior means over one particle memory (module docstring).

    Args:
        kernel: ARD RBF kernel over z (shared by every output).
        state_dim: length of the state part of z; the action dims are z[state_dim:].
        capacity: N_max.
        n_outputs: m.
        noise_variance: σ_n² (shared).
        prior_mean: m₀, a scalar or one per output.
        eviction: one of ``STRUCTURE_EVICTION_RULES`` (``"lru"``, ``"loo"``, ``"redundant"``).
        refresh_every: rebuild A (and P) from scratch after this many inserts/removals (None:
            :func:`~grl_bench.field.reinforcement_field.default_refresh_every` of the capacity).
    """

    def __init__(self, kernel: ARDRBFKernel, state_dim: int, capacity: int, n_outputs: int,
                 noise_variance: float = 0.5, prior_mean: float | Array = 0.0,
                 eviction: Literal["lru", "loo", "redundant"] = "lru", refresh_every: int | None = None) -> None:
        if n_outputs < 1:
            raise ValueError(f"n_outputs must be >= 1, got {n_outputs}")
        if eviction not in STRUCTURE_EVICTION_RULES:
            raise ValueError(f"eviction={eviction!r} is not one of {STRUCTURE_EVICTION_RULES}")
        refresh_every = default_refresh_every(capacity) if refresh_every is None else refresh_every
        if refresh_every < 1:
            raise ValueError(f"refresh_every must be >= 1, got {refresh_every}")
        self.structure = self._make_structure(kernel, state_dim, capacity, noise_variance)
        self.n_outputs = int(n_outputs)
        self.prior_mean = np.broadcast_to(np.asarray(prior_mean, dtype=np.float64), (n_outputs,)).copy()
        self.eviction = eviction
        self.refresh_every = int(refresh_every)
        self._Y = np.zeros((capacity, n_outputs))
        self._A = np.zeros((capacity, n_outputs))
        self._changes_since_refresh = 0

    def _make_structure(self, kernel: ARDRBFKernel, state_dim: int, capacity: int,
                        noise_variance: float) -> ReinforcementField:
        """The inner field of zero values that keeps the points, the kernel and P. Its own refresh
        schedule is off: this class schedules refactors."""
        return ReinforcementField(kernel, state_dim, capacity, noise_variance, 0.0, "lru", refresh_every=NEVER)

    # ------------------------------------------------------------------ queries
    @property
    def kernel(self) -> ARDRBFKernel:
        """The shared kernel."""
        return self.structure.kernel

    @property
    def size(self) -> int:
        """Number of particles N."""
        return self.structure.size

    @property
    def capacity(self) -> int:
        """N_max."""
        return self.structure.memory.capacity

    @property
    def noise_variance(self) -> float:
        """σ_n²."""
        return self.structure.noise_variance

    @property
    def points(self) -> Array:
        """Particle inputs Z, shape (N, d) (a view)."""
        return self.structure.memory.Z

    @property
    def values(self) -> Array:
        """Particle outputs Y, shape (N, m) (a view)."""
        return self._Y[: self.size]

    @property
    def coefficients(self) -> Array:
        """A = P (Y − m₀), shape (N, m) (a view)."""
        return self._A[: self.size]

    @property
    def precision(self) -> Array:
        """P = (K + σ_n² I)⁻¹, shape (N, N) (a view of the inner field's)."""
        return self.structure.precision

    def predict(self, Z: Array) -> Array:
        """F(z) for every row of Z, shape (n, m)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return np.broadcast_to(self.prior_mean, (Z.shape[0], self.n_outputs)).copy()
        return self.prior_mean + self.structure.cross_kernel(Z) @ self.coefficients

    def weighted_value_and_action_gradient(self, Z: Array, w: Array) -> tuple[Array, Array]:
        """(F(z) w, ∇_θ F(z) w) for every row of Z: a scalar field with α replaced by A w.

        Shapes (n,) and (n, d_a); the gradient is the kernel's weighted input gradient, from the
        same Gram block as the value.
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        w = np.asarray(w, dtype=np.float64)
        d_a = self.kernel.dim - self.structure.state_dim
        base = float(self.prior_mean @ w)
        if self.size == 0:
            return np.full(Z.shape[0], base), np.zeros((Z.shape[0], d_a))
        a = self.structure.action_dims
        W = self.structure.cross_kernel(Z)
        W *= (self.coefficients @ w)[None, :]
        s, grad = rbf_weighted_gradient(W, Z[:, a], self.points[:, a], np.exp(-2.0 * self.kernel.log_lengthscales[a]))
        return base + s, grad

    def weighted_value_and_grad_at(self, phi_states: Array, w: Array, dtype: type = np.float64) -> ValueAndGrad:
        """θ (B·C, d_a) → (F(z) w, ∇_θ F(z) w) for chains at the fixed states ``phi_states`` (B, d_s),
        rows grouped by state: the state factor of the kernel formed once
        (grl_bench.field.maximise.product_kernel_value_and_grad, ``dtype`` float32 in single
        precision). The field must not change meanwhile."""
        w = np.asarray(w, dtype=np.float64)
        phi = np.atleast_2d(np.asarray(phi_states, dtype=np.float64))
        if self.size == 0:
            def f(theta: Array) -> tuple[Array, Array]:
                Z = np.hstack([np.repeat(phi, theta.shape[0] // phi.shape[0], axis=0), theta])
                return self.weighted_value_and_action_gradient(Z, w)

            return f
        st = self.structure
        return product_kernel_value_and_grad(self.kernel, self.points, self.coefficients @ w, st.state_dim,
                                             float(self.prior_mean @ w), phi, st._scaled[: self.size], dtype)

    def posterior_variance(self, Z: Array) -> Array:
        """The GP posterior variance (shared by every output), shape (n,)."""
        return self.structure.posterior_variance(Z)

    def association(self, z: Array) -> Array:
        """a_i = k(z, z_i)/σ_f² for every particle, shape (N,)."""
        return self.structure.association(z)

    # ------------------------------------------------------------------ changes
    def add_to_values(self, idx: Array, dY: Array) -> None:
        """Y_J += ΔY (rows of ΔY per index, repeated indices accumulate); A += P[:, J] ΔY."""
        idx, dY = self._checked_change(idx, dY)
        np.add.at(self._Y, idx, dY)
        self._A[: self.size] += self.structure.precision_columns(idx) @ dY
        self.structure.memory.touch(idx)

    def _checked_change(self, idx: Array, dY: Array) -> tuple[Array, Array]:
        """(indices, ΔY rows) of a value change, or a clear error for a non-finite ΔY or a bad index."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        dY = np.broadcast_to(np.asarray(dY, dtype=np.float64), (idx.shape[0], self.n_outputs))
        if not np.all(np.isfinite(dY)):
            raise ValueError(f"value change must be finite, got {dY}")
        n = self.size
        if np.any((idx < 0) | (idx >= n)):
            raise IndexError(f"particle indices {idx} out of range [0, {n})")
        return idx, dY

    def _checked_output(self, y: Array) -> Array:
        """A particle's output as m finite values, or a clear error."""
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        if y.shape[0] != self.n_outputs or not np.all(np.isfinite(y)):
            raise ValueError(f"particle output must be {self.n_outputs} finite values, got {y}")
        return y

    def insert(self, z: Array, y: Array) -> int:
        """Add the particle (z, y ∈ ℝ^m); evict first when full. Returns its index."""
        y = self._checked_output(y)
        if self.size == self.capacity:
            self.remove(self.eviction_index())
        n = self.size
        j = self.structure.insert(z, 0.0)
        if j != n:
            raise RuntimeError(f"inner field put the particle at {j}, expected {n}")
        self._Y[n] = y
        # The identities below hold for any exact inverse, so also when the inner field refactored.
        p_n = self.structure.precision_columns([n])[:, 0]
        a_n = p_n @ (self._Y[: n + 1] - self.prior_mean)
        self._A[:n] += np.outer(p_n[:n], a_n) / p_n[n]
        self._A[n] = a_n
        self._count_change()
        return n

    def remove(self, j: int) -> None:
        """Drop particle j (A downdated with the column of P the inner field downdates with)."""
        n = self.size
        if not 0 <= j < n:
            raise IndexError(f"particle index {j} out of range [0, {n})")
        p = self.structure.precision_columns([j])[:, 0]
        self._A[:n] -= np.outer(p, self._A[j]) / p[j]
        self.structure.remove(j)
        last = n - 1
        if j != last:
            self._Y[[j, last]] = self._Y[[last, j]]
            self._A[[j, last]] = self._A[[last, j]]
        self._count_change()

    def eviction_index(self) -> int:
        """The particle the eviction rule drops next."""
        n = self.size
        if self.eviction == "lru":
            return int(np.argmin(self.structure.memory.last_used[:n]))
        size = np.linalg.norm(self._A[:n], axis=1)
        if self.eviction == "loo":
            return int(np.argmin(size / self.structure.precision_diagonal()))
        return smallest_bound(self.structure, size)  # 'redundant': the scalar field's rule, ‖A_j‖ for |α_j|

    def memory_update(self, z: Array, target: Array, tau: float, eta: float,
                      delta: Array | None = None, association: Array | None = None) -> UpdateReport:
        """AssociateOrInsert with a vector target (module docstring); δ defaults to target − F(z).

        ``association``: :meth:`association` at z if the caller has it (it saves one kernel row).
        """
        target = np.asarray(target, dtype=np.float64).reshape(-1)
        a = self.association(z) if association is None else association
        assoc = np.flatnonzero(a >= tau)
        if assoc.size:
            if delta is None:
                delta = target - self.predict(z)[0]
            self.add_to_values(assoc, eta * a[assoc, None] * np.asarray(delta)[None, :])
            return UpdateReport("associate", assoc)
        return UpdateReport("insert", np.array([self.insert(z, target)]))

    def settle(self) -> None:
        """Nothing to do: A is exact after every change (the iterative variant solves here)."""

    def set_kernel(self, kernel: ARDRBFKernel) -> None:
        """Replace the hyperparameters and refactor once."""
        self.structure.set_kernel(kernel)
        self._rebuild_coefficients()

    def refactor(self) -> None:
        """Rebuild P (Cholesky) and A = P (Y − m₀) from scratch. O(N³)."""
        self.structure.refactor()
        self._rebuild_coefficients()

    def _rebuild_coefficients(self) -> None:
        n = self.size
        self._A[:n] = self.structure.precision_matvec(self._Y[:n] - self.prior_mean)
        self._changes_since_refresh = 0

    def _count_change(self) -> None:
        self._changes_since_refresh += 1
        if self._changes_since_refresh >= self.refresh_every:
            self.refactor()

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, object]:
        """Everything needed to rebuild the field bit-for-bit."""
        n = self.size
        return {"structure": self.structure.state_dict(), "Y": self._Y[:n].copy(), "A": self._A[:n].copy(),
                "prior_mean": self.prior_mean.copy(), "changes_since_refresh": self._changes_since_refresh}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.structure.load_state_dict(state["structure"])  # type: ignore[arg-type]
        Y = np.asarray(state["Y"])
        n = Y.shape[0]
        self._Y[:n] = Y
        self._A[:n] = np.asarray(state["A"])
        self.prior_mean = np.asarray(state["prior_mean"], dtype=np.float64).copy()
        self._changes_since_refresh = int(state["changes_since_refresh"])  # type: ignore[call-overload]


class DynamicsModel:
    """A particle-GP model (φ(s), θ) → (r, 1[terminated], φ(s′) − φ(s)) of one decision (Ch. 7a §7.2).

    Learned online from real transitions with :meth:`MultiOutputField.memory_update` (τ, η);
    predictions are the GP means, with the shared posterior variance as a trust measure.

    Args:
        kernel: kernel over z = (φ(s), θ), dim state_dim + action_dim.
        state_dim: d_s, the length of φ(s).
        capacity: particles kept.
        noise_variance: σ_n² of the model GP (in the outputs' units: reward and feature units).
        tau: association threshold of the model's MemoryUpdate.
        eta: step of associated particles toward an observed outcome.
        eviction: one of ``STRUCTURE_EVICTION_RULES`` (``"lru"``, ``"loo"``, ``"redundant"``).
    """

    def __init__(self, kernel: ARDRBFKernel, state_dim: int, capacity: int, noise_variance: float,
                 tau: float, eta: float, eviction: Literal["lru", "loo", "redundant"] = "lru") -> None:
        if not 0.0 < tau <= 1.0 or not 0.0 < eta <= 1.0:
            raise ValueError(f"need tau, eta in (0, 1], got tau={tau}, eta={eta}")
        self.state_dim = int(state_dim)
        self.tau, self.eta = float(tau), float(eta)
        self.gp = MultiOutputField(kernel, state_dim, capacity, 2 + state_dim, noise_variance, 0.0, eviction)

    @property
    def size(self) -> int:
        """Particles in the model."""
        return self.gp.size

    def observe(self, phi_s: Array, theta: Array, r: float, phi_s2: Array, terminated: bool) -> str:
        """Learn one real transition; returns what MemoryUpdate did (``insert``/``associate``)."""
        z = np.concatenate([phi_s, theta])
        y = np.concatenate([[r, float(terminated)], np.asarray(phi_s2) - np.asarray(phi_s)])
        return self.gp.memory_update(z, y, self.tau, self.eta).kind

    def predict(self, phi_s: Array, theta: Array) -> tuple[Array, Array, Array, Array]:
        """For rows of φ(s) (B, d_s) and θ (B, d_a): (r̂ (B,), P̂(terminated) (B,), φ̂(s′) (B, d_s),
        posterior variance / σ_f² (B,) ∈ [0, 1], 1 meaning no data nearby)."""
        Z = np.hstack([np.atleast_2d(phi_s), np.atleast_2d(theta)])
        var = self.gp.posterior_variance(Z) / self.gp.kernel.signal_variance
        return (*self.mean(phi_s, theta), var)

    def mean(self, phi_s: Array, theta: Array) -> tuple[Array, Array, Array]:
        """The means of :meth:`predict` alone: (r̂, P̂(terminated), φ̂(s′)), O(N) per row."""
        phi_s = np.atleast_2d(phi_s)
        F = self.gp.predict(np.hstack([phi_s, np.atleast_2d(theta)]))
        return F[:, 0], F[:, 1], phi_s + F[:, 2:]

    def trusted(self, phi_s: Array, theta: Array, max_variance: float) -> Array:
        """Rows where :meth:`predict`'s variance / σ_f² is below ``max_variance`` (bool (B,)), mostly
        without its O(N²) product (grl_bench.field.ReinforcementField.posterior_variance_below)."""
        Z = np.hstack([np.atleast_2d(phi_s), np.atleast_2d(theta)])
        return self.gp.structure.posterior_variance_below(Z, max_variance * self.gp.kernel.signal_variance)

    def stored_states(self) -> Array:
        """φ(s) of the model's particles (real states), shape (N, d_s) (a view)."""
        return self.gp.points[:, : self.state_dim]

    def state_dict(self) -> dict[str, object]:
        """The model GP."""
        return self.gp.state_dict()

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.gp.load_state_dict(state)
