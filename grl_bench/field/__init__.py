"""The field mathematics (docs/design.md §3), one concept a module:

- :mod:`.kernel`: the ARD RBF, additive-action and state-baseline kernels;
- :mod:`.memory`: the particle memory Ω and its eviction rules;
- :mod:`.reinforcement_field`: the reinforcement field Q⁺ (the GP posterior mean over Ω), and
  :mod:`.posterior` its posterior variance and the variance's cheap bounds;
- :mod:`.additive_field`, :mod:`.state_baseline_field`: the field on the other two kernels;
- :mod:`.memory_update`: MemoryUpdate, how a new particle reinforces the field;
- :mod:`.ard` (the ARD fit), :mod:`.langevin` (the Langevin / MALA sampler), :mod:`.maximise` (the
  field maximiser), :mod:`.scale` (the field's data-driven state scale).

Imports nothing of ``grl_bench.parts`` or ``grl_bench.harness``. The field's own names and the
kernel's are handed on here (``from grl_bench.field import ReinforcementField``); the field modules
are loaded on first use, so that ``import grl_bench`` (envs → ``field.kernel``) stays free of scipy.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

from grl_bench.field.kernel import AdditiveActionKernel, ARDRBFKernel, Array, StateBaselineKernel

if TYPE_CHECKING:
    from grl_bench.field.additive_field import AdditiveActionField
    from grl_bench.field.memory import EVICTION_RULES, ParticleMemory
    from grl_bench.field.memory_update import AssociateOrInsert, MemoryUpdate, UpdateReport
    from grl_bench.field.reinforcement_field import ReinforcementField
    from grl_bench.field.state_baseline_field import StateBaselineField

__all__ = ["ARDRBFKernel", "AdditiveActionField", "AdditiveActionKernel", "Array", "EVICTION_RULES",
           "AssociateOrInsert", "MemoryUpdate", "ParticleMemory", "ReinforcementField", "StateBaselineField",
           "StateBaselineKernel", "UpdateReport"]

_LAZY: dict[str, str] = {
    "EVICTION_RULES": "memory",
    "ParticleMemory": "memory",
    "ReinforcementField": "reinforcement_field",
    "AdditiveActionField": "additive_field",
    "StateBaselineField": "state_baseline_field",
    "AssociateOrInsert": "memory_update",
    "MemoryUpdate": "memory_update",
    "UpdateReport": "memory_update",
}
"""Name → the module of this package that defines it, imported on first use."""


def __getattr__(name: str) -> object:
    """The names of :data:`_LAZY`, each imported from its module on first use."""
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
