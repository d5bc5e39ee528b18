"""The reinforcement field Q⁺ over a particle memory Ω (DESIGN.md §3; seed §2.3–2.4).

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

Rules the paper leaves open, chosen here:

* **Eviction** (memory full): default ``"lru"`` drops the particle least recently
  inserted or associated (stale experience goes first, as in a replay buffer);
  ``"loo"`` drops the particle whose value the rest of the memory predicts best,
  i.e. the smallest leave-one-out residual |α_i| / P_ii (Rasmussen & Williams eq. 5.12),
  the rule of sparse online GPs.
* **MemoryUpdate** (:class:`AssociateOrInsert`): association a_i = k(z, z_i)/σ_f² ∈ (0, 1];
  if max_i a_i ≥ τ every associated particle moves toward the target,
  q_i ← q_i + η a_i δ (δ the TD error at z); otherwise (z, y) is inserted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import scipy.linalg

from grl_bench.kernel import ARDRBFKernel, Array

EvictionName = Literal["lru", "loo"]
EVICTION_RULES: tuple[str, ...] = ("lru", "loo")


class ParticleMemory:
    """Preallocated particle storage: points (N_max × d), values (N_max), last-use stamps."""

    def __init__(self, capacity: int, dim: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        self.capacity = int(capacity)
        self.dim = int(dim)
        self.points = np.zeros((capacity, dim))
        self.values = np.zeros(capacity)
        self.last_used = np.zeros(capacity, dtype=np.int64)
        self.size = 0
        self.clock = 0

    @property
    def Z(self) -> Array:
        """Active particle points, shape (N, d) (a view)."""
        return self.points[: self.size]

    @property
    def q(self) -> Array:
        """Active particle values, shape (N,) (a view)."""
        return self.values[: self.size]

    def touch(self, idx: Array | int) -> None:
        """Stamp particles as used now (for the LRU eviction rule)."""
        self.clock += 1
        self.last_used[idx] = self.clock

    def __len__(self) -> int:
        return self.size


class ReinforcementField:
    """GPR posterior mean over a :class:`ParticleMemory`, with incrementally maintained α.

    Args:
        kernel: the ARD RBF kernel over augmented points z = (φ(s), θ).
        state_dim: length of φ(s); the action dims are z[state_dim:].
        capacity: N_max, the memory's fixed capacity.
        noise_variance: σ_n², in value units (≈0.5 for a [0,1] reward keeps bootstrapping stable).
        prior_mean: m₀ (0 by default: an optimistic m₀ stops exploitation in continuous actions).
        eviction: ``"lru"`` or ``"loo"`` (module docstring).
        refresh_every: rebuild P from a Cholesky factor after this many inserts/removals.
    """

    def __init__(
        self,
        kernel: ARDRBFKernel,
        state_dim: int,
        capacity: int = 1000,
        noise_variance: float = 0.5,
        prior_mean: float = 0.0,
        eviction: EvictionName = "lru",
        refresh_every: int = 1000,
    ) -> None:
        if eviction not in EVICTION_RULES:
            raise ValueError(f"eviction={eviction!r} is not one of {EVICTION_RULES}")
        if noise_variance <= 0:
            raise ValueError(f"noise_variance must be > 0, got {noise_variance}")
        if not 0 <= state_dim < kernel.dim:
            raise ValueError(f"state_dim={state_dim} must be in [0, kernel.dim={kernel.dim})")
        self.kernel = kernel
        self.state_dim = int(state_dim)
        self.noise_variance = float(noise_variance)
        self.prior_mean = float(prior_mean)
        self.eviction: EvictionName = eviction
        self.refresh_every = int(refresh_every)
        self.memory = ParticleMemory(capacity, kernel.dim)
        self._P = np.zeros((capacity, capacity))
        self._alpha = np.zeros(capacity)
        self._changes_since_refresh = 0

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
        """P = (K + σ_n² I)⁻¹, shape (N, N) (a view)."""
        n = self.size
        return self._P[:n, :n]

    def value(self, Z: Array) -> Array:
        """Q⁺(z) for every row of Z, shape (n,)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return np.full(Z.shape[0], self.prior_mean)
        return self.prior_mean + self.kernel(Z, self.memory.Z) @ self.alpha

    def action_gradient(self, Z: Array) -> Array:
        """∇_θ Q⁺(z) = Σ_i α_i ∇_θ k(z, z_i) for every row of Z, shape (n, d_a)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        if self.size == 0:
            return np.zeros((Z.shape[0], self.kernel.dim - self.state_dim))
        return self.kernel.weighted_input_gradient(Z, self.memory.Z, self.alpha, self.action_dims)

    def value_and_action_gradient(self, Z: Array) -> tuple[Array, Array]:
        """(Q⁺(Z), ∇_θ Q⁺(Z)) sharing one Gram block."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        d_a = self.kernel.dim - self.state_dim
        if self.size == 0:
            return np.full(Z.shape[0], self.prior_mean), np.zeros((Z.shape[0], d_a))
        Zm = self.memory.Z
        Kw = self.kernel(Z, Zm) * self.alpha[None, :]
        inv_l2 = np.exp(-2.0 * self.kernel.log_lengthscales[self.action_dims])
        a = self.action_dims
        grad = -(Kw.sum(1)[:, None] * Z[:, a] - Kw @ Zm[:, a]) * inv_l2
        return self.prior_mean + Kw.sum(1), grad

    def posterior_variance(self, Z: Array) -> Array:
        """GP posterior variance k(z,z) − k(z,Z) P k(Z,z) (an exploration bonus)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        prior = self.kernel.diag(Z)
        if self.size == 0:
            return prior
        Kx = self.kernel(Z, self.memory.Z)
        return np.maximum(prior - ((Kx @ self.precision) * Kx).sum(1), 0.0)

    def association(self, z: Array) -> Array:
        """a_i = k(z, z_i)/σ_f² ∈ (0, 1] for every particle, shape (N,)."""
        if self.size == 0:
            return np.zeros(0)
        return self.kernel(np.atleast_2d(z), self.memory.Z)[0] / self.kernel.signal_variance

    # ------------------------------------------------------------------ changes
    def add_to_values(self, idx: Array, dq: Array) -> None:
        """q_J += Δq; α += P[:, J] Δq. O(N |J|), no refactorisation."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        dq = np.asarray(dq, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(dq)):
            raise ValueError(f"value change must be finite, got {dq}")
        n = self.size
        if np.any((idx < 0) | (idx >= n)):
            raise IndexError(f"particle indices {idx} out of range [0, {n})")
        dq = np.broadcast_to(dq, idx.shape)
        np.add.at(self.memory.values, idx, dq)  # repeated indices accumulate, as in P[:, J] Δq
        self._alpha[:n] += self._P[:n, idx] @ dq
        self.memory.touch(idx)

    def set_value(self, j: int, q: float) -> None:
        """q_j ← q (one column of P moves α). O(N)."""
        self.add_to_values(np.array([j]), np.array([q - self.memory.values[j]]))

    def insert(self, z: Array, q: float) -> int:
        """Add the particle (z, q); evict first when full. Returns its index. O(N²)."""
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        if z.shape[0] != self.kernel.dim or not np.all(np.isfinite(z)) or not np.isfinite(q):
            raise ValueError(f"particle must be a finite point of dim {self.kernel.dim} and value, got {z}, {q}")
        if self.size == self.memory.capacity:
            self.remove(self._eviction_index())
        n = self.size
        mem = self.memory
        y = q - self.prior_mean
        if n == 0:
            s = self.kernel.signal_variance + self.noise_variance
            self._P[0, 0] = 1.0 / s
            self._alpha[0] = y / s
        else:
            b = self.kernel(z[None, :], mem.Z)[0]
            P = self._P[:n, :n]
            v = P @ b
            s = self.kernel.signal_variance + self.noise_variance - b @ v  # Schur complement
            if s <= 1e-9 * self.noise_variance:
                mem.points[n], mem.values[n] = z, q
                mem.size += 1
                self.refactor()
                mem.touch(n)
                return n
            r = (y - b @ self.alpha) / s
            P += np.outer(v, v) / s  # block inverse, top-left block
            self._P[n, :n] = -v / s
            self._P[:n, n] = -v / s
            self._P[n, n] = 1.0 / s
            self._alpha[:n] -= v * r
            self._alpha[n] = r
        mem.points[n] = z
        mem.values[n] = q
        mem.size += 1
        mem.touch(n)
        self._count_change()
        return n

    def remove(self, j: int) -> None:
        """Drop particle j (rank-1 downdate of P, then swap with the last slot). O(N²)."""
        n = self.size
        if not 0 <= j < n:
            raise IndexError(f"particle index {j} out of range [0, {n})")
        P = self._P[:n, :n]
        pj = P[:, j].copy()
        pjj = pj[j]
        self._alpha[:n] -= pj * (self._alpha[j] / pjj)
        P -= np.outer(pj, pj) / pjj
        last = n - 1
        if j != last:
            sw = [j, last]
            rev = [last, j]
            self._P[sw, :n] = self._P[rev, :n]
            self._P[:n, sw] = self._P[:n, rev]
            self._alpha[sw] = self._alpha[rev]
            mem = self.memory
            mem.points[sw] = mem.points[rev]
            mem.values[sw] = mem.values[rev]
            mem.last_used[sw] = mem.last_used[rev]
        self.memory.size -= 1
        self._count_change()

    def set_kernel(self, kernel: ARDRBFKernel, noise_variance: float | None = None) -> None:
        """Replace the hyperparameters (after ARD) and refactor once."""
        if kernel.dim != self.kernel.dim:
            raise ValueError(f"kernel dim {kernel.dim} != field dim {self.kernel.dim}")
        self.kernel = kernel
        if noise_variance is not None:
            self.noise_variance = float(noise_variance)
        self.refactor()

    def refactor(self) -> None:
        """Rebuild P and α from a Cholesky factor of K + σ_n² I. O(N³); rare."""
        n = self.size
        self._changes_since_refresh = 0
        if n == 0:
            return
        K = self.kernel(self.memory.Z)
        K[np.diag_indices(n)] += self.noise_variance
        c = scipy.linalg.cho_factor(K, lower=True, check_finite=False)
        P = scipy.linalg.cho_solve(c, np.eye(n), check_finite=False)
        self._P[:n, :n] = 0.5 * (P + P.T)
        self._alpha[:n] = self._P[:n, :n] @ (self.memory.q - self.prior_mean)

    def _count_change(self) -> None:
        self._changes_since_refresh += 1
        if self._changes_since_refresh >= self.refresh_every:
            self.refactor()

    def _eviction_index(self) -> int:
        n = self.size
        if self.eviction == "lru":
            return int(np.argmin(self.memory.last_used[:n]))
        loo = np.abs(self._alpha[:n]) / np.diag(self._P[:n, :n])
        return int(np.argmin(loo))

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, object]:
        """Everything needed to rebuild the field bit-for-bit."""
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
            "clock": m.clock,
            "P": self._P[:n, :n].copy(),
            "alpha": self._alpha[:n].copy(),
            "changes_since_refresh": self._changes_since_refresh,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.kernel = ARDRBFKernel(np.asarray(state["log_lengthscales"]), float(state["log_signal_variance"]))  # type: ignore[arg-type]
        self.noise_variance = float(state["noise_variance"])  # type: ignore[arg-type]
        self.prior_mean = float(state["prior_mean"])  # type: ignore[arg-type]
        pts = np.asarray(state["points"])
        n = pts.shape[0]
        m = self.memory
        m.size = n
        m.points[:n] = pts
        m.values[:n] = np.asarray(state["values"])
        m.last_used[:n] = np.asarray(state["last_used"])
        m.clock = int(state["clock"])  # type: ignore[call-overload]
        self._P[:n, :n] = np.asarray(state["P"])
        self._alpha[:n] = np.asarray(state["alpha"])
        self._changes_since_refresh = int(state["changes_since_refresh"])  # type: ignore[call-overload]


@dataclass
class UpdateReport:
    """What a MemoryUpdate did: ``"insert"`` or ``"associate"`` and the particles touched."""

    kind: str
    indices: Array = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


class MemoryUpdate(Protocol):
    """Strategy Ω ← MemoryUpdate(ω, δ, k, τ, Ω) of the seed (§2.3 step 6)."""

    def __call__(self, field: ReinforcementField, z: Array, target: float, td_error: float) -> UpdateReport:
        """Reinforce the field with particle ω = (z, target) whose TD error is ``td_error``."""
        ...


@dataclass(frozen=True)
class AssociateOrInsert:
    """The default MemoryUpdate (module docstring).

    Attributes:
        tau: association threshold τ ∈ (0, 1]; higher means more inserts (and cost).
        eta: step η ∈ (0, 1] of associated particles toward the target.
    """

    tau: float = 0.6
    eta: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not 0.0 < self.eta <= 1.0:
            raise ValueError(f"eta must be in (0, 1], got {self.eta}")

    def __call__(self, field: ReinforcementField, z: Array, target: float, td_error: float) -> UpdateReport:
        a = field.association(z)
        assoc = np.flatnonzero(a >= self.tau)
        if assoc.size:
            field.add_to_values(assoc, self.eta * a[assoc] * td_error)
            return UpdateReport("associate", assoc)
        j = field.insert(z, target)
        return UpdateReport("insert", np.array([j]))
