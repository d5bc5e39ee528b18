"""MemoryUpdate: how a new particle reinforces the field (docs/design.md §3, eq. F5; Ch. 7a §2.3 step 6).

The chapter calls Ω ← MemoryUpdate(ω, δ, k, τ, Ω) without defining it, so the default here is
*associate or insert* (:class:`AssociateOrInsert`): with association a_i = k(z, z_i)/σ_f² ∈ (0, 1],
if max_i a_i ≥ τ every associated particle moves toward the target,

    q_i ← q_i + η a_i δ        (δ the TD error at z),

otherwise (z, y) is inserted (evicting one particle at capacity, :mod:`grl_bench.field.memory`).
Another rule replaces it by implementing the :class:`MemoryUpdate` protocol.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from grl_bench.field.kernel import Array
from grl_bench.field.reinforcement_field import ReinforcementField


@dataclass
class UpdateReport:
    """What a MemoryUpdate did: ``"insert"``, ``"associate"`` or ``"project"``, and the particles touched."""

    kind: str
    indices: Array = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


class MemoryUpdate(Protocol):
    """Strategy Ω ← MemoryUpdate(ω, δ, k, τ, Ω) of the chapter (§2.3 step 6)."""

    def __call__(self, field: ReinforcementField, z: Array, target: float, td_error: float,
                 association: Array | None = None) -> UpdateReport:
        """Reinforce the field with particle ω = (z, target) whose TD error is ``td_error``.

        ``association``, when given, is :meth:`ReinforcementField.association` at z, already
        computed by the caller (it saves one kernel row per update).
        """
        ...


@dataclass(frozen=True)
class AssociateOrInsert:
    """The default MemoryUpdate (module docstring).

    With ``novelty`` ν > 0 a point that associates with no particle is inserted only if it is
    *novel* (the approximate-linear-dependence test of sparse online GPs, Engel et al.'s GPTD,
    here on the posterior variance that includes the noise): σ²(z)/σ_f² = 1 − k(z)ᵀP k(z)/σ_f² > ν.
    Otherwise the memory already spans z, and the update is *projected* onto the particles: the
    smallest value change Δq with Q⁺(z) moving by exactly η δ, Δq = η δ s/‖s‖², s = P k(z)
    = ∂Q⁺(z)/∂q (kind ``"project"``; no insert, no eviction).

    Attributes:
        tau: association threshold τ ∈ (0, 1]; higher means more inserts (and cost).
        eta: step η ∈ (0, 1] of associated particles toward the target.
        novelty: ν ∈ [0, 1), the novelty threshold of an insert (0: every unassociated point).
    """

    tau: float = 0.6
    eta: float = 0.5
    novelty: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not 0.0 < self.eta <= 1.0:
            raise ValueError(f"eta must be in (0, 1], got {self.eta}")
        if not 0.0 <= self.novelty < 1.0:
            raise ValueError(f"novelty must be in [0, 1), got {self.novelty}")

    def __call__(self, field: ReinforcementField, z: Array, target: float, td_error: float,
                 association: Array | None = None) -> UpdateReport:
        a = field.association(z) if association is None else association
        assoc = np.flatnonzero(a >= self.tau)
        if assoc.size:
            field.add_to_values(assoc, self.eta * a[assoc] * td_error)
            return UpdateReport("associate", assoc)
        if self.novelty > 0.0 and field.size:
            k = a * field.kernel.signal_variance
            s = field.precision_matvec(k)
            if 1.0 - (k @ s) / field.kernel.signal_variance <= self.novelty:
                idx = np.arange(field.size)
                field.add_to_values(idx, (self.eta * td_error / (s @ s)) * s)
                return UpdateReport("project", idx)
        j = field.insert(z, target)
        return UpdateReport("insert", np.array([j]))
