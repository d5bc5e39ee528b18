"""The reinforcement field Q⁺ over a particle memory Ω (docs/design.md §3; Ch. 7a §2.3–2.4).

Augmented point z = (φ(s), θ): φ(s) is the task-supplied observation scaling, θ the
action parameter in the action box. The field is the GPR posterior mean over the
particles (z_i, q_i):

    Q⁺(z) = m₀ + k(z, Z) α,        α = (K + σ_n² I)⁻¹ (q − m₀ 1)       (GPML eq. 2.25)

We keep P = (K + σ_n² I)⁻¹ and α up to date incrementally:

* changing values q_J by Δq moves α by P[:, J] Δq — O(N |J|);
* inserting a particle is a bordered (block) inverse — O(N²);
* removing one is the matching rank-1 downdate — O(N²).

P is rebuilt from a Cholesky factorisation only when the kernel changes (ARD) and
every ``refresh_every`` structural changes, to wash out round-off — never per step.

The particles and the eviction rules are :mod:`grl_bench.field.memory`; the rule that reinforces
the field with a new particle (MemoryUpdate) is :mod:`grl_bench.field.memory_update`; the fields on
the other kernels are :mod:`grl_bench.field.additive_field` and :mod:`grl_bench.field.state_baseline_field`;
the projection of a particle onto its neighbours (eviction 'project', 'redundant') is
:mod:`grl_bench.field.projection`; the posterior variance and its bounds are
:mod:`grl_bench.field.posterior`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import blas, lapack

from grl_bench.field.kernel import ARDRBFKernel, Array, rbf_weighted_gradient, scaled_rbf
from grl_bench.field.memory import EVICTION_RULES, EvictionName, ParticleMemory
from grl_bench.field.posterior import PosteriorVariance
from grl_bench.field.projection import neighbour_projections, smallest_bound


def default_refresh_every(capacity: int) -> int:
    """Structural changes between two refactorisations of an exact field: max(1000, N_max).

    A refactorisation costs O(N³) and one insert's rank update O(N²), so refreshing every N_max
    changes keeps the refresh at O(N²) amortised per change, the order of the insert itself, at
    every capacity (every 1000 changes at N = 3000 made it ~3× an insert's own cost). Only round-off
    of the rank updates accumulates in between; the field tests run their updates with no refresh
    at all and still match a fresh inverse."""
    return max(1000, int(capacity))


class ReinforcementField(PosteriorVariance):
    """GPR posterior mean over a :class:`ParticleMemory`, with incrementally maintained α.

    Storage: P lives in one Fortran-ordered ``capacity × capacity`` buffer, so a column of P
    is contiguous and every BLAS update works on it in place. Slots ``[size, capacity)`` are
    *empty slots* whose row and column of P are those of the identity (P stays block
    diagonal); they carry α = 0, so they never touch a value.

    Args:
        kernel: the ARD RBF kernel over augmented points z = (φ(s), θ).
        state_dim: length of φ(s); the action dims are z[state_dim:].
        capacity: N_max, the memory's fixed capacity.
        noise_variance: σ_n², in value units (≈0.5 for a [0,1] reward keeps bootstrapping stable).
        prior_mean: m₀ (0 by default: an optimistic m₀ stops exploitation in continuous actions).
        eviction: ``"lru"``, ``"loo"`` or ``"project"`` (:mod:`grl_bench.field.memory`).
        refresh_every: rebuild P from a Cholesky factor after this many inserts/removals (None:
            :func:`default_refresh_every` of the capacity).
    """

    def __init__(
        self,
        kernel: ARDRBFKernel,
        state_dim: int,
        capacity: int = 1000,
        noise_variance: float = 0.5,
        prior_mean: float = 0.0,
        eviction: EvictionName = "lru",
        refresh_every: int | None = None,
    ) -> None:
        if eviction not in EVICTION_RULES:
            raise ValueError(f"eviction={eviction!r} is not one of {EVICTION_RULES}")
        if noise_variance <= 0:
            raise ValueError(f"noise_variance must be > 0, got {noise_variance}")
        if not 0 <= state_dim < kernel.dim:
            raise ValueError(f"state_dim={state_dim} must be in [0, kernel.dim={kernel.dim})")
        self.state_dim = int(state_dim)
        self.noise_variance = float(noise_variance)
        self.prior_mean = float(prior_mean)
        self.eviction: EvictionName = eviction
        self.refresh_every = default_refresh_every(capacity) if refresh_every is None else int(refresh_every)
        self.memory = ParticleMemory(capacity, kernel.dim)
        self._alpha = np.zeros(capacity)
        self._init_solver(capacity)
        self._scaled = np.zeros((capacity, kernel.dim))  # z_i / ℓ, cached for the queries
        self._sqnorm = np.zeros(capacity)  # ‖z_i / ℓ‖² over the dims of _rbf_dims
        self._changes_since_refresh = 0
        self._set_kernel_cache(kernel)

    def _init_solver(self, capacity: int) -> None:
        """Allocate what keeps α solved: here the precision matrix P (empty slots are identity,
        class docstring); :class:`~grl_bench.field.iterative_field.IterativeField` keeps a residual."""
        self._P = np.asfortranarray(np.eye(capacity))

    # ------------------------------------------------------------------ queries
    @property
    def size(self) -> int:
        """Number of particles N."""
        return self.memory.size

    @property
    def action_dims(self) -> slice:
        """The θ part of z."""
        return slice(self.state_dim, self.kernel.dim)

    @property
    def alpha(self) -> Array:
        """α = (K + σ_n² I)⁻¹ (q − m₀), shape (N,) (a view)."""
        return self._alpha[: self.size]

    @property
    def precision(self) -> Array:
        """P = (K + σ_n² I)⁻¹, shape (N, N) (a copy, O(N²); the updates read
        :meth:`precision_columns` and :meth:`precision_matvec` instead)."""
        n = self.size
        return self._P[:n, :n].copy()

    def precision_columns(self, idx: Array) -> Array:
        """P[:, J] for the indices J, shape (N, |J|) (contiguous columns). O(N |J|)."""
        return self._P[: self.size, np.asarray(idx, dtype=np.int64).reshape(-1)]

    def precision_matvec(self, x: Array) -> Array:
        """P x for x of shape (N,) or (N, m) (BLAS symv/symm). O(N² m)."""
        n, cap = self.size, self.memory.capacity
        x = np.asarray(x, dtype=np.float64)
        pad = np.zeros((cap,) + x.shape[1:])
        pad[:n] = x
        if x.ndim == 1:
            return blas.dsymv(1.0, self._P, pad, lower=0)[:n]
        return blas.dsymm(1.0, self._P, pad, side=0, lower=0)[:n]

    def precision_diagonal(self) -> Array:
        """diag P, shape (N,) (a copy)."""
        return np.diag(self._P)[: self.size].copy()

    def cross_kernel(self, Z: Array) -> Array:
        """k(Z, z_i) against every particle, shape (n, N), from the cached scaled particles."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if Z.shape[1] != self.kernel.dim:
            raise ValueError(f"points must have dim {self.kernel.dim}, got shape {Z.shape}")
        K = self._particle_rbf(Z * self._inv_ls)
        K *= self._sf2
        return K

    def _particle_rbf(self, A: Array, dims: slice | None = None) -> Array:
        """exp(−½ ‖a − z_i/ℓ‖²) over :attr:`_rbf_dims` for scaled query rows A, against every
        particle, shape (n, N): from the cached z_i/ℓ and ‖z_i/ℓ‖², in place in one buffer. With
        ``dims``, over those dims of z instead (their ‖z_i/ℓ‖² formed here, not cached)."""
        n = self.size
        P = self._scaled[:n, self._rbf_dims if dims is None else dims]
        return scaled_rbf(A, (A * A).sum(1), P, self._sqnorm[:n] if dims is None else (P * P).sum(1))

    def value(self, Z: Array) -> Array:
        """Q⁺(z) for every row of Z, shape (n,)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return np.full(Z.shape[0], self.prior_mean)
        return self.prior_mean + self.cross_kernel(Z) @ self.alpha

    def action_gradient(self, Z: Array) -> Array:
        """∇_θ Q⁺(z) = Σ_i α_i ∇_θ k(z, z_i) for every row of Z, shape (n, d_a)."""
        return self.value_and_action_gradient(Z)[1]

    def value_and_action_gradient(self, Z: Array) -> tuple[Array, Array]:
        """(Q⁺(Z), ∇_θ Q⁺(Z)) sharing one Gram block: ∇_θ Q⁺ = Σ_i α_i ∇_θ k(z, z_i) (:meth:`_contract`)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        d_a = self.kernel.dim - self.state_dim
        if self.size == 0:
            return np.full(Z.shape[0], self.prior_mean), np.zeros((Z.shape[0], d_a))
        ((s, grad),) = self._contract(Z, self.cross_kernel(Z), [self.alpha[None, :]])
        return self.prior_mean + s, grad

    def _contract(self, Z: Array, K: Array, weights: list[Array]) -> list[tuple[Array, Array]]:
        """For each weight array V (broadcastable to (n, N)): (Σ_i K_ni V_ni, Σ_i V_ni ∇_θ k(z_n, z_i)),
        K = :meth:`cross_kernel` (Z) and θ_n the action part of Z's rows.

        For the product RBF, ∂k_i/∂θ_d = −k_i (θ_d − θ_{i,d})/ℓ_d², so with W = K∘V the sum is
        −[(W 1)·θ − W Θ]/ℓ²: two matrix products, no (n, N, d_a) tensor. The mean's gradient is
        this at V = α, the posterior variance's is −2 times it at V = P k.
        """
        a = self.action_dims
        return [rbf_weighted_gradient(K * V, Z[:, a], self.memory.Z[:, a], self._inv_l2_action) for V in weights]

    def association(self, z: Array) -> Array:
        """a_i = k(z, z_i)/σ_f² ∈ (0, 1] for every particle, shape (N,)."""
        if self.size == 0:
            return np.zeros(0)
        return self.cross_kernel(z)[0] / self._sf2

    # ------------------------------------------------------------------ changes
    def settle(self) -> None:
        """Finish the solver work that changes left pending. The exact field has none: every change
        leaves α solved. (:class:`~grl_bench.field.iterative_field.IterativeField` runs its
        Gauss–Southwell steps here; a learner calls this once per decision, after its changes.)"""

    def _checked_change(self, idx: Array, dq: Array) -> tuple[Array, Array]:
        """(J, Δq) of a value change as arrays, Δq broadcast to J; a clear error for a non-finite
        Δq or an index outside [0, N)."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        dq = np.asarray(dq, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(dq)):
            raise ValueError(f"value change must be finite, got {dq}")
        n = self.size
        if np.any((idx < 0) | (idx >= n)):
            raise IndexError(f"particle indices {idx} out of range [0, {n})")
        return idx, np.broadcast_to(dq, idx.shape)

    def _checked_particle(self, z: Array, q: float) -> Array:
        """z as a flat float array; a clear error unless it is a finite point of the kernel's dim
        with a finite value."""
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        if z.shape[0] != self.kernel.dim or not np.all(np.isfinite(z)) or not np.isfinite(q):
            raise ValueError(f"particle must be a finite point of dim {self.kernel.dim} and value, got {z}, {q}")
        return z

    def add_to_values(self, idx: Array, dq: Array) -> None:
        """q_J += Δq; α += P[:, J] Δq. O(N |J|), no refactorisation."""
        idx, dq = self._checked_change(idx, dq)
        n = self.size
        np.add.at(self.memory.values, idx, dq)  # repeated indices accumulate, as in P[:, J] Δq
        if idx.size <= 32:
            self._alpha[:n] += self.precision_columns(idx) @ dq
        else:  # many columns: one symv on a sparse vector is cheaper than gathering them
            e = np.zeros(n)
            np.add.at(e, idx, dq)
            self._alpha[:n] += self.precision_matvec(e)
        self.memory.touch(idx)

    def add_to_weights(self, idx: Array, dalpha: Array) -> None:
        """α_J += Δα, and the values that make that the GP solve: q += (K + σ_n² I)[:, J] Δα.

        The field moves by Σ_J Δα_j k(·, z_j), exactly. Neither P (it depends on the points only)
        nor the iterative field's residual (both sides of (K + σ_n² I) α = q − m₀ move alike)
        changes, so the cost is one kernel block, O(N |J| d), for either solver: the step of a
        learner whose parameters are the field's weights (field_policy_gradient)."""
        idx, dalpha = self._checked_change(idx, dalpha)
        e = np.zeros(self.size)
        np.add.at(e, idx, dalpha)
        J = np.flatnonzero(e)
        if J.size == 0:
            return
        n = self.size
        self._alpha[J] += e[J]
        if 4 * J.size > n:  # most particles move: K e by row blocks (cache-sized) beats the |J| × N block
            self.memory.values[:n] += self.kernel_matvec(e)
        else:
            self.memory.values[:n] += self.cross_kernel(self.memory.points[J]).T @ e[J]
        self.memory.values[J] += self.noise_variance * e[J]
        self.memory.touch(J)

    def kernel_matvec(self, x: Array, rows: int = 128) -> Array:
        """K x for x of shape (N,) or (N, m), K = k(Z, Z) formed in blocks of ``rows`` rows, O(N² d)
        and O(rows · N) memory: a block stays in cache (about twice as fast at N = 3000 as forming K
        whole). The product RBF of this class forms only the blocks on and above the diagonal and
        uses each twice (K is symmetric): half the kernel evaluations. A subclass with its own
        kernel (cross_kernel overridden) forms every row block."""
        x = np.asarray(x, dtype=np.float64)
        n = self.size
        if type(self).cross_kernel is not ReinforcementField.cross_kernel:
            out = np.empty_like(x)
            for a in range(0, n, rows):
                out[a: a + rows] = self.cross_kernel(self.memory.Z[a: a + rows]) @ x
            return out
        out = np.zeros_like(x)
        S, sq = self._scaled[:n, self._rbf_dims], self._sqnorm[:n]
        for a in range(0, n, rows):
            b = min(a + rows, n)
            K = scaled_rbf(S[a:b], sq[a:b], S[a:], sq[a:])  # rows a..b against columns a..n
            K *= self._sf2
            out[a:b] += K @ x[a:]
            out[b:] += K[:, b - a:].T @ x[a:b]  # the block below the diagonal, by symmetry
        return out

    def set_value(self, j: int, q: float) -> None:
        """q_j ← q (one column of P moves α). O(N)."""
        self.add_to_values(np.array([j]), np.array([q - self.memory.values[j]]))

    def insert(self, z: Array, q: float) -> int:
        """Add the particle (z, q); when full, the evicted particle's slot takes it. Returns its index.

        O(N²): one symv and one in-place rank-2 (when full) or rank-1 update of P.
        """
        z = self._checked_particle(z, q)
        mem = self.memory
        if mem.size == mem.capacity and self.eviction == "project":
            self.project_out(self._projection_candidate())  # frees a slot; the insert below fills it
        elif mem.size == mem.capacity and self.eviction == "redundant":
            self.remove(self._projection_candidate())
        if mem.size == mem.capacity:
            j = self._eviction_index()
            changes = 2  # an eviction and an insert (counted once the slot is full again)
        else:
            j = mem.size
            mem.size += 1
            changes = 1
        self._fill_slot(j, z, q, evict=changes == 2)  # an evicted slot keeps its place: nothing moves
        mem.touch(j)
        for _ in range(changes):
            self._count_change()
        return j

    def remove(self, j: int) -> None:
        """Drop particle j (rank-1 downdate of P; the last particle moves into slot j). O(N²)."""
        n = self.size
        if not 0 <= j < n:
            raise IndexError(f"particle index {j} out of range [0, {n})")
        self._empty_slot(j)
        last = n - 1
        if j != last:
            self._move_slot(last, j)
        self.memory.size -= 1
        self._count_change()

    # ------------------------------------------------------------------ forgetting nothing
    def projection(self, j: int, row: Array | None = None) -> tuple[Array, Array, float]:
        """(S, Δα_S, bound): the term α_j k(·, z_j) re-expressed on the nearest particles S of j
        (:mod:`grl_bench.field.projection`), Δα_S = α_j e, and the bound |α_j| ρ σ_f on how far that
        moves the field anywhere (it holds for the e actually used, jittered solve included). ``row``
        is k(z_j, Z) if the caller has it.
        """
        row = self.cross_kernel(self.memory.points[j])[0] if row is None else row
        S, e, spread = neighbour_projections(self.kernel, self.memory.points[:self.size], np.array([j]),
                                             np.atleast_2d(row))
        return S[0], self._alpha[j] * e[0], float(abs(self._alpha[j]) * spread[0])

    def project_out(self, j: int) -> float:
        """Remove particle j, its term of the field re-expressed on its neighbours (:meth:`projection`).

        Returns the bound on how far the field moved anywhere. The particles' values are moved so
        that the solved weights are exactly α′ = α + Δα_S without j: for a survivor i,
        Δq_i = −K_ij α_j + [(K + σ_n² I)_{:,S} Δα_S]_i, since (K′ + σ_n² I) α′ = q′ − m₀ defines q′.
        O(N (|S| + 1) d) for the kernel rows, plus the field's removal.
        """
        n = self.size
        if not 0 <= j < n:
            raise IndexError(f"particle index {j} out of range [0, {n})")
        row = self.cross_kernel(self.memory.points[j])[0]
        S, dalpha, bound = self.projection(j, row)
        dq = -row * self._alpha[j]
        if S.size:
            dq += self.cross_kernel(self.memory.points[S]).T @ dalpha
            dq[S] += self.noise_variance * dalpha
        dq[j] = 0.0
        self._apply_projection(j, S, dalpha, dq)
        return bound

    def _apply_projection(self, j: int, S: Array, dalpha: Array, dq: Array) -> None:
        """Remove j (its downdate moves α to the GP without j), then q += Δq over the survivors, which
        moves α by P′Δq to exactly α′ (:meth:`project_out`). The last particle moves into slot j."""
        n = self.size
        last = n - 1
        self.remove(j)
        if j != last:
            dq[j] = dq[last]
        dq = dq[:last]
        self.memory.values[:last] += dq
        self._alpha[:last] += self.precision_matvec(dq)

    def _projection_candidate(self) -> int:
        """The particle of smallest projection bound among those of smallest |α_j| (eviction
        'project' and 'redundant'; :func:`grl_bench.field.projection.smallest_bound`)."""
        return smallest_bound(self, np.abs(self._alpha[:self.size]))

    def set_kernel(self, kernel: ARDRBFKernel, noise_variance: float | None = None) -> None:
        """Replace the hyperparameters (after ARD) and refactor once."""
        if kernel.dim != self.kernel.dim:
            raise ValueError(f"kernel dim {kernel.dim} != field dim {self.kernel.dim}")
        self.kernel = kernel
        if noise_variance is not None:
            self.noise_variance = float(noise_variance)
        self.refactor()

    def refactor(self) -> None:
        """Rebuild P and α from a Cholesky factor of K + σ_n² I. O(N³); rare.

        It reads ``memory.points`` afresh, so a caller that moved particles in place (the
        learned embedding's re-embedding) calls this once afterwards.
        """
        self._set_kernel_cache(self.kernel)
        n = self.size
        self._changes_since_refresh = 0
        if n == 0:
            return
        K = self.kernel(self.memory.Z)
        K[np.diag_indices(n)] += self.noise_variance
        L, info = lapack.dpotrf(K, lower=1, clean=0, overwrite_a=1)  # K = L Lᵀ
        if info != 0:
            raise np.linalg.LinAlgError(f"K + σ_n² I is not positive definite (LAPACK dpotrf info={info})")
        Pl, info = lapack.dpotri(L, lower=1, overwrite_c=1)  # (L Lᵀ)⁻¹, lower triangle
        if info != 0:
            raise np.linalg.LinAlgError(f"inverting the Cholesky factor failed (LAPACK dpotri info={info})")
        P = np.tril(Pl)
        P += np.tril(Pl, -1).T
        self._P[:n, :n] = P
        self._alpha[:n] = P @ (self.memory.q - self.prior_mean)

    # ------------------------------------------------------------------ slot algebra
    @property
    def _rbf_dims(self) -> slice:
        """The dims of z inside the kernel's squared-exponential factor (all of them here)."""
        return slice(None)

    def _set_kernel_cache(self, kernel: ARDRBFKernel) -> None:
        self.kernel = kernel
        self._inv_ls = np.exp(-kernel.log_lengthscales)
        self._inv_l2_action = self._inv_ls[self.state_dim:] ** 2
        self._sf2 = kernel.signal_variance
        n = self.memory.size
        self._scaled[:n] = self.memory.points[:n] * self._inv_ls
        self._sqnorm[:n] = (self._scaled[:n, self._rbf_dims] ** 2).sum(1)

    def _set_column(self, j: int, col: Array) -> None:
        """Write the symmetric column and row j of P."""
        self._P[:, j] = col
        self._P[j, :] = col

    def _rank_update(self, X: Array, Y: Array) -> None:
        """P ← P + X Yᵀ in place (BLAS gemm; X, Y of shape (capacity, k))."""
        blas.dgemm(1.0, X, Y, beta=1.0, c=self._P, trans_b=True, overwrite_c=True)

    def _empty_slot(self, j: int) -> None:
        """Downdate P and α to the memory without particle j; slot j becomes an empty slot.

        P ← P − p pᵀ/p_jj with p = P[:, j] (the inverse of the rest, zero in row j), then
        P[:, j] = e_j; α ← α − p α_j/p_jj (so α_j = 0).
        """
        p = self._P[:, j].copy()
        pjj = p[j]
        self._alpha -= p * (self._alpha[j] / pjj)
        self._rank_update(p[:, None], -p[:, None] / pjj)
        e = np.zeros(self.memory.capacity)
        e[j] = 1.0
        self._set_column(j, e)
        self._alpha[j] = 0.0

    def _fill_slot(self, j: int, z: Array, q: float, evict: bool) -> None:
        """Put particle (z, q) into slot j — an empty slot, or (``evict``) the evicted particle's.

        The bordered inverse: with b = k(Z, z) (0 at j and at empty slots), v = P b,
        s = σ_f² + σ_n² − bᵀv (the Schur complement) and r = (q − m₀ − bᵀα)/s,
        P ← P + v vᵀ/s, P[:, j] = −v/s, P_jj = 1/s; α ← α − v r, α_j = r.
        When evicting, the downdate of particle j (:meth:`_empty_slot`: P − p pᵀ/p_jj with
        p = P[:, j]) is folded in: v = P b − p (pᵀb)/p_jj and both rank-1 terms go into one
        rank-2 update — one pass over P instead of two, and no row or column moves.
        """
        mem = self.memory
        n = mem.size
        b = np.zeros(mem.capacity)
        b[:n] = self.cross_kernel(z)[0]
        b[j] = 0.0
        v = blas.dsymv(1.0, self._P, b, lower=0)
        alpha = self._alpha
        if evict:
            p = self._P[:, j].copy()
            pjj = p[j]
            alpha -= p * (alpha[j] / pjj)
            alpha[j] = 0.0
            v -= p * ((p @ b) / pjj)
        v[j] = 0.0
        mem.fill(j, z, q)
        self._scaled[j] = z * self._inv_ls
        self._sqnorm[j: j + 1] = (self._scaled[j: j + 1, self._rbf_dims] ** 2).sum(1)  # as _set_kernel_cache
        s = self._sf2 + self.noise_variance - b @ v
        if s <= 1e-9 * self.noise_variance:  # z (numerically) duplicates particles: refactor
            self.refactor()
            return
        r = (q - self.prior_mean - b @ alpha) / s
        if evict:
            self._rank_update(np.column_stack([p, v]), np.column_stack([-p / pjj, v / s]))
        else:
            self._rank_update(v[:, None], v[:, None] / s)
        col = -v / s
        col[j] = 1.0 / s
        self._set_column(j, col)
        alpha -= v * r
        alpha[j] = r

    def _move_slot(self, src: int, dst: int) -> None:
        """Move particle ``src`` into the empty slot ``dst`` (a symmetric permutation of P)."""
        col = self._P[:, src].copy()
        col[dst], col[src] = col[src], 0.0
        self._set_column(dst, col)
        e = np.zeros(self.memory.capacity)
        e[src] = 1.0
        self._set_column(src, e)
        self._alpha[dst], self._alpha[src] = self._alpha[src], 0.0
        mem = self.memory
        mem.move(src, dst)
        for buf in (self._scaled, self._sqnorm):
            buf[dst] = buf[src]

    def _count_change(self) -> None:
        self._changes_since_refresh += 1
        if self._changes_since_refresh >= self.refresh_every:
            self.refactor()

    def _eviction_index(self) -> int:
        n = self.size
        if self.eviction == "lru":
            return int(np.argmin(self.memory.last_used[:n]))
        loo = np.abs(self._alpha[:n]) / self.precision_diagonal()
        return int(np.argmin(loo))

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, object]:
        """Everything needed to rebuild the field bit-for-bit: the kernel, the particles, α and what
        keeps α solved (:meth:`_solver_state`)."""
        n = self.size
        m = self.memory
        return {
            "log_lengthscales": self.kernel.log_lengthscales.copy(),
            "log_signal_variance": self.kernel.log_signal_variance,
            "noise_variance": self.noise_variance,
            "prior_mean": self.prior_mean,
            "points": m.points[:n].copy(),
            "values": m.values[:n].copy(),
            "last_used": m.last_used[:n].copy(),
            "tags": m.tags[:n].copy(),
            "born": m.born[:n].copy(),
            "clock": m.clock,
            "now": m.now,
            "alpha": self._alpha[:n].copy(),
            **self._solver_state(),
        }

    def _solver_state(self) -> dict[str, object]:
        """The state_dict entries of the solver: P and the changes since its last rebuild."""
        return {"P": self.precision, "changes_since_refresh": self._changes_since_refresh}

    def _load_solver_state(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`_solver_state` (the particles are loaded already)."""
        n = self.size
        self._P[:] = np.eye(self.memory.capacity)
        self._P[:n, :n] = np.asarray(state["P"])
        self._changes_since_refresh = int(state["changes_since_refresh"])

    def _kernel_from_state(self, log_lengthscales: Array, log_signal_variance: float) -> ARDRBFKernel:
        """The kernel of a checkpoint (its class is the field's)."""
        return ARDRBFKernel(log_lengthscales, log_signal_variance)

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.noise_variance = float(state["noise_variance"])  # type: ignore[arg-type]
        self.prior_mean = float(state["prior_mean"])  # type: ignore[arg-type]
        pts = np.asarray(state["points"])
        n = pts.shape[0]
        m = self.memory
        m.size = n
        m.points[:n] = pts
        m.values[:n] = np.asarray(state["values"])
        m.last_used[:n] = np.asarray(state["last_used"])
        m.tags[:] = -1
        m.born[:] = 0
        m.tags[:n] = np.asarray(state.get("tags", m.tags[:n]))  # type: ignore[attr-defined]
        m.born[:n] = np.asarray(state.get("born", m.born[:n]))  # type: ignore[attr-defined]
        m.now = int(state.get("now", 0))  # type: ignore[attr-defined, call-overload]
        m.clock = int(state["clock"])  # type: ignore[call-overload]
        self._set_kernel_cache(self._kernel_from_state(np.asarray(state["log_lengthscales"]),
                                                       float(state["log_signal_variance"])))  # type: ignore[arg-type]
        self._alpha[:] = 0.0
        self._alpha[:n] = np.asarray(state["alpha"])
        self._load_solver_state(state)  # type: ignore[arg-type]


class StateBlockField(ReinforcementField):
    """Base of the fields whose kernel splits z into a state block and an action part
    (:class:`~grl_bench.field.additive_field.AdditiveActionField`,
    :class:`~grl_bench.field.state_baseline_field.StateBaselineField`): the kernel carries its
    ``state_dim``, and the cached ‖z_i/ℓ‖² of the shared squared exponential covers only the state
    dims, the action part being formed per query by the subclass's :meth:`cross_kernel`."""

    def __init__(self, kernel: Any, capacity: int = 1000, noise_variance: float = 0.5, prior_mean: float = 0.0,
                 eviction: EvictionName = "lru", refresh_every: int | None = None) -> None:
        super().__init__(kernel, kernel.state_dim, capacity, noise_variance, prior_mean, eviction, refresh_every)

    @property
    def _rbf_dims(self) -> slice:
        """The state dims: the one squared exponential every particle caches."""
        return slice(0, self.state_dim)
