"""The particle memory Ω (docs/design.md §3): preallocated storage of the field's particles (z_i, q_i).

The field (:mod:`grl_bench.field.reinforcement_field`) keeps its precision matrix P and its weights
α beside this storage and applies the eviction rule (``"loo"`` reads α and P).

Eviction (memory full; a rule the paper leaves open, chosen here), one of :data:`EVICTION_RULES`:

* ``"lru"`` (default) drops the particle least recently inserted or associated: stale experience
  goes first, as in a replay buffer;
* ``"loo"`` drops the particle whose value the rest of the memory predicts best, the smallest
  leave-one-out residual |α_i| / P_ii (Rasmussen & Williams eq. 5.12), the rule of sparse online GPs;
* ``"project"`` forgets nothing it can keep: the dropped particle's term α_j k(·, z_j) of the field
  is re-expressed on its nearest particles (the KL-optimal deletion of Csató & Opper's sparse online
  GP, restricted to a neighbourhood), and the particle dropped is the one whose removal moves the
  field least by that projection's bound (ReinforcementField.project_out; docs/design.md §3.2);
* ``"redundant"`` drops the same particle as ``"project"`` (the smallest projection bound among the
  particles of smallest |α_j|), by the plain GP downdate: the field becomes the posterior of the
  particles that are left. It needs no diag P, so the iterative field offers it in place of 'loo'.

Measured (benchmarks/memory_turnover.py: visits that drift, capacity 150, 1500 inserts): the mean
error of Q⁺ on the first 300 points after the memory has turned over is 0.75 under 'lru', 0.30
under 'project', 0.12 under 'redundant' and 0.11 under 'loo'. The projection keeps the field's
function but moves the survivors' values, which later fits then carry; the downdate of a
well-predicted particle loses less.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from grl_bench.field.kernel import Array

EvictionName = Literal["lru", "loo", "project", "redundant"]
EVICTION_RULES: tuple[str, ...] = ("lru", "loo", "project", "redundant")
"""The eviction rules of the reinforcement field (module docstring)."""
STRUCTURE_EVICTION_RULES: tuple[str, ...] = ("lru", "loo", "redundant")
"""The rules of the fields that carry more than one value per particle (the dynamics model's and
the successor features' multi-output fields): no 'project' (it would move m values per survivor)."""


class ParticleMemory:
    """Preallocated particle storage: points (N_max × d), values (N_max), last-use stamps, birth stamps,
    and an integer tag per particle. The field moves all of them with their particle and reads only the
    first three: ``born`` is the owner's clock ``now`` at insertion (a learner sets ``now`` to its
    update count; FieldCritic.memory_horizon), ``tags`` is −1 at insertion and free for the learner
    (learned_embedding's primitive of each particle)."""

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
        self.tags = np.full(capacity, -1, dtype=np.int64)
        self.born = np.zeros(capacity, dtype=np.int64)
        self.size = 0
        self.clock = 0
        self.now = 0

    @property
    def Z(self) -> Array:
        """Active particle points, shape (N, d) (a view)."""
        return self.points[: self.size]

    @property
    def q(self) -> Array:
        """Active particle values, shape (N,) (a view)."""
        return self.values[: self.size]

    def fill(self, j: int, z: Array, q: float) -> None:
        """Write a new particle (z, q) into slot j: tag −1, born now (the field keeps its own caches)."""
        self.points[j] = z
        self.values[j] = q
        self.tags[j] = -1
        self.born[j] = self.now

    def move(self, src: int, dst: int) -> None:
        """Copy particle ``src``'s storage into slot ``dst`` (the field moves its own caches)."""
        for buf in (self.points, self.values, self.last_used, self.tags, self.born):
            buf[dst] = buf[src]

    def touch(self, idx: Array | int) -> None:
        """Stamp particles as used now (for the LRU eviction rule)."""
        self.clock += 1
        self.last_used[idx] = self.clock

    def __len__(self) -> int:
        return self.size
