"""External tasks: dm_control suite and Gymnasium Box-action ids through the adapter."""

from __future__ import annotations

import re
import warnings

import gymnasium
import numpy as np
import pytest
from grl_bench.tasks import external
from gymnasium.utils.env_checker import check_env

import grl_bench
from grl_bench.agent import TaskUnsupportedError, make_agent
from grl_bench.envs import TaskInfo, task_info, task_spec

PM = "dm_control/point_mass-easy-v0"
GYM = "Reacher-v5"


def _rollout(env: gymnasium.Env, seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    seen, rewards = [obs], []
    for _ in range(steps):
        obs, r, terminated, truncated, _ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
        seen.append(obs)
        rewards.append(r)
        if terminated or truncated:
            obs, _ = env.reset()
            seen.append(obs)
    return np.array(seen), np.array(rewards)


@pytest.mark.parametrize(("task_id", "obs_dim"), [(PM, 4), (GYM, 10)])
def test_make_env_runs(task_id: str, obs_dim: int) -> None:
    env = grl_bench.make_env(task_id)
    box = env.action_space
    assert isinstance(box, gymnasium.spaces.Box)
    assert box.shape == (2,) and box.dtype == np.float64
    assert np.all(box.low == -1.0) and np.all(box.high == 1.0)
    assert env.observation_space.shape == (obs_dim,)
    obs, _ = env.reset(seed=0)
    prev = obs
    for _ in range(50):
        obs, reward, terminated, truncated, _ = env.step(box.sample())
        assert obs.shape == (obs_dim,) and obs.dtype == np.float64 and np.all(np.isfinite(obs))
        assert obs is not prev and not np.shares_memory(obs, prev)
        assert np.isfinite(reward) and not terminated
        prev = obs
    info = task_info(env)
    assert isinstance(info, TaskInfo) and info.oracle is None and info.score == "return"
    assert info.task_id == task_id, "make_env names the task in its TaskInfo (an adapter's env has no spec)"
    with pytest.raises(TaskUnsupportedError, match=f"task {re.escape(task_id)} has no oracle .*navigation, point_mass"):
        make_agent("oracle", env)
    assert info.obs_scale.shape == (obs_dim,) and np.all(info.obs_scale >= external.OBS_SCALE_FLOOR)
    assert info.discrete_actions is not None and info.discrete_actions.shape == (5, 2)
    assert len(info.primitives) == 16
    assert all(np.all(np.abs(info.primitives.execute(i)) <= 1.0) for i in range(16))
    env.close()


def test_specs() -> None:
    dims = {"dm_control/cheetah-run-v0": 6, "dm_control/walker-walk-v0": 6, "dm_control/walker-run-v0": 6,
            "dm_control/hopper-stand-v0": 4, "dm_control/quadruped-walk-v0": 12}
    for task_id in external.EXTERNAL_IDS:
        spec = task_spec(task_id)
        assert spec.family == "external" and spec.entry_point == "grl_bench.tasks.external:make_external_env"
        assert spec.kwargs == {"source_id": task_id} and spec.action_dim == dims.get(task_id, 2)
        assert spec.tags == ("external", "benchmarking")
    for task_id in ("dm_control/point_mass-easy-v0", "dm_control/reacher-hard-v0", "dm_control/cheetah-run-v0"):
        spec = task_spec(task_id)
        assert (spec.max_episode_steps, spec.default_action_repeat, spec.reference_policy) == (
            1000, 2, "published_max"), task_id
        assert external.reference_return(task_id) == external.PUBLISHED_MAX_SCORE["dm_control"] == 1000
    spec = task_spec(GYM)
    assert (spec.max_episode_steps, spec.default_action_repeat, spec.reference_policy) == (
        50, 1, "reward_threshold")
    assert external.reference_return(GYM) == -3.75
    # found through the entry point, as the suite finds it
    assert grl_bench.envs._external_spec(GYM) == spec


def test_unknown_id_names_valid_ids() -> None:
    for bad in ("NoSuchEnv-v0", "dm_control/point_mass-nosuchtask-v0"):
        assert external.external_spec(bad) is None
        with pytest.raises(KeyError, match=r"unknown task id .*valid ids: .*grl_bench/PointMass-d2-v0"):
            grl_bench.make_env(bad)


def test_non_box_action_space_is_refused() -> None:
    with pytest.raises(ValueError, match=r"'CartPole-v1' has action space Discrete\(2\)"):
        grl_bench.make_env("CartPole-v1")
    with pytest.raises(ValueError, match="no time limit"):
        task_spec("dm_control/lqr-lqr_2_1-v0")


def test_external_ids_not_registered_by_us() -> None:
    grl_bench.make_env(PM).close()
    registered = gymnasium.registry.get(PM)
    assert registered is None or registered.entry_point != "grl_bench.tasks.external:make_external_env"


@pytest.mark.parametrize("task_id", [PM, GYM])
def test_check_env(task_id: str) -> None:
    # check_env runs on the made env (the adapted one an agent sees). Its only warnings are
    # that the env is wrapped and that the observation box is unbounded (as for every
    # MuJoCo env); any other warning fails. Render checks are skipped: they would make the
    # env in every declared render mode, "human" included, which needs a display.
    env = grl_bench.make_env(task_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=r".*is different from the unwrapped version")
        warnings.filterwarnings("ignore", message=r".*Box observation space (minimum|maximum) value is")
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("task_id", [PM, GYM])
def test_seeded_determinism(task_id: str) -> None:
    a = grl_bench.make_env(task_id)
    b = grl_bench.make_env(task_id)
    obs_a, rew_a = _rollout(a, seed=3, steps=120)
    obs_b, rew_b = _rollout(b, seed=3, steps=120)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    assert not np.array_equal(a.reset(seed=4)[0], b.reset(seed=5)[0])
    np.testing.assert_array_equal(task_info(a).obs_scale, external.estimate_obs_scale(task_spec(task_id)))


def test_actions_clipped_and_validated() -> None:
    env = grl_bench.make_env(PM)
    env.reset(seed=1)
    big = env.step(np.array([5.0, -7.0]))[0]
    env.reset(seed=1)
    np.testing.assert_array_equal(big, env.step(np.array([1.0, -1.0]))[0])
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


def test_dm_control_truncates_at_1000() -> None:
    env = grl_bench.make_env(PM)
    env.reset(seed=0)
    for t in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
        assert not terminated and truncated == (t == 1000)


class _BoxEnv(gymnasium.Env):
    """A stand-in source with an asymmetric float32 action box, recording what it is sent."""

    observation_space = gymnasium.spaces.Dict({"b": gymnasium.spaces.Box(-1, 1, (2,)),
                                               "a": gymnasium.spaces.Box(-1, 1, (1,))})
    action_space = gymnasium.spaces.Box(np.array([0.0, -2.0], np.float32), np.array([4.0, 1.0], np.float32))

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        return {"a": np.array([0.5], np.float32), "b": np.array([1.0, -1.0], np.float32)}, {}

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        self.sent = action
        return self.reset()[0], 0.0, False, False, {}


def test_rescale_and_flatten_order() -> None:
    env = external._adapt(gymnasium.wrappers.TimeLimit(_BoxEnv(), 10))
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs, [0.5, 1.0, -1.0])  # Dict keys in sorted order
    assert obs.dtype == np.float64
    for a, expected in (([-1.0, -1.0], [0.0, -2.0]), ([1.0, 1.0], [4.0, 1.0]), ([0.0, 0.0], [2.0, -0.5])):
        env.step(np.array(a))
        np.testing.assert_allclose(env.unwrapped.sent, expected, atol=1e-6)


def test_only_the_settotalmass_warning_is_filtered(caplog: pytest.LogCaptureFixture) -> None:
    """Making cheetah logs dm_control's absl deprecation of ``settotalmass`` once per env; the
    adapter drops that message and no other absl record."""
    import logging

    with caplog.at_level(logging.WARNING, logger="absl"):
        env = grl_bench.make_env("dm_control/cheetah-run-v0")
        env.close()
        logging.getLogger("absl").warning("another absl warning")
    messages = [r.getMessage() for r in caplog.records if r.name == "absl"]
    assert messages == ["another absl warning"]
    assert external.SETTOTALMASS_WARNING.startswith("compiler attribute 'settotalmass'")
