"""Scalar fast paths of ``dm_control.utils.rewards.tolerance`` for the tasks' reward functions.

dm_control's ``tolerance`` is the definition the task docstrings state; it goes through array
machinery that costs several µs per call, more than a lean MuJoCo step. :func:`tolerance_gaussian`
is the same formula for a scalar and the ``gaussian`` sigmoid, and each task family's one reward
function (called by its dm_control ``Task`` and its lean env alike) uses it;
``tests/test_rewards.py`` checks it, and those reward functions, against dm_control's.
"""

from __future__ import annotations

import math


def tolerance_gaussian(x: float, lower: float, upper: float, margin: float, value_at_margin: float = 0.1) -> float:
    """1 inside [lower, upper]; outside, exp(−½ (d·s)²) with d the distance to the bounds
    divided by ``margin`` and s = √(−2 ln value_at_margin) (dm_control's ``gaussian``)."""
    if lower <= x <= upper:
        return 1.0
    if margin <= 0:
        return 0.0
    d = (lower - x if x < lower else x - upper) / margin
    s = math.sqrt(-2.0 * math.log(value_at_margin))
    return math.exp(-0.5 * (d * s) ** 2)
