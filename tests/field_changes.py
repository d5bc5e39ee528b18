"""Random changes to a multi-output particle field, for the tests that check its bookkeeping.

Shared by tests/test_agent_rf_dyna.py and tests/test_iterative_multi_output.py (pytest puts tests/ on
sys.path, so ``import field_changes``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def random_changes(f: Any, rng: np.random.Generator, n: int, point_dim: int, outputs: int,
                   settle: bool = False) -> int:
    """``n`` random changes to ``f`` (a MultiOutputField or one of its subclasses): inserts (evicting
    when full) half the time, removals a tenth, value changes of three particles the rest; with
    ``settle``, the field settles after each. Returns the number of evictions made."""
    evictions = 0
    for _ in range(n):
        r = rng.random()
        if f.size < 2 or r < 0.5:
            evictions += f.size == f.capacity
            f.insert(rng.uniform(-1, 1, point_dim), rng.normal(size=outputs))
        elif r < 0.6:
            f.remove(int(rng.integers(f.size)))
        else:
            f.add_to_values(rng.integers(0, f.size, 3), rng.normal(size=(3, outputs)))
        assert f.size <= f.capacity
        if settle:
            f.settle()
    return evictions
