"""The runner's SARSA loop for agent tests, and an exact save → load → continue check.

Shared by the per-agent test files (pytest puts tests/ on sys.path, so ``import agent_loop``).
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np

from grl_bench.agent import Agent, make_agent
from grl_bench.envs import make_env


def drive(agent: Agent, env: Any, decisions: int, log: list[tuple[str, Any]] | None = None, seed: int = 0,
          episode_decisions: int = 40, repeat: int = 8) -> None:
    """The runner's SARSA loop with short episodes; records every call to ``agent`` in ``log``."""
    obs, _ = env.reset(seed=seed)

    def act(o: np.ndarray, greedy: bool = False) -> np.ndarray:
        a = agent.act(o, greedy)
        if log is not None:
            log.append(("act", (o.copy(), greedy), a.copy()))
        return a

    action = act(obs)
    for t in range(decisions):
        rs = 0.0
        for _ in range(repeat):
            nxt, r, term, trunc, _ = env.step(action)
            rs += float(r)
        end = (t + 1) % episode_decisions == 0
        next_action = act(nxt)
        args = (obs, action, rs / repeat, nxt, next_action, bool(term), end or bool(term or trunc))
        agent.update(*args)
        if log is not None:
            log.append(("update", args, None))
        if t % 15 == 0:
            act(nxt, True)
        if end:
            agent.end_episode()
            if log is not None:
                log.append(("end_episode", (), None))
            obs, _ = env.reset()
            action = act(obs)
        else:
            obs, action = nxt, next_action


def replay(agent: Agent, log: list[tuple[str, Any]]) -> None:
    """Feed a recorded call log to ``agent`` and check it returns the same actions."""
    for kind, args, result in log:
        if kind == "act":
            np.testing.assert_array_equal(agent.act(*args), result)
        elif kind == "update":
            agent.update(*args)
        else:
            agent.end_episode()


def check_save_load_continues_exactly(name: str, overrides: dict[str, Any], before: int, after: int,
                                      path: Any = None) -> None:
    """Drive an agent, save it (to the file ``path`` with ``Agent.save`` when given, else a pickled
    ``state_dict``), drive on recording every call, then replay the calls on a copy restored
    from it and built with another seed."""
    env = make_env("grl_bench/PointMass-d2-v0")
    a = make_agent(name, env, seed=3, overrides=overrides)
    drive(a, env, before, seed=11)
    if path is not None:
        a.save(path)
    else:
        blob = pickle.dumps(a.state_dict())
    log: list[tuple[str, Any]] = []
    drive(a, env, after, log, seed=12)
    b = make_agent(name, make_env("grl_bench/PointMass-d2-v0"), seed=99, overrides=overrides)
    if path is not None:
        b.load(path)
    else:
        b.load_state_dict(pickle.loads(blob))
    replay(b, log)
