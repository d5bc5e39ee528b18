"""The iterative multi-output field: m GP posterior means over one particle memory, without P
(issue 39's cost cut of ``successor_field``; docs/design.md §3.2).

:class:`~grl_bench.parts.dynamics_model.MultiOutputField` keeps the coefficient matrix A = P (Y − 1 m₀ᵀ)
exact through the inner field's P = (K + σ_n² I)⁻¹: 8N² bytes and O(N²) per insert or removal, and
O(N |J| m) per value change (a column of P per changed particle). This variant does for m outputs
what :class:`~grl_bench.field.iterative_field.IterativeField` does for one: it keeps the
**residual matrix**

    R = (Y − 1 m₀ᵀ) − (K + σ_n² I) A        (N × m)

and, once per decision (:meth:`IterativeMultiOutputField.settle`), runs a few block Gauss–Southwell
steps on it: take the particle i of largest ‖R_i‖₂ and its B − 1 most coupled neighbours
(IterativeField.block), solve (K_BB + σ_n² I) Δ = R_B (B × m), set A_B += Δ and
R −= (K_{:,B} + σ_n² I_{:,B}) Δ. Each output's column is the scalar field's Gauss–Southwell step on
its own system (the same SPD matrix for every column), so no column's error grows in the energy
norm, and ‖A_{:,c} − A*_{:,c}‖₂ ≤ ‖R_{:,c}‖₂ / σ_n².

What a change costs, and what it books (nothing else moves):

* value change Y_J += ΔY:  R_J += ΔY                                               O(|J| m)
* insert (z, y) at slot n with A_n = 0:  R_n = (y − m₀) − k(z, Z) A                  O(N (d + m))
* removal of j: its weights leave every equation, R += k(Z, z_j) A_j, then the last
  particle moves into slot j                                                          O(N (d + m))
* a kernel change (rescale, ARD): R recomputed in full, O(N² (d + m)), then one sweep's worth of
  blocks (⌈N/B⌉ steps), as the scalar field's refactor.

The inner field (an IterativeField of zero values) keeps the points, the kernel, its cached scaled
points and the LRU stamps; its own solver state stays zero. Eviction: ``"lru"`` or ``"redundant"``
(the exact field's rule, with ‖A_i‖ for |α_i|); ``"loo"`` reads diag P, which is not kept.
The posterior variance is the inner field's (conjugate gradients, O(N² d) per iteration): slow, and
no agent on this field reads it.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.linalg import blas

from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import ARDRBFKernel, Array
from grl_bench.parts.dynamics_model import NEVER, MultiOutputField

ITERATIVE_MULTI_OUTPUT_EVICTION = ("lru", "redundant")
"""The eviction rules of the iterative multi-output field ('loo' reads diag P, which it does not keep)."""


class IterativeMultiOutputField(MultiOutputField):
    """m GP posterior means over one particle memory, A kept solved by block Gauss–Southwell steps
    on the residual matrix R (module docstring).

    Args (beyond :class:`~grl_bench.parts.dynamics_model.MultiOutputField`'s, less ``refresh_every``):
        block_size: B, particles per Gauss–Southwell step.
        relax_blocks: steps per :meth:`settle` (once per decision).
        tolerance: a step is skipped once every ‖R_i‖₂ ≤ this (output units).
        rebuild_blocks: steps after a kernel change; 0 = one sweep's worth, ⌈N/B⌉.
    """

    structure: IterativeField

    def __init__(self, kernel: ARDRBFKernel, state_dim: int, capacity: int, n_outputs: int,
                 noise_variance: float = 0.5, prior_mean: float | Array = 0.0,
                 eviction: Literal["lru", "redundant"] = "redundant", block_size: int = 32, relax_blocks: int = 2,
                 tolerance: float = 1e-4, rebuild_blocks: int = 0) -> None:
        if eviction not in ITERATIVE_MULTI_OUTPUT_EVICTION:
            raise ValueError(f"eviction={eviction!r} is not one of {ITERATIVE_MULTI_OUTPUT_EVICTION} for the "
                             f"iterative multi-output field ('loo' reads diag P, which it does not keep)")
        self._solver = {"block_size": block_size, "relax_blocks": relax_blocks, "tolerance": tolerance,
                        "rebuild_blocks": rebuild_blocks}
        super().__init__(kernel, state_dim, capacity, n_outputs, noise_variance, prior_mean, eviction,
                         refresh_every=NEVER)
        self._R = np.zeros((capacity, n_outputs))

    def _make_structure(self, kernel: ARDRBFKernel, state_dim: int, capacity: int,
                        noise_variance: float) -> IterativeField:
        """An IterativeField of zero values: the points, kernel and LRU stamps (its own r stays 0)."""
        return IterativeField(kernel, state_dim, capacity, noise_variance, 0.0, "lru", **self._solver)

    @property
    def residual(self) -> Array:
        """R = (Y − m₀) − (K + σ_n² I) A, shape (N, m) (a view)."""
        return self._R[: self.size]

    # ------------------------------------------------------------------ the solver
    def settle(self) -> None:
        """``relax_blocks`` Gauss–Southwell steps on what the changes since the last call left."""
        self.relax()

    def relax(self, blocks: int | None = None) -> int:
        """Run up to ``blocks`` (default ``relax_blocks``) block steps on every output at once; returns
        how many ran."""
        n = self.size
        st = self.structure
        steps = st.relax_blocks if blocks is None else blocks
        if n == 0:
            return 0
        R, A = self._R, self._A
        for step in range(steps):
            sq = np.einsum("ij,ij->i", R[:n], R[:n])
            i = int(np.argmax(sq))
            if sq[i] <= st.tolerance ** 2:
                return step
            B, Kb, G = st.block(i)
            delta = np.linalg.solve(G, R[B])  # (B, m): one SPD system, m right-hand sides
            A[B] += delta
            Rt = R[:n].T  # Fortran-ordered while R is C-ordered (it always is: made here, loaded in place)
            if Rt.flags.f_contiguous:  # R[:n] −= Kb.T δ as one in-place BLAS call (scipy would copy otherwise)
                blas.dgemm(-1.0, delta.T, Kb, beta=1.0, c=Rt, overwrite_c=True)
            else:
                R[:n] -= Kb.T @ delta
            R[B] -= self.noise_variance * delta
        return steps

    def solve(self) -> None:
        """Solve A to round-off (conjugate gradients per output, O(N² d) per iteration), then
        recompute R: the exact coefficients, for tests and checks."""
        n = self.size
        if n == 0:
            return
        self._A[:n] = self.structure.precision_matvec(self._Y[:n] - self.prior_mean)
        self._recompute_residual()

    def _recompute_residual(self) -> None:
        n = self.size
        self._R[:n] = (self._Y[:n] - self.prior_mean) - self.structure._gram_matvec(self._A[:n])

    def _rebuild_coefficients(self) -> None:
        """After a kernel change (MultiOutputField.set_kernel, refactor): R in full, then one sweep's
        worth of blocks; A is kept as the starting point."""
        n = self.size
        if n == 0:
            return
        self._recompute_residual()
        st = self.structure
        self.relax(st.rebuild_blocks or -(-n // st.block_size))

    def _count_change(self) -> None:
        """No periodic rebuild: R is updated exactly at every change (round-off only)."""

    # ------------------------------------------------------------------ changes
    def add_to_values(self, idx: Array, dY: Array) -> None:
        """Y_J += ΔY and R_J += ΔY (solved by the next :meth:`settle`); repeated indices accumulate."""
        idx, dY = self._checked_change(idx, dY)
        np.add.at(self._Y, idx, dY)
        np.add.at(self._R, idx, dY)
        self.structure.memory.touch(idx)

    def insert(self, z: Array, y: Array) -> int:
        """Add (z, y) with A_n = 0, so R_n = (y − m₀) − F(z) and nothing else moves; evict first when
        full. Returns its index."""
        y = self._checked_output(y)
        if self.size == self.capacity:
            self.remove(self.eviction_index())
        n = self.size
        residual = y - self.predict(np.asarray(z, dtype=np.float64)[None])[0]
        j = self.structure.insert(z, 0.0)
        if j != n:
            raise RuntimeError(f"inner field put the particle at {j}, expected {n}")
        self._Y[n], self._A[n], self._R[n] = y, 0.0, residual
        return n

    def remove(self, j: int) -> None:
        """Drop particle j: R += k(Z, z_j) A_j, then the last particle moves into slot j."""
        n = self.size
        if not 0 <= j < n:
            raise IndexError(f"particle index {j} out of range [0, {n})")
        self._R[:n] += np.outer(self.structure.cross_kernel(self.points[j])[0], self._A[j])
        self.structure.remove(j)
        last = n - 1
        for buf in (self._Y, self._A, self._R):
            buf[j] = buf[last]
            buf[last] = 0.0

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, object]:
        """Everything needed to rebuild the field bit-for-bit (the exact variant's, plus R)."""
        return {**super().state_dict(), "R": self._R[: self.size].copy()}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        super().load_state_dict(state)
        R = np.asarray(state["R"])
        self._R[:] = 0.0
        self._R[: R.shape[0]] = R
