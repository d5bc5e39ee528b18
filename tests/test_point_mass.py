"""The point-mass family: its lean env agrees with its dm_control Task; the oracle solves it."""

import numpy as np
import pytest
from grl_bench.tasks import point_mass


@pytest.mark.parametrize("d", point_mass.DIMS)
def test_lean_env_reward_equals_dm_control_task(d: int) -> None:
    env = point_mass.PointMassEnv(d)
    obs, _ = env.reset(seed=1)
    task = point_mass.PointMassTask(random=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs, r, *_ = env.step(rng.uniform(-1, 1, d))
        assert r == pytest.approx(task.get_reward(env.physics), abs=1e-12)
        np.testing.assert_allclose(task.get_observation(env.physics)["to_target"], obs[:d])


@pytest.mark.parametrize("d", point_mass.DIMS)
def test_oracle_reaches_the_target(d: int) -> None:
    env = point_mass.PointMassEnv(d)
    obs, _ = env.reset(seed=d)
    for _ in range(400):
        obs, r, *_ = env.step(point_mass.oracle_policy(obs))
    assert r > 0.99, "the PD oracle sits inside the target zone"


def test_dm_control_environment_runs() -> None:
    env = point_mass.dm_control_environment(4, seed=0)
    ts = env.reset()
    assert set(ts.observation) == {"to_target", "velocity"}
    ts = env.step(np.zeros(4))
    assert 0.0 <= ts.reward <= 1.0


def test_discrete_set_and_primitives() -> None:
    assert point_mass.discrete_actions(2).shape == (9, 2)
    assert point_mass.discrete_actions(8).shape == (17, 8)
    from grl_bench.envs import primitive_vectors

    p = primitive_vectors(4, point_mass.PRIMITIVE_SEED + 4)
    assert p.shape == (16, 4) and np.all(np.abs(p) <= 1)
    np.testing.assert_array_equal(p, primitive_vectors(4, point_mass.PRIMITIVE_SEED + 4)), "fixed seed"
    assert not np.array_equal(p, primitive_vectors(4, 2000 + 4)), "another family's seed, another set"


def test_bad_dimension_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="one of"):
        point_mass.PointMassEnv(3)
