"""The lean envs' scalar tolerance equals dm_control's ``rewards.tolerance``."""

import numpy as np
import pytest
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


def test_the_tasks_reward_functions_are_dm_control_tolerance() -> None:
    """Each family's one reward function (called by its dm_control Task and its lean env) is
    dm_control's ``rewards.tolerance`` of the family's distance."""
    from grl_bench.tasks import navigation, point_mass, reacher

    rng = np.random.default_rng(1)
    for d in point_mass.DIMS:
        for v in rng.uniform(-0.3, 0.3, (50, d)) * rng.uniform(0, 1, (50, 1)) ** 3:
            r, dist = point_mass.reward(v)
            assert dist == pytest.approx(np.linalg.norm(v) / np.sqrt(d / 2), rel=1e-12)
            want = rewards.tolerance(dist, bounds=(0, point_mass.TARGET_SIZE), margin=point_mass.MARGIN)
            assert r == pytest.approx(float(want), abs=1e-12)
    for dx, dy in rng.uniform(-0.3, 0.3, (200, 2)) * rng.uniform(0, 1, (200, 1)) ** 3:
        r, dist = reacher.reward(dx, dy)
        want = rewards.tolerance(np.hypot(dx, dy), bounds=(0, reacher.TARGET_SIZE), margin=reacher.MARGIN)
        assert r == pytest.approx(float(want), abs=1e-12) and dist == pytest.approx(np.hypot(dx, dy), rel=1e-12)
    field = navigation.geodesic_field()
    for x, y in rng.uniform(-0.95, 0.95, (200, 2)):
        r, g = navigation.reward(x, y, field)
        assert g == field.distance(x, y)
        want = np.mean([rewards.tolerance(g, bounds=(0.0, 0.0), margin=m, sigmoid="gaussian",
                                          value_at_margin=navigation.REWARD_VALUE_AT_MARGIN)
                        for m in navigation.REWARD_MARGINS])
        assert r == pytest.approx(float(want), abs=1e-12)
