"""The decisions a field agent replays with n-step returns (FieldCritic's replay, rf_q_learning's).

A ring buffer of decisions (z_t, r_t, z_{t+1}, terminal, episode end). The n-step return of
decision j under the current field is

    Σ_{k≤m} γ^k r_{j+k} + γ^{m+1} Q⁺(z_{j+m+1}),      m + 1 ≤ n,

cut at the episode's end (no bootstrap after a terminal; a truncation bootstraps from the last
decision's successor) and at the newest decision stored.
"""

from __future__ import annotations

import numpy as np

from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import Array


class TransitionReplay:
    """A ring buffer of decisions (z_t, r_t, z_{t+1}, terminal, episode end) for n-step replay."""

    def __init__(self, capacity: int, dim: int) -> None:
        self.capacity = capacity
        self.z = np.zeros((capacity, dim))
        self.z_next = np.zeros((capacity, dim))
        self.r = np.zeros(capacity)
        self.terminal = np.zeros(capacity, dtype=bool)
        self.boundary = np.zeros(capacity, dtype=bool)
        self.size = 0
        self.head = 0  # next write position

    def add(self, z: Array, r: float, z_next: Array, terminal: bool, boundary: bool) -> None:
        """Store one decision; ``boundary`` marks the last decision of an episode."""
        h = self.head
        self.z[h], self.r[h], self.z_next[h] = z, r, z_next
        self.terminal[h], self.boundary[h] = terminal, boundary or terminal
        self.head = (h + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def nstep_targets(self, idx: Array, field: ReinforcementField, gamma: float, n: int) -> tuple[Array, Array]:
        """(z_j, Σ_k γ^k r_{j+k} + γ^m Q⁺(z_{j+m})) for each j in ``idx`` (m ≤ n, stops at episode ends)."""
        G, last, boot_w = self.nstep_returns(idx, gamma, n)
        boot = boot_w * field.value(self.z_next[last]) if field.size else boot_w * field.prior_mean
        return self.z[np.asarray(idx, dtype=np.int64).reshape(-1)], G + boot

    def nstep_returns(self, idx: Array, gamma: float, n: int) -> tuple[Array, Array, Array]:
        """The reward part of :meth:`nstep_targets`: (Σ_k γ^k r_{j+k}, the ring position of the
        bootstrap's z_{j+m} (in ``z_next``), its weight γ^m, 0 after a terminal) for each j in ``idx``."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        newest = (self.head - 1) % self.capacity
        pos = (idx[:, None] + np.arange(n)[None, :]) % self.capacity  # (B, n) ring positions
        stop = self.boundary[pos] | (pos == newest)  # boundary includes terminal
        stop[:, -1] = True
        m = np.argmax(stop, axis=1)  # the first stop: the return has m + 1 rewards
        disc = gamma ** np.arange(n)
        G = ((np.arange(n)[None, :] <= m[:, None]) * disc[None, :] * self.r[pos]).sum(1)
        last = pos[np.arange(idx.size), m]
        return G, last, np.where(self.terminal[last], 0.0, gamma ** (m + 1.0))
