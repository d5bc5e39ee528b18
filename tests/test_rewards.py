"""The lean envs' scalar tolerance equals dm_control's ``rewards.tolerance``."""

import numpy as np
from dm_control.utils import rewards

from grl_bench.rewards import tolerance_gaussian


def test_tolerance_gaussian_matches_dm_control() -> None:
    rng = np.random.default_rng(0)
    for x in np.concatenate([rng.uniform(-1, 2, 500), [0.0, 0.02, 0.5]]):
        for lower, upper, margin in ((0.0, 0.02, 0.2), (0.1, 0.3, 0.05), (0.0, 0.0, 1.0)):
            want = float(rewards.tolerance(x, bounds=(lower, upper), margin=margin, sigmoid="gaussian"))
            assert abs(tolerance_gaussian(float(x), lower, upper, margin) - want) < 1e-12


def test_tolerance_zero_margin_is_indicator() -> None:
    assert tolerance_gaussian(0.5, 0.0, 1.0, 0.0) == 1.0
    assert tolerance_gaussian(1.5, 0.0, 1.0, 0.0) == 0.0
