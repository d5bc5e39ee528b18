"""Tests of the ``staged_hybrid`` agent (agents/staged_hybrid.py): Langevin → discovered set → actor-critic."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest
from agent_loop import drive, replay
from grl_bench.agents.staged_hybrid import StagedHybrid, StagedHybridConfig

from grl_bench.agent import make_agent
from grl_bench.envs import make_env
from grl_bench.harness.runner import RunConfig, run


def test_stages_switch_at_the_configured_episode_boundaries() -> None:
    env = make_env("grl_bench/PointMass-d2-v0")
    cfg = StagedHybridConfig.build(discovery_start=2, actor_start=4, k_max=6)
    agent = StagedHybrid(env, cfg, seed=0)
    assert [agent.stage_of(e) for e in range(6)] == [1, 1, 2, 2, 3, 3]
    seen: list[tuple[int, int, str]] = []
    obs, _ = env.reset(seed=0)
    for episode in range(6):
        assert agent.stage == agent.stage_of(episode) and agent.episodes == episode
        for _ in range(25):
            a = agent.act(obs)
            assert np.all((a >= -1.0) & (a <= 1.0))
            source = "langevin" if agent.last_chain is not None else "other"
            if agent.stage == 2:
                assert agent.discovered is not None
                assert any(np.array_equal(a, d) for d in agent.discovered)  # a member of the discovered set
                source = "discovered"
            elif agent.stage == 3:
                u = agent.ledger.lookup(a)
                assert u is not None and np.array_equal(u, agent.ledger.entries[-1][1])  # drawn by the actor
                source = "actor"
            seen.append((episode, agent.stage, source))
            nxt = obs
            for _ in range(8):
                nxt, r, *_ = env.step(a)
            agent.update(obs, a, float(r), nxt, agent.act(nxt), False, False)
            obs = nxt
        agent.end_episode()
        obs, _ = env.reset()
    stages = {ep: st for ep, st, _ in seen}
    assert stages == {0: 1, 1: 1, 2: 2, 3: 2, 4: 3, 5: 3}
    assert {src for ep, _, src in seen if ep < 2} <= {"langevin", "other"}
    assert any(src == "langevin" for ep, _, src in seen if ep < 2)
    assert all(src == "discovered" for ep, _, src in seen if ep in (2, 3))
    assert all(src == "actor" for ep, _, src in seen if ep >= 4)


def test_discovered_actions_are_inside_the_box_and_the_actor_starts_from_them() -> None:
    env = make_env("grl_bench/PointMass-d2-v0")
    cfg = StagedHybridConfig.build(discovery_start=1, actor_start=2, k_max=5, explore_hold_prob=0.5)
    agent = StagedHybrid(env, cfg, seed=1)
    drive(agent, env, 40, episode_decisions=40)  # one episode of stage 1
    assert agent.stage == 2 and agent.particle_count > 5
    D = agent.discovered
    assert D is not None and 1 <= D.shape[0] <= 5 and D.shape[1] == 2
    assert np.all((D >= -1.0) & (D <= 1.0))
    drive(agent, env, 40, episode_decisions=40)  # stage 2, then the actor is fitted at stage 3's start
    assert agent.stage == 3
    field = agent.critic.field
    states = field.memory.Z[:, :agent.obs_dim]
    D = agent.discovered
    Z = np.hstack([np.repeat(states, len(D), axis=0), np.tile(D, (len(states), 1))])
    greedy = D[np.argmax(field.value(Z).reshape(len(states), len(D)), axis=1)]
    untrained = StagedHybrid(env, cfg, seed=1).actor
    err = np.mean((agent.actor.mean(states) - greedy) ** 2)
    assert err < 0.5 * np.mean((untrained.mean(states) - greedy) ** 2)


def test_empty_stages_and_an_empty_memory_are_handled() -> None:
    env = make_env("grl_bench/PointMass-d2-v0")
    agent = StagedHybrid(env, StagedHybridConfig.build(discovery_start=0, actor_start=0), seed=2)
    assert agent.stage == 3 and agent.discovered is not None  # k_max random actions, no particle yet
    assert np.all(np.abs(agent.discovered) <= 1.0)
    assert np.all(np.abs(agent.act(env.reset(seed=0)[0])) <= 1.0)
    with pytest.raises(ValueError, match="actor_start=1"):
        StagedHybridConfig.build(discovery_start=2, actor_start=1)
    with pytest.raises(ValueError, match="init_actor='copy'"):
        StagedHybridConfig.build(init_actor="copy")


def test_save_load_continue_reproduces_the_actions_across_stage_boundaries() -> None:
    # 20-decision episodes: saved in stage 2, continued into stage 3
    env = make_env("grl_bench/PointMass-d2-v0")
    opts = {"discovery_start": 1, "actor_start": 3, "k_max": 4}
    a = make_agent("staged_hybrid", env, seed=3, overrides=opts)
    drive(a, env, 30, seed=11, episode_decisions=20)
    assert a.stage == 2  # type: ignore[attr-defined]
    blob = pickle.dumps(a.state_dict())
    log: list[tuple[str, Any]] = []
    drive(a, env, 50, log, seed=12, episode_decisions=20)
    assert a.stage == 3  # type: ignore[attr-defined]
    b = make_agent("staged_hybrid", make_env("grl_bench/PointMass-d2-v0"), seed=99, overrides=opts)
    b.load_state_dict(pickle.loads(blob))
    replay(b, log)


def test_tiny_run_on_point_mass_passes_through_every_stage() -> None:
    res = run(RunConfig(task="grl_bench/PointMass-d2-v0", agent="staged_hybrid", steps=3000, eval_every=1500,
                        eval_episodes=1, max_eval_steps=200,
                        agent_options={"discovery_start": 1, "actor_start": 2}))
    assert res.episodes == 3 and res.particles > 0
    assert all(np.isfinite(c.mean_score) for c in res.curve)
