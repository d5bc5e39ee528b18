"""The projection of one particle's term of a field onto its nearest particles (docs/design.md §3.2).

The KL-optimal deletion of the sparse online GP (Csató & Opper 2002, eq. 3.19) re-expresses the
removed basis function on the remaining ones, k(·, z_j) ≈ Σ_{i∈S} e_i k(·, z_i) with
e = K_SS⁻¹ k_S(z_j). Here S is the :data:`PROJECTION_NEIGHBOURS` particles of largest k(z_j, z_i),
the ones that carry almost all of the projection. With weight w_j on k(·, z_j) (α_j for a scalar
field, the row A_j for a multi-output one), the field then moves by w_j (k(·, z_j) − Σ_S e_i k(·, z_i)),
whose RKHS norm is |w_j| ρ with ρ² = k(z_j, z_j) − 2 eᵀk_S + eᵀK_SS e. So for every z
(Cauchy–Schwarz in the RKHS)

    |Q⁺_after(z) − Q⁺_before(z)| ≤ |w_j| ρ σ_f,      σ_f² = sup_z k(z, z).

The field classes apply the projection (ReinforcementField.project_out) or drop the particle whose
bound is smallest by a plain downdate (eviction ``"redundant"``); both pick that particle with
:func:`smallest_bound`, which the scalar field and the multi-output fields share.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grl_bench.field.kernel import Array

PROJECTION_NEIGHBOURS = 8
"""|S|, the particles a removed particle's term is projected onto."""
EVICTION_CANDIDATES = 8
"""The particles of smallest weight whose projection bounds :func:`smallest_bound` compares."""


def neighbour_projections(kernel: Any, points: Array, J: Array, rows: Array) -> tuple[Array, Array, Array]:
    """The projection of every k(·, z_j), j ∈ J, onto its nearest particles, at once.

    ``points`` are the memory's n particles, ``rows`` = k(z_J, points) (|J|, n). Returns S (|J|, m),
    the coefficients e (|J|, m) and ρ_j σ_f (|J|,), the RKHS-norm bound of the projection per unit
    weight (module docstring); one batched m × m solve, m = min(PROJECTION_NEIGHBOURS, n − 1).
    """
    n = points.shape[0]
    J = np.asarray(J, dtype=np.int64)
    kjj = kernel.diag(points[J])
    m = min(PROJECTION_NEIGHBOURS, n - 1)
    if m <= 0:
        return np.zeros((J.size, 0), dtype=np.int64), np.zeros((J.size, 0)), kjj
    k = np.array(rows, dtype=np.float64)
    k[np.arange(J.size), J] = -np.inf
    S = np.argpartition(-k, m - 1, axis=1)[:, :m]
    kS = np.take_along_axis(k, S, axis=1)  # (|J|, m)
    KSS = np.stack([kernel(points[s]) for s in S])  # (|J|, m, m)
    jitter = 1e-8 * kjj * m
    e = np.linalg.solve(KSS + jitter[:, None, None] * np.eye(m), kS[:, :, None])[:, :, 0]
    rho2 = np.maximum(kjj - 2.0 * (e * kS).sum(1) + np.einsum("jm,jmk,jk->j", e, KSS, e), 0.0)
    return S, e, np.sqrt(rho2 * kjj)


def smallest_bound(field: Any, weight_size: Array) -> int:
    """The particle whose projection bound |w_j| ρ_j σ_f is smallest among the EVICTION_CANDIDATES of
    smallest |w_j| (``weight_size``, one per particle of ``field``, a ReinforcementField).

    A particle the rest predicts well has a small weight (α_j is the leave-one-out residual times
    P_jj), and |w_j| σ_f² bounds its removal's effect without any projection, so the candidates are
    the cheap ones to drop; the bound then ranks them by how well their neighbours stand in.
    """
    n = field.size
    c = min(EVICTION_CANDIDATES, n)
    cands = np.argpartition(weight_size, c - 1)[:c] if c < n else np.arange(n)
    points = field.memory.points[:n]
    _, _, spread = neighbour_projections(field.kernel, points, cands, field.cross_kernel(points[cands]))
    return int(cands[int(np.argmin(weight_size[cands] * spread))])
