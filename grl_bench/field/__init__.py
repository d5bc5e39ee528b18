"""The field mathematics (docs/design.md §3): the ARD RBF kernel and the additive-action kernel (:mod:`.kernel`), the
reinforcement field over its particle memory (:mod:`.core`), the ARD fit (:mod:`.ard`), the
Langevin / MALA sampler (:mod:`.langevin`) and the field maximiser (:mod:`.maximise`).

Imports nothing of ``grl_bench.parts`` or ``grl_bench.harness``. The field's own names and the
kernel's are handed on here (``from grl_bench.field import ReinforcementField``); ``core`` is
loaded on first use, so that ``import grl_bench`` (envs → ``field.kernel``) stays free of scipy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from grl_bench.field.kernel import AdditiveActionKernel, ARDRBFKernel, Array, StateBaselineKernel

if TYPE_CHECKING:
    from grl_bench.field.core import (
        EVICTION_RULES,
        AdditiveActionField,
        AssociateOrInsert,
        MemoryUpdate,
        ParticleMemory,
        ReinforcementField,
        StateBaselineField,
        UpdateReport,
    )

__all__ = ["ARDRBFKernel", "AdditiveActionField", "AdditiveActionKernel", "Array", "EVICTION_RULES",
           "AssociateOrInsert", "MemoryUpdate", "ParticleMemory", "ReinforcementField", "StateBaselineField",
           "StateBaselineKernel", "UpdateReport"]

_CORE = frozenset(__all__) - {"ARDRBFKernel", "AdditiveActionKernel", "Array", "StateBaselineKernel"}


def __getattr__(name: str) -> object:
    """The names of :mod:`grl_bench.field.core`, imported on first use."""
    if name in _CORE:
        from grl_bench.field import core

        return getattr(core, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
