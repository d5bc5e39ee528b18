"""Every agent: runs on one id of each family, save → load → continue is exact, beats random.

Learning *quality* is measured by benchmarks/; here only the property "beats the random
reference at a fixed seed within a small budget" is asserted, on the easy tasks.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from agent_loop import check_save_load_continues_exactly

from grl_bench.agent import TaskUnsupportedError, agent_class, agent_names, make_agent, parse_overrides
from grl_bench.envs import PrimitiveActions, TaskInfo, task_registry, task_spec
from grl_bench.harness.runner import RunConfig, run

BASELINES = ("sac", "td3")  # the reference deep-RL agents: tests/test_baselines.py
LEARNERS = [n for n in agent_names() if n not in ("random", "oracle", *BASELINES)]
FAMILY_IDS = ["grl_bench/PointMass-d2-v0", "grl_bench/Reacher-2link-v0", "grl_bench/Navigation-Polar-v0"]
SMOKE_IDS = [t for t in FAMILY_IDS if t in task_registry()]


@pytest.mark.parametrize("name", agent_names())
def test_config_is_frozen_validated_and_documented(name: str) -> None:
    cls = agent_class(name)
    cfg = cls.Config.build()
    assert dataclasses.is_dataclass(cfg)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.__setattr__("gamma", 0.5)
    assert cls.__module__.startswith("grl_bench.agents.") and (__import__(cls.__module__, fromlist=["_"]).__doc__ or "")
    fields = dataclasses.fields(cfg)
    if fields:
        with pytest.raises(ValueError, match="unknown option"):
            parse_overrides(cls.Config, ["no_such_option=1"])


@pytest.mark.parametrize("name", LEARNERS)
def test_bad_hyperparameters_name_the_value_and_the_rule(name: str) -> None:
    """Every field agent rejects gamma ≥ 1 and a bad eviction rule, naming value and rule/choices."""
    cls = agent_class(name)
    with pytest.raises(ValueError, match=r"invalid gamma=1\.5 in .*: need 0\.0 <= gamma < 1\.0"):
        cls.Config.build(gamma=1.5)
    with pytest.raises(ValueError, match=r"invalid eviction='fifo' in .*: valid choices are 'lru', 'loo'"):
        cls.Config.build(eviction="fifo")


@pytest.mark.parametrize("task_id", SMOKE_IDS)
@pytest.mark.parametrize("name", agent_names())
def test_runs_a_tiny_budget_on_every_family(name: str, task_id: str) -> None:
    res = run(RunConfig(task=task_id, agent=name, seed=0, steps=600, eval_every=600, eval_episodes=1,
                        max_eval_steps=60))
    assert res.env_steps == 600
    assert np.isfinite(res.final.mean_score)
    assert (res.particles > 0) == (name not in ("random", "oracle", *BASELINES)), "field agents store particles"


UNLISTED = "Pendulum-v1"
"""A Gymnasium id no sweep spec lists, through the adapter: d_a = 1, its action box [-2, 2]."""


@pytest.mark.parametrize("name", [n for n in agent_names() if n not in ("oracle", *BASELINES)])
def test_runs_on_a_task_no_spec_lists_with_one_action_dimension(name: str) -> None:
    """The defaults are judged on tasks no issue names: every field agent (and random) runs on an
    unlisted id with d_a = 1 (a one-dimensional Langevin chain, embedding and primitive set)."""
    assert UNLISTED not in task_registry() and task_spec(UNLISTED).action_dim == 1
    res = run(RunConfig(task=UNLISTED, agent=name, seed=0, steps=300, eval_every=300, eval_episodes=1))
    assert res.env_steps == 300 and np.isfinite(res.final.mean_score)
    assert (res.particles > 0) == (name != "random")


class StubEnv(gymnasium.Env):  # type: ignore[type-arg]
    """An env whose TaskInfo lacks what some agents need (no f_A+, one primitive) or whose action
    space is not a Box."""

    def __init__(self, discrete: bool = False) -> None:
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float64)
        self.action_space = (gymnasium.spaces.Discrete(3) if discrete
                             else gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float64))
        self.task_info = TaskInfo(obs_scale=np.ones(2), discrete_actions=None,
                                  primitives=PrimitiveActions(np.zeros((1, 2))), oracle=None, task_id="stub/Task-v0")


@pytest.mark.parametrize(("name", "env", "message"), [
    ("rf_sarsa", StubEnv(), "rf_sarsa needs the task's discrete action set f_A\\+"),
    ("learned_embedding", StubEnv(), "learned_embedding needs at least 2 primitives, the task has 1"),
    ("oracle", StubEnv(), "task stub/Task-v0 has no oracle"),
    ("continuous_rf_sarsa", StubEnv(discrete=True), "continuous_rf_sarsa needs a Box action space, got Discrete"),
])
def test_an_agent_that_cannot_serve_a_task_says_why(name: str, env: gymnasium.Env, message: str) -> None:
    """TaskUnsupportedError (bad input, one CLI line) names what the task lacks."""
    with pytest.raises(TaskUnsupportedError, match=message):
        make_agent(name, env)


@pytest.mark.parametrize("name", LEARNERS)
def test_save_load_continue_gives_the_same_actions(name: str, tmp_path: Path) -> None:
    """Through the agent's file (``save`` → ``load``), after 150 decisions: every later action repeats."""
    check_save_load_continues_exactly(name, {}, 150, 60, tmp_path / "agent.pkl")


BEATS_RANDOM_BUDGET = {"grl_bench/PointMass-d2-v0": 15000, "grl_bench/Navigation-Polar-v0": 3000}
EXPENSIVE = {"continuous_rf_sarsa", "field_policy_gradient", "rf_dyna", "successor_field"}
SHORT_BUDGET = {("grl_bench/PointMass-d2-v0", a): 5000 for a in EXPENSIVE} | {
    ("grl_bench/Navigation-Polar-v0", a): 1500
    for a in EXPENSIVE - {"rf_dyna"} | {"staged_hybrid"}}
"""Agents that spend 3–10× more per decision (a max over θ′, a second GP, a vector field,
MALA steps) get a shorter budget where a scan of their learning curves at seed 0 showed a
clear pass at a third of it (evaluations every 1/6 of the standard budget); the assertion
is the same. rf_dyna on navigation takes the full budget since the field sets its own scale
(issue 22): at seed 0 its best return by 1500 steps was 22.5 against a bar of 23.6, and 38.7 at
3000. learned_embedding too since the budget rule (issue 37): at seed 0 its evaluations read 12.6,
9.5 and 6.8 by 1500 steps against a bar of 24.8, then 66.0 at 2000 and 104.9 at 3000. rf_q_learning
takes the full budgets since issue 39 cut its max to about another field agent's cost; the cut slows
its start on navigation: at seed 0 its evaluations read 5.5, 5.8, 94.2 and 106.3 at 0, 1000, 2000
and 3000 decisions (the old maximiser's 8 × 15 starts and steps: 44.9 by 1500)."""
LONG_BUDGET = {("grl_bench/Navigation-Polar-v0", "rf_sarsa"): 6000}
"""rf_sarsa on navigation (f_A⁺: the 12 clock headings) needs more decisions since the evaluation
runs on the fixed starts of issue 24: at seed 0 its best return by 3000 decisions was 24.0 against
a bar of 24.8, and 115 by 5000 (evaluations every 1000)."""


@pytest.mark.parametrize("task_id", [t for t in BEATS_RANDOM_BUDGET if t in task_registry()])
@pytest.mark.parametrize("name", LEARNERS)
def test_beats_random_at_a_fixed_seed(name: str, task_id: str) -> None:
    """The best greedy evaluation's mean *return* beats the measured random reference by 10% of
    the random→oracle gap (return, not SPL: SPL is 0 until a policy enters the flag)."""
    from grl_bench.harness.references import load_references

    ref = load_references()[task_id]
    lo, hi = ref["random"]["mean_return"], ref["oracle"]["mean_return"]
    steps = SHORT_BUDGET.get((task_id, name), LONG_BUDGET.get((task_id, name), BEATS_RANDOM_BUDGET[task_id]))
    res = run(RunConfig(task=task_id, agent=name, seed=0, steps=steps, eval_every=steps // 3, eval_episodes=5))
    best = max(float(np.mean(c.eval_returns)) for c in res.curve[1:])
    assert best > lo + 0.1 * (hi - lo), f"{name} on {task_id}: best eval return {best:.1f}, random {lo:.1f}"
