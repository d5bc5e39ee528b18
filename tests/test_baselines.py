"""The reference deep-RL agents ``sac`` and ``td3`` (skrl, JAX; agents/deep_rl.py, issue 11).

They beat ``random`` on PointMass-d2 at a fixed seed within a small budget, run through
``grl-bench run`` (with a recording), through ``bench`` with resume, and continue exactly
after save → load. They need the ``baselines`` extra, which ``make test`` (and so CI) installs.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from agent_loop import drive, replay
from bench_scripts import load_script

import grl_bench
from grl_bench.agent import agent_class, agent_names, make_agent
from grl_bench.harness.runner import RunConfig, load_result, run

BASELINES = ("sac", "td3")
TASK = "grl_bench/PointMass-d2-v0"


def test_the_baselines_are_registered() -> None:
    assert set(BASELINES) <= set(agent_names())
    for name in BASELINES:
        assert agent_class(name).__module__ == "grl_bench.agents.deep_rl"


@pytest.mark.parametrize("name", BASELINES)
def test_bad_hyperparameters_name_the_value_and_the_rule(name: str) -> None:
    cls = agent_class(name)
    with pytest.raises(ValueError, match=r"invalid gamma=1\.5 in .*: need 0\.0 <= gamma < 1\.0"):
        cls.Config.build(gamma=1.5)
    with pytest.raises(ValueError, match=r"invalid hidden_sizes='400,x' in .*: need comma-separated"):
        cls.Config.build(hidden_sizes="400,x")


BEATS_RANDOM_STEPS = {"sac": 16000, "td3": 32000}
"""Env steps (evaluated at half and at the end; the runner caps the warm-up at 10 % of the
decisions; greedy evaluations draw nothing from the agent's generator, so they do not change
training). Measured at seed 0 with the default configurations, evaluated every 4000 env steps:
SAC (24k run) 446 at 12k, 758 at 16k, 902 at 20k; TD3 (32k run) 366 at 12k, 134 at 16k,
833 at 20k, 895 at 32k — its deterministic policy sits in a corner of the box (51–157) before
it learns (random 222, threshold 293, oracle 936)."""


@pytest.mark.parametrize("name", BASELINES)
def test_beats_random_on_point_mass_d2(name: str) -> None:
    """As tests/test_agents.py for the field agents: the best greedy evaluation's mean return
    beats the measured random reference by 10% of the random→oracle gap, at seed 0."""
    from grl_bench.harness.references import load_references

    ref = load_references()[TASK]
    lo, hi = ref["random"]["mean_return"], ref["oracle"]["mean_return"]
    steps = BEATS_RANDOM_STEPS[name]
    res = run(RunConfig(task=TASK, agent=name, seed=0, steps=steps, eval_every=steps // 2, eval_episodes=5))
    best = max(float(np.mean(c.eval_returns)) for c in res.curve[1:])
    assert best > lo + 0.1 * (hi - lo), f"{name}: best eval return {best:.1f}, random {lo:.1f}, oracle {hi:.1f}"


def _numpy_only(x: Any, path: str = "state") -> None:
    """The saved state holds no JAX array (it must unpickle without jax device state)."""
    if isinstance(x, dict):
        for k, v in x.items():
            _numpy_only(v, f"{path}.{k}")
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            _numpy_only(v, f"{path}[{i}]")
    else:
        assert type(x).__module__.split(".")[0] not in ("jax", "jaxlib", "flax"), f"{path} is a {type(x)}"


def _budgeted(name: str, decisions: int, seed: int = 3) -> tuple[Any, Any]:
    """An agent at its default configuration, told a run of ``decisions`` decisions (as the runner does)."""
    env = grl_bench.make_env(TASK)
    agent = make_agent(name, env, seed=seed)
    agent.set_budget(decisions)
    agent.set_action_repeat(2)
    return agent, env


@pytest.mark.parametrize("name", BASELINES)
def test_save_load_continue_is_exact(name: str, tmp_path: Path) -> None:
    """The default configuration, past its first gradient step (one batch, 256 or 100 decisions):
    save to a file, drive on recording every call, load into a copy built with another seed,
    replay the calls: every action (greedy ones too) repeats."""
    agent, env = _budgeted(name, 3000)
    drive(agent, env, agent.learning_starts + 20, seed=11)
    assert agent.gradient_steps_taken == 40
    _numpy_only(agent.state_dict())
    agent.save(tmp_path / "agent.pkl")
    assert pickle.loads((tmp_path / "agent.pkl").read_bytes())["state"]["decisions"] == agent.learning_starts + 20
    log: list[tuple[str, Any, Any]] = []
    drive(agent, env, 24, log, seed=12)
    restored = make_agent(name, grl_bench.make_env(TASK), seed=99)
    restored.load(tmp_path / "agent.pkl")
    replay(restored, log)
    assert restored.gradient_steps_taken == agent.gradient_steps_taken


@pytest.mark.parametrize("name", BASELINES)
def test_the_warm_up_draws_uniform_actions_for_exactly_the_configured_decisions(name: str) -> None:
    """Each warm-up action is the next uniform draw of the agent's generator on the box; the
    first action after it is the policy's. The warm-up is ``random_timesteps`` (5000) decisions,
    capped at ``warmup_fraction`` (10 %) of the run: 120 of a 1200-decision run."""
    assert make_agent(name, grl_bench.make_env(TASK), seed=0).warmup == 5000
    agent, env = _budgeted(name, 1200)
    assert agent.warmup == 120
    lo, hi = agent.info.action_low, agent.info.action_high
    obs, _ = env.reset(seed=0)
    for t in range(agent.warmup + 1):
        twin = np.random.default_rng()
        twin.bit_generator.state = agent.rng.bit_generator.state
        expected = twin.uniform(lo, hi, agent.action_dim)
        a = agent.act(obs)
        assert np.array_equal(a, expected) == (t < agent.warmup), t
        obs, r, term, _, _ = env.step(a)
        agent.update(obs, a, float(r), obs, a, bool(term))


@pytest.mark.parametrize("name", BASELINES)
def test_gradient_steps_are_the_ratio_times_the_decisions_after_the_warm_up(name: str) -> None:
    """skrl's loop draws one batch per gradient step, and the critic's Adam counts its steps: both
    equal ``gradient_steps`` (2) × (decisions − learning_starts), and none before."""
    agent, env = _budgeted(name, 2000)
    cfg = agent.config
    # 10 % of 2000 decisions, but at least one batch (sac 256, td3 100)
    assert cfg.gradient_steps == 2 and agent.learning_starts == {"sac": 256, "td3": 200}[name]
    for extra in (0, 7):
        drive(agent, env, agent.learning_starts + extra - agent.decisions, seed=1)
        expected = cfg.gradient_steps * extra
        assert agent.gradient_steps_taken == expected
        assert int(agent.skrl.critic_1_optimizer.state[0].count) == expected


@pytest.mark.parametrize("reward_sum", [False, True])
def test_reward_sum_stores_the_summed_control_step_reward(reward_sum: bool) -> None:
    """The runner hands over the mean control-step reward r̄ of a decision; with ``reward_sum``
    the replay memory keeps r̄ × action repeat (SimBa's RepeatAction sum), without it r̄."""
    env = grl_bench.make_env(TASK)
    agent = make_agent("sac", env, seed=0, overrides=[f"reward_sum={reward_sum}"])
    agent.set_budget(1000)
    agent.set_action_repeat(4)
    obs, _ = env.reset(seed=0)
    rewards = [0.25, 0.5, 1.0]
    for r in rewards:
        a = agent.act(obs)
        agent.update(obs, a, r, obs, a, False)
    stored = np.asarray(agent.memory.get_tensor_by_name("rewards")).reshape(-1)[: len(rewards)]
    assert np.allclose(stored, np.array(rewards) * (4 if reward_sum else 1))
    with pytest.raises(ValueError, match="action repeat must be a positive integer, got 0"):
        agent.set_action_repeat(0)


def test_sac_reports_its_entropy_coefficient() -> None:
    """``sac``'s update stats carry α: α₀ = 1 until the first gradient step, then the learned
    exp(log α), which the temperature's Adam moves by about its step (3·10⁻⁴) per gradient step."""
    agent, env = _budgeted("sac", 2000)
    obs, _ = env.reset(seed=0)
    alphas = []
    for _ in range(agent.learning_starts + 10):
        a = agent.act(obs)
        nxt, r, term, _, _ = env.step(a)
        alphas.append(agent.update(obs, a, float(r), nxt, a, bool(term))["alpha"])
        obs = nxt
    assert alphas[: agent.learning_starts - 1] == [1.0] * (agent.learning_starts - 1)
    moved = np.log(alphas[-1])
    assert alphas[-1] == float(np.exp(np.asarray(agent.skrl.log_entropy_coefficient.value)).reshape(-1)[0])
    assert 0 < abs(moved) <= 2 * 11 * 2 * 3e-4, moved


@pytest.mark.parametrize("name", BASELINES)
def test_the_seed_determines_the_initial_policy(name: str) -> None:
    """Initial weights and warm-up draws come from the seed (no gradient step yet: 30 < 100 decisions)."""
    def actions(seed: int) -> list[np.ndarray]:
        env = grl_bench.make_env(TASK)
        log: list[tuple[str, Any, Any]] = []
        drive(make_agent(name, env, seed=seed), env, 30, log, seed=0)
        return [r for kind, _, r in log if kind == "act"]

    a, b, c = actions(5), actions(5), actions(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not any(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_grl_bench_run_writes_a_result_and_a_recording(tmp_path: Path) -> None:
    """``grl-bench run --record`` with sac: the field views are skipped, the rollout is recorded."""
    from rerun.chunk import RrdReader

    from grl_bench.cli import main

    rrd = tmp_path / "x.rrd"
    code = main(["run", "--task", TASK, "--agent", "sac", "--steps", "800", "--eval-every", "400",
                 "--eval-episodes", "1", "--out", str(tmp_path), "--record", str(rrd), "--no-progress"])
    assert code == 0
    res = load_result(tmp_path / "grl_bench_PointMass-d2-v0__sac__s0.json")
    assert res.env_steps == 800 and res.decisions == 100 and res.particles == 0
    assert res.config.agent == "sac" and np.isfinite(res.final.mean_score)
    paths = {c.entity_path.lstrip("/") for c in RrdReader(rrd).stream() if not c.is_static}
    assert "world/bodies/mass0" in paths, sorted(paths)
    assert not any(p.startswith(("action/heatmap", "action/particles", "arena/value")) for p in paths)


def test_bench_runs_and_resumes(tmp_path: Path) -> None:
    from grl_bench.harness.bench import execute, plan, result_path

    cfgs = plan("smoke", families=["point_mass"], agents=list(BASELINES), seeds=[0], steps=400)
    assert [c.agent for c in cfgs] == list(BASELINES)
    assert execute(cfgs, tmp_path, workers=1, progress=False) == {"done": 2, "skipped": 0, "failed": 0}
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")}
    assert execute(cfgs, tmp_path, workers=1, progress=False) == {"done": 0, "skipped": 2, "failed": 0}
    assert stamps == {p: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")}
    for cfg in cfgs:
        assert load_result(result_path(tmp_path, cfg)).env_steps == 400


def test_calibration_plan_and_rule() -> None:
    """benchmarks/calibrate.py: the planned runs, the middle d_a per family and the budget rule (no runs)."""
    cal = load_script("calibrate")
    cfgs = cal.plan_runs(cal.own_ids(), [0, 1, 2], [0], list(cal.BUDGETS))
    assert len(cfgs) == 3 * len(cal.own_ids()) and not any(t.startswith("dm_control/") for t in cal.own_ids())
    assert {(c.seed, c.steps) for c in cfgs} == {(0, 300_000), (1, 100_000), (2, 100_000)}
    assert all(c.agent == "sac" and c.eval_every == 10_000 for c in cfgs)
    assert [cal.middle_task(f) for f in ("point_mass", "reacher", "navigation")] == [
        "grl_bench/PointMass-d8-v0", "grl_bench/Reacher-5link-v0", "grl_bench/Navigation-Waypoints4-v0"]
    table = {"grl_bench/PointMass-d8-v0": {10_000: {0: 0.1}, 30_000: {0: 0.5, 1: 0.6}, 100_000: {0: 0.9, 1: 0.6}},
             "grl_bench/Reacher-5link-v0": {100_000: {0: 0.2}}}
    rule = cal.apply_rule(table, list(cal.BUDGETS))
    assert rule["point_mass"].startswith("100k") and rule["reacher"].startswith("> 100k")
    assert rule["navigation"].startswith("not run")
    assert "| PointMass-d8 | 8 | 0.10 | 0.55 (0.50, 0.60) | 0.75 (0.90, 0.60) |  |" in cal.render_table(
        ["grl_bench/PointMass-d8-v0"], table, list(cal.BUDGETS))
