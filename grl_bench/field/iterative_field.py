"""The iterative reinforcement field: the exact field's Q⁺ without its N × N precision matrix
(issue 37; docs/design.md §3.2).

The posterior mean is the same as :class:`~grl_bench.field.reinforcement_field.ReinforcementField`'s,

    Q⁺(z) = m₀ + k(z, Z) α,        (K + σ_n² I) α = q − m₀ 1,

and so are its particles, queries, action gradient and Langevin fast path (every query reads only
α and the cached z_i/ℓ). What differs is how α is kept solved. The exact field keeps
P = (K + σ_n² I)⁻¹: 8N² bytes and O(N²) per insert (800 MB and ~60 ms at N = 10 000). This field
keeps the **residual** of the linear system instead,

    r = (q − m₀ 1) − (K + σ_n² I) α,

and runs a few **block Gauss–Southwell** steps per decision (:meth:`IterativeField.settle`, which
the learner calls once after its changes; a change itself only books its residual): take the B coordinates of
largest |r_i|, solve the B × B system (K_BB + σ_n² I) Δ = r_B, set α_B += Δ and
r −= (K_{:,B} + σ_n² I_{:,B}) Δ. Each step is a block Gauss–Seidel step of a symmetric positive
definite system, so it never increases the error in the energy norm, and it zeroes r_B. A change
only puts residual where it happened (a value change at J: r_J += Δq; an insert: the new
particle's r_j = q_j − Q⁺(z_j)), so a few blocks per change keep r small. Cost per block:
one B-row kernel block against every particle, O(N B d); memory O(N d).

**How far from exact.** λ_min(K + σ_n² I) ≥ σ_n², so ‖α − α*‖₂ ≤ ‖r‖₂/σ_n² and for every z

    |Q⁺(z) − Q⁺*(z)| ≤ ‖k(z, Z)‖₂ ‖r‖₂ / σ_n²,

with the same form for each coordinate of ∇_θQ⁺ (:meth:`IterativeField.error_bounds`; the test
oracle is the dense solve, tests/test_iterative_field.py). :meth:`IterativeField.solve` drives r to
round-off (CG on the full system), as the exact field's refactor would.

**What is slow here.** Products with P (:meth:`precision_matvec`, hence the posterior variance, the
novelty test and the energy policy's q-sensitivity) are conjugate-gradient solves, O(N² d) per
iteration; the ``"loo"`` eviction, which reads diag P, is not offered.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grl_bench.field.kernel import ARDRBFKernel, Array
from grl_bench.field.memory import EvictionName
from grl_bench.field.reinforcement_field import ReinforcementField

ITERATIVE_EVICTION_RULES: tuple[str, ...] = ("lru", "project", "redundant")
"""The eviction rules of the iterative field ('loo' reads diag P, which it does not keep)."""


class IterativeField(ReinforcementField):
    """The reinforcement field with α kept solved by block Gauss–Southwell steps (module docstring).

    Args (beyond :class:`ReinforcementField`'s):
        block_size: B, coordinates per Gauss–Southwell step.
        relax_blocks: steps per :meth:`settle` (once per decision).
        tolerance: a step is skipped once every |r_i| ≤ this (value units).
        rebuild_blocks: steps after a kernel change (:meth:`refactor`), which recomputes r in full;
            0 = one sweep's worth, ⌈N/B⌉.
    """

    def __init__(self, kernel: ARDRBFKernel, state_dim: int, capacity: int = 1000, noise_variance: float = 0.5,
                 prior_mean: float = 0.0, eviction: EvictionName = "redundant", block_size: int = 16,
                 relax_blocks: int = 2, tolerance: float = 1e-4, rebuild_blocks: int = 0) -> None:
        if eviction not in ITERATIVE_EVICTION_RULES:
            raise ValueError(f"eviction={eviction!r} is not one of {ITERATIVE_EVICTION_RULES} for the iterative "
                             f"field ('loo' reads diag P, which the iterative field does not keep)")
        if block_size < 1 or relax_blocks < 0 or not tolerance > 0 or rebuild_blocks < 0:
            raise ValueError(f"need block_size >= 1, relax_blocks >= 0, tolerance > 0, rebuild_blocks >= 0; got "
                             f"{block_size}, {relax_blocks}, {tolerance}, {rebuild_blocks}")
        self.block_size = int(block_size)
        self.relax_blocks = int(relax_blocks)
        self.tolerance = float(tolerance)
        self.rebuild_blocks = int(rebuild_blocks)
        super().__init__(kernel, state_dim, capacity, noise_variance, prior_mean, eviction, refresh_every=1)

    def _init_solver(self, capacity: int) -> None:
        """The residual r of (K + σ_n² I) α = q − m₀ (0 at empty slots); no precision matrix."""
        self._r = np.zeros(capacity)

    # ------------------------------------------------------------------ the solver
    @property
    def residual(self) -> Array:
        """r = (q − m₀) − (K + σ_n² I) α, shape (N,) (a view)."""
        return self._r[: self.size]

    def settle(self) -> None:
        """``relax_blocks`` Gauss–Southwell steps on what the changes since the last call left."""
        self.relax()

    def relax(self, blocks: int | None = None) -> int:
        """Run up to ``blocks`` (default ``relax_blocks``) Gauss–Southwell steps; returns how many ran."""
        n = self.size
        if n == 0:
            return 0
        r, alpha = self._r, self._alpha
        for step in range(self.relax_blocks if blocks is None else blocks):
            ar = np.abs(r[:n])
            i = int(np.argmax(ar))
            if ar[i] <= self.tolerance:
                return step
            B, Kb, G = self.block(i)
            delta = np.linalg.solve(G, r[B])  # B × B, SPD; numpy's solve has less call overhead than scipy's
            alpha[B] += delta
            r[:n] -= delta @ Kb
            r[B] -= self.noise_variance * delta
        return self.relax_blocks if blocks is None else blocks

    def block(self, i: int) -> tuple[Array, Array, Array]:
        """One Gauss–Southwell block around particle i: its indices B (i and the B − 1 particles most
        coupled to it), the kernel rows σ_f² k(z_B, Z) (|B|, N) and the block's system K_BB + σ_n² I.
        O(N B d). (Also the multi-output field's, grl_bench.parts.iterative_multi_output.)"""
        n = self.size
        m = min(self.block_size, n)
        if m < n:
            ki = self._particle_rbf(self._scaled[i: i + 1])[0]
            ki[i] = np.inf
            B = np.argpartition(ki, n - m)[n - m:]
        else:
            B = np.arange(n)
        Kb = self._particle_rbf(self._scaled[B])  # (m, n), exp(−½‖·‖²) without σ_f²
        Kb *= self._sf2
        G = Kb[:, B]
        G[np.diag_indices(m)] += self.noise_variance
        return B, Kb, G

    def _gram_matvec(self, x: Array) -> Array:
        """(K + σ_n² I) x for x of shape (N,) or (N, m), K formed in row blocks
        (ReinforcementField.kernel_matvec: O(N² d), O(rows · N) memory)."""
        return self.noise_variance * x + self.kernel_matvec(x)

    def _cg(self, b: Array, x0: Array | None = None, rtol: float = 1e-10, maxiter: int = 500) -> Array:
        """Conjugate gradients on (K + σ_n² I) x = b from x0, to ‖r‖ ≤ rtol ‖b‖."""
        x = np.zeros_like(b) if x0 is None else x0.copy()
        r = b - self._gram_matvec(x)
        p = r.copy()
        rr = float(r @ r)
        stop = (rtol * float(np.linalg.norm(b))) ** 2
        for _ in range(maxiter):
            if rr <= stop:
                break
            Ap = self._gram_matvec(p)
            step = rr / float(p @ Ap)
            x += step * p
            r -= step * Ap
            rr, rr_old = float(r @ r), rr
            p = r + (rr / rr_old) * p
        return x

    def solve(self) -> None:
        """Solve for α to round-off (CG from the current α), then recompute r. O(N² d) per iteration."""
        n = self.size
        if n == 0:
            return
        y = self.memory.q - self.prior_mean
        self._alpha[:n] = self._cg(y, self._alpha[:n])
        self._r[:n] = y - self._gram_matvec(self._alpha[:n])

    def refactor(self) -> None:
        """After a kernel change (or particles moved in place): recompute r in full, O(N² d), then
        ``rebuild_blocks`` Gauss–Southwell steps (default one sweep's worth, ⌈N/B⌉); later changes'
        steps go on reducing what is left. :meth:`solve` solves to round-off instead."""
        self._set_kernel_cache(self.kernel)
        n = self.size
        if n == 0:
            return
        self._r[:n] = (self.memory.q - self.prior_mean) - self._gram_matvec(self._alpha[:n])
        self.relax(self.rebuild_blocks or -(-n // self.block_size))

    def _count_change(self) -> None:
        """No periodic rebuild: r is updated exactly at every change (round-off only), and every
        kernel change recomputes it (:meth:`refactor`)."""

    def error_bounds(self, Z: Array) -> tuple[Array, Array]:
        """Bounds on |Q⁺ − Q⁺*| and on |∂Q⁺/∂θ_d − ∂Q⁺*/∂θ_d| at every row of Z against the exact
        solve (module docstring): ‖k(z, Z)‖₂ ‖r‖₂/σ_n² and ‖∂k(z, Z)/∂θ_d‖₂ ‖r‖₂/σ_n²; (n,), (n, d_a)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        n_q, d_a = Z.shape[0], self.kernel.dim - self.state_dim
        if self.size == 0:
            return np.zeros(n_q), np.zeros((n_q, d_a))
        K = self.cross_kernel(Z)
        scale = float(np.linalg.norm(self.residual)) / self.noise_variance
        a = self.action_dims
        diff = Z[:, None, a] - self.memory.Z[None, :, a]  # (n, N, d_a)
        dK = K[:, :, None] * diff * self._inv_l2_action
        return np.linalg.norm(K, axis=1) * scale, np.linalg.norm(dK, axis=1) * scale

    # ------------------------------------------------------------------ products with P, by CG
    @property
    def precision(self) -> Array:
        """P = (K + σ_n² I)⁻¹, formed by N CG solves (tests and small N only)."""
        return self.precision_columns(np.arange(self.size))

    def precision_columns(self, idx: Array) -> Array:
        """P[:, J] by |J| CG solves, shape (N, |J|)."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        E = np.zeros((self.size, idx.size))
        E[idx, np.arange(idx.size)] = 1.0
        return self.precision_matvec(E)

    def _precision_blocks(self, S: Array) -> None:
        """None: the field keeps no P, and blocks of it would cost a solve per particle, so the
        posterior-variance bounds use S = ∅ (grl_bench.field.posterior.PosteriorVariance.posterior_variance_bounds)."""
        return None

    def precision_matvec(self, x: Array) -> Array:
        """P x by conjugate gradients, x of shape (N,) or (N, m) (one solve per column; O(N² d) each iteration)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            return self._cg(x)
        return np.column_stack([self._cg(x[:, c]) for c in range(x.shape[1])]) if x.shape[1] else x.copy()

    def precision_diagonal(self) -> Array:
        """Not kept (the reason 'loo' is not offered)."""
        raise NotImplementedError("the iterative field keeps no precision matrix; diag P is not available")

    # ------------------------------------------------------------------ changes
    def add_to_values(self, idx: Array, dq: Array) -> None:
        """q_J += Δq, r_J += Δq (solved by the next :meth:`settle`). O(|J|)."""
        idx, dq = self._checked_change(idx, dq)
        np.add.at(self.memory.values, idx, dq)
        np.add.at(self._r, idx, dq)
        self.memory.touch(idx)

    def insert(self, z: Array, q: float) -> int:
        """Add (z, q) with α_j = 0, so r_j = q − Q⁺(z) and nothing else moves; evict first when full
        ('project': :meth:`project_out`; 'redundant', 'lru': :meth:`remove`). O(N d)."""
        z = self._checked_particle(z, q)
        mem = self.memory
        if mem.size == mem.capacity:
            if self.eviction == "project":
                self.project_out(self._projection_candidate())
            elif self.eviction == "redundant":
                self.remove(self._projection_candidate())
            else:
                self.remove(self._eviction_index())
        value = float(self.value(z[None])[0])
        j = mem.size
        mem.size += 1
        mem.fill(j, z, q)
        self._scaled[j] = z * self._inv_ls
        self._sqnorm[j] = float((self._scaled[j] ** 2).sum())
        self._alpha[j] = 0.0
        self._r[j] = q - value
        mem.touch(j)
        return j

    def remove(self, j: int) -> None:
        """Drop particle j: its weight leaves every equation (r += K_{:,j} α_j), the last particle
        moves into slot j. O(N d)."""
        n = self.size
        if not 0 <= j < n:
            raise IndexError(f"particle index {j} out of range [0, {n})")
        self._r[:n] += self.cross_kernel(self.memory.points[j])[0] * self._alpha[j]
        self._delete_slot(j)

    def _apply_projection(self, j: int, S: Array, dalpha: Array, dq: Array) -> None:
        """α_S += Δα and q += Δq keep every survivor's residual as it was (project_out's Δq is the
        change of (K + σ_n² I) α on the survivors), so only slot j goes."""
        n = self.size
        self._alpha[S] += dalpha
        self.memory.values[:n] += dq
        self._delete_slot(j)

    def _delete_slot(self, j: int) -> None:
        """Move the last particle into slot j and shrink the memory (no residual change)."""
        mem = self.memory
        last = mem.size - 1
        if j != last:
            mem.move(last, j)
            for buf in (self._scaled, self._sqnorm, self._alpha, self._r):
                buf[j] = buf[last]
        self._alpha[last] = 0.0
        self._r[last] = 0.0
        mem.size -= 1

    # ------------------------------------------------------------------ state
    def _solver_state(self) -> dict[str, object]:
        """The state_dict entries of the solver: the residual r (instead of P)."""
        return {"residual": self._r[: self.size].copy()}

    def _load_solver_state(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`_solver_state`."""
        self._r[:] = 0.0
        self._r[: self.size] = np.asarray(state["residual"])
