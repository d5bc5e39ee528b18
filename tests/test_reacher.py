"""Tests of the planar N-link reacher family (tasks/reacher.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from grl_bench.tasks import catalog, reacher
from grl_bench.tasks.reacher import ARM_LENGTH, LINKS, TARGET_RADIUS, TARGET_SIZE, ReacherEnv, ReacherTask

import grl_bench


def _forward_kinematics(qpos: np.ndarray) -> np.ndarray:
    """Base positions of the links and the fingertip, (n + 1, 2), from the joint angles."""
    link = ARM_LENGTH / qpos.shape[0]
    phi = np.cumsum(qpos)
    steps = link * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])


def _episode(env: ReacherEnv, seed: int, policy, repeat: int, steps: int = 1000) -> tuple[float, list[float]]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    ret, dists = 0.0, []
    for t in range(steps):
        if t % repeat == 0:
            action = policy(obs, rng)
        obs, reward, terminated, truncated, info = env.step(action)
        assert not terminated and not truncated
        ret += reward
        dists.append(info["distance"])
    return ret, dists


@pytest.mark.parametrize("n", LINKS)
def test_targets_are_reachable_and_starts_random(n: int) -> None:
    env = ReacherEnv(n)
    dm_env = reacher.dm_control_environment(n, seed=0)
    radii, angles = [], []
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        dm_env.reset()
        for target in (env.physics.target(), dm_env.physics.target()):
            radius = float(np.linalg.norm(target))
            assert TARGET_RADIUS[0] - 1e-12 <= radius <= TARGET_RADIUS[1] + 1e-12
            assert radius + TARGET_SIZE <= ARM_LENGTH + 1e-12
        radii.append(float(np.linalg.norm(env.physics.target())))
        angles.append(env.physics.data.qpos.copy())
        np.testing.assert_allclose(obs[3 * n:], env.physics.target() - _forward_kinematics(angles[-1])[-1], atol=1e-12)
    assert np.ptp(radii) > 0.1
    assert np.all(np.ptp(np.array(angles), axis=0) > np.pi)


@pytest.mark.parametrize("n", LINKS)
def test_oracle_reaches_and_holds_the_target(n: int) -> None:
    env = ReacherEnv(n)
    oracle = env.task_info.oracle
    assert oracle is not None
    for repeat in (1, reacher.ACTION_REPEAT):
        for seed in range(4):
            ret, dists = _episode(env, seed, lambda obs, rng: oracle(obs), repeat)
            assert min(dists[:150]) <= TARGET_SIZE, (n, repeat, seed)
            assert max(dists[300:]) <= TARGET_SIZE, (n, repeat, seed)
            assert ret > 950.0
    random_ret, _ = _episode(env, 0, lambda obs, rng: rng.uniform(-1, 1, n), reacher.ACTION_REPEAT)
    assert random_ret < 600.0


@pytest.mark.parametrize("n", LINKS)
def test_lean_env_matches_dm_control_task(n: int) -> None:
    env = ReacherEnv(n)
    obs, _ = env.reset(seed=5)
    dm_env = reacher.dm_control_environment(n, seed=0)
    dm_env.reset()
    physics = dm_env.physics
    with physics.reset_context():
        physics.data.qpos[:] = env.physics.data.qpos
        physics.data.qvel[:] = env.physics.data.qvel
        physics.set_target(env.physics.target())
    task = ReacherTask()
    np.testing.assert_allclose(np.concatenate(list(task.get_observation(physics).values())), obs, atol=1e-12)
    rng = np.random.default_rng(0)
    rewards = []
    for _ in range(300):
        action = rng.uniform(-1, 1, n)
        obs, reward, *_, info = env.step(action)
        time_step = dm_env.step(action)
        # the same state: the lean env's own physics, read through the dm_control Task
        assert reward == pytest.approx(task.get_reward(env.physics), abs=1e-12)
        assert info["distance"] == pytest.approx(env.physics.finger_to_target_dist(), abs=1e-12)
        # and the dm_control Environment stepped in lockstep
        assert reward == pytest.approx(time_step.reward, abs=1e-12)
        np.testing.assert_allclose(np.concatenate(list(time_step.observation.values())), obs, atol=1e-12)
        rewards.append(reward)
    assert np.ptp(rewards) > 0.01


@pytest.mark.parametrize("n", LINKS)
def test_dm_control_environment_runs(n: int) -> None:
    dm_env = reacher.dm_control_environment(n, seed=1)
    assert dm_env.action_spec().shape == (n,)
    time_step = dm_env.reset()
    rng = np.random.default_rng(1)
    steps = 0
    while not time_step.last():
        time_step = dm_env.step(rng.uniform(-1, 1, n))
        assert 0.0 <= time_step.reward <= 1.0
        steps += 1
    assert steps == 1000
    assert sum(v.size for v in time_step.observation.values()) == 3 * n + 2


@pytest.mark.parametrize("n", LINKS)
def test_steps_are_seeded_and_observations_fresh(n: int) -> None:
    envs = [ReacherEnv(n), ReacherEnv(n)]
    obs = [e.reset(seed=11)[0] for e in envs]
    np.testing.assert_array_equal(obs[0], obs[1])
    actions = np.random.default_rng(2).uniform(-1, 1, (50, n))
    previous = obs[0]
    for action in actions:
        out = [e.step(action) for e in envs]
        np.testing.assert_array_equal(out[0][0], out[1][0])
        assert out[0][1] == out[1][1]
        assert not np.shares_memory(out[0][0], previous)
        assert not np.shares_memory(out[0][0], envs[0].physics.data.sensordata)
        previous = out[0][0]
    kept = previous.copy()
    envs[0].step(actions[0])
    np.testing.assert_array_equal(previous, kept)
    assert not np.array_equal(envs[0].reset(seed=12)[0], envs[1].reset(seed=11)[0])


@pytest.mark.parametrize("n", LINKS)
def test_kinematics_and_jacobian_follow_the_state(n: int) -> None:
    env = ReacherEnv(n)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(20):
        obs, *_ = env.step(rng.uniform(-1, 1, n))
    qpos = env.physics.data.qpos.copy()
    names, xpos, xquat = env.body_poses()
    assert names == [f"link{i}" for i in range(n)]
    points = _forward_kinematics(qpos)
    np.testing.assert_allclose(xpos[:, :2], points[:-1], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(xquat, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(env.physics.fingertip(), points[-1], atol=1e-12)
    jac_mj = np.zeros((3, n))
    site = env.physics.model.name2id("fingertip", "site")
    mujoco.mj_jacSite(env.physics.model.ptr, env.physics.data.ptr, jac_mj, None, site)
    np.testing.assert_allclose(reacher.fingertip_jacobian(obs[:n], obs[n:2 * n]), jac_mj[:2], atol=1e-12)


@pytest.mark.parametrize("n", LINKS)
def test_task_info(n: int) -> None:
    info = ReacherEnv(n).task_info
    assert info.obs_scale.shape == (3 * n + 2,) and np.all(info.obs_scale > 0)
    assert info.discrete_actions is not None
    acts = info.discrete_actions
    assert acts.shape == (2 * n + 1, n)
    assert {tuple(a) for a in acts} == {tuple(a) for a in np.vstack([np.zeros(n), np.eye(n), -np.eye(n)])}
    prims = np.array([info.primitives.execute(i) for i in range(len(info.primitives))])
    assert prims.shape == (max(16, 4 * n), n)
    assert np.all(np.abs(prims) <= 1.0) and len({tuple(p) for p in prims}) == len(prims)
    again = ReacherEnv(n).task_info.primitives
    np.testing.assert_array_equal(prims, [again.execute(i) for i in range(len(again))])


def test_render_and_specs() -> None:
    env = ReacherEnv(3, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
    specs = catalog.reacher_specs()
    assert [s.id for s in specs] == [f"grl_bench/Reacher-{n}link-v0" for n in LINKS]
    assert all(s.action_dim == s.kwargs["n"] and s.max_episode_steps == 1000 for s in specs)
    assert all(s.default_action_repeat == reacher.ACTION_REPEAT for s in specs)
    env = grl_bench.make_env("grl_bench/Reacher-5link-v0")
    assert isinstance(env.unwrapped, ReacherEnv) and env.unwrapped.n == 5
    with pytest.raises(ValueError, match="one of"):
        ReacherEnv(4)
