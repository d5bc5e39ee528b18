"""The all-tasks test (dm_control's and Gymnasium's discipline): every registered own id."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import grl_bench
from grl_bench.envs import PrimitiveActions, TaskInfo, task_registry

IDS = sorted(task_registry())


def _rollout(env: gymnasium.Env, seed: int, n: int) -> tuple[list[np.ndarray], list[float]]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(float(r))
        if term or trunc:
            obs, _ = env.reset()
            observations.append(obs)
    return observations, rewards


def test_registry_has_every_family() -> None:
    families = {s.family for s in task_registry().values()}
    assert {"point_mass"} <= families
    assert len(IDS) >= 4


@pytest.mark.parametrize("task_id", IDS)
def test_gymnasium_env_checker(task_id: str) -> None:
    env = gymnasium.make(task_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("task_id", IDS)
def test_spec_and_task_info(task_id: str) -> None:
    spec = task_registry()[task_id]
    env = grl_bench.make_env(task_id)
    assert env.action_space.shape == (spec.action_dim,), "d_a as documented"
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    info = env.unwrapped.task_info
    assert isinstance(info, TaskInfo)
    assert info.obs_scale.shape == env.observation_space.shape and np.all(info.obs_scale > 0)
    assert isinstance(info.primitives, PrimitiveActions) and len(info.primitives) >= 2
    for i in range(len(info.primitives)):
        assert env.action_space.contains(np.asarray(info.primitives.execute(i)))
    if info.discrete_actions is not None:
        assert info.discrete_actions.shape[1] == spec.action_dim
        assert np.all(np.abs(info.discrete_actions) <= 1)
    assert info.oracle is not None, "own tasks have an oracle"
    assert env.spec is not None and env.spec.max_episode_steps == spec.max_episode_steps
    assert spec.id.endswith("-v0") and spec.id.startswith("grl_bench/")
    assert task_id in gymnasium.registry
    assert (spec.__class__.__module__ == "grl_bench.envs") and spec.entry_point.startswith("grl_bench.tasks.")
    assert spec.tags, "every id carries tags"
    assert env.unwrapped.__doc__ or type(env.unwrapped).__module__
    doc = __import__(type(env.unwrapped).__module__, fromlist=["_"]).__doc__
    assert doc and "Version history" in doc and "Reward" in doc, "a spec docstring with a version history"


@pytest.mark.parametrize("task_id", IDS)
def test_seeded_determinism_and_fresh_observations(task_id: str) -> None:
    a_obs, a_rew = _rollout(gymnasium.make(task_id), 3, 60)
    b_obs, b_rew = _rollout(gymnasium.make(task_id), 3, 60)
    assert a_rew == b_rew
    for x, y in zip(a_obs, b_obs, strict=True):
        np.testing.assert_array_equal(x, y)
    # not shared buffers: consecutive observations are distinct objects that do not alias
    assert all(not np.shares_memory(a_obs[i], a_obs[i + 1]) for i in range(len(a_obs) - 1))
    # not constant
    assert np.ptp(np.stack(a_obs), axis=0).max() > 0


@pytest.mark.parametrize("task_id", IDS)
def test_reward_in_unit_interval(task_id: str) -> None:
    _, rewards = _rollout(gymnasium.make(task_id), 0, 200)
    assert all(0.0 <= r <= 1.0 for r in rewards)


@pytest.mark.parametrize("task_id", IDS)
def test_randomised_initial_state(task_id: str) -> None:
    env = gymnasium.make(task_id)
    starts = [env.reset(seed=s)[0] for s in range(4)]
    assert any(not np.array_equal(starts[0], s) for s in starts[1:])


def test_gymnasium_convention_of_registration() -> None:
    gymnasium.register_envs(grl_bench)
    env = gymnasium.make("grl_bench/PointMass-d4-v0")
    assert env.action_space.shape == (4,)
    env2 = gymnasium.make("grl_bench:grl_bench/PointMass-d2-v0")
    assert env2.action_space.shape == (2,)


def test_unknown_id_names_valid_choices() -> None:
    with pytest.raises(KeyError, match="PointMass-d2-v0"):
        grl_bench.make_env("grl_bench/PointMass-d3-v0")


def test_catalog_agrees_with_the_env_modules() -> None:
    from grl_bench.tasks import catalog, navigation, point_mass, reacher

    assert catalog.POINT_MASS_DIMS == point_mass.DIMS
    assert catalog.REACHER_LINKS == reacher.LINKS and catalog.REACHER_ACTION_REPEAT == reacher.ACTION_REPEAT
    assert catalog.NAVIGATION_WAYPOINTS == navigation.WAYPOINT_COUNTS
    assert catalog.NAVIGATION_MAX_DECISIONS == navigation.MAX_DECISIONS


@pytest.mark.parametrize("family", ["point_mass", "reacher", "navigation"])
def test_task_and_lean_env_share_one_reward_and_one_start(family: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The dm_control Task and the lean Gymnasium env of a family both call the module's one
    ``initialize_episode`` and one ``reward``: the task is written once."""
    import importlib

    module = importlib.import_module(f"grl_bench.tasks.{family}")
    calls: dict[str, list[str]] = {"initialize_episode": [], "reward": []}
    caller = {"who": ""}
    for name in calls:
        original = getattr(module, name)

        def spy(*args, _name=name, _original=original, **kwargs):  # noqa: ANN002, ANN003, ANN202
            calls[_name].append(caller["who"])
            return _original(*args, **kwargs)

        monkeypatch.setattr(module, name, spy)
    make_lean, make_dm = {
        "point_mass": (lambda: module.PointMassEnv(2), lambda: module.dm_control_environment(2, seed=0)),
        "reacher": (lambda: module.ReacherEnv(2), lambda: module.dm_control_environment(2, seed=0)),
        "navigation": (lambda: module.NavigationEnv("polar"), lambda: module.dm_control_environment("polar", seed=0)),
    }[family]
    caller["who"] = "lean"
    env = make_lean()
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))
    caller["who"] = "dm"
    dm_env = make_dm()
    dm_env.reset()
    dm_env.step(np.zeros(dm_env.action_spec().shape))
    for name, who in calls.items():
        assert {"lean", "dm"} <= set(who), (name, who)
