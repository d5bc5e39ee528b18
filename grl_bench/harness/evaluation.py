"""Greedy evaluation: what the runner's learning curve and the measured references share.

* :func:`evaluate` plays greedy episodes; episode i resets with seed ``seed + i``. The runner
  and the reference measurement both pass :data:`EVAL_START_SEED`, so episode i of every
  evaluation of every run (any run seed) and of every reference measurement starts from the same
  state: **the fixed evaluation starts**. Scores of two runs then differ by what the agents do, not
  by where their episodes began, and the random reference is measured on the episodes it
  normalises. The agent's generator is restored afterwards, so evaluating never changes training.
* :func:`episode_score` is the return, or SPL for navigation (S · ℓ / max(p, ℓ) from the
  env's ``info``).
* :func:`checked_action` turns an agent's action into a float64 vector, or a ValueError
  naming the agent and the bad value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grl_bench.agent import Agent
from grl_bench.envs import task_info

EVAL_START_SEED = 1_000_003
"""Reset seed of evaluation episode 0 (episode i: this + i), the same for every run and reference."""


def episode_score(kind: str, episode_return: float, info: dict[str, Any]) -> float:
    """The per-episode score: the return, or SPL for ``kind == "spl"``."""
    if kind != "spl":
        return episode_return
    success = bool(info.get("is_success", False))
    shortest = float(info.get("shortest_path_length", 0.0))
    taken = float(info.get("path_length", 0.0))
    return float(success) * shortest / max(taken, shortest, 1e-12)


def checked_action(agent: Agent[Any], action: np.ndarray, low: float, high: float) -> np.ndarray:
    """The agent's action as float64, or a ValueError naming the agent and the bad value."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (agent.action_dim,) or not np.all(np.isfinite(a)):
        raise ValueError(f"agent {agent.name!r} returned action {a!r}; "
                         f"need a finite vector of shape ({agent.action_dim},)")
    if np.any(a < low - 1e-9) or np.any(a > high + 1e-9):
        raise ValueError(f"agent {agent.name!r} returned action {a!r} outside the box [{low}, {high}]")
    return a


def evaluate(agent: Agent[Any], env: Any, episodes: int, action_repeat: int, seed: int,
             max_steps: int | None = None) -> dict[str, list[float]]:
    """Greedy episodes on ``env``; returns per-episode returns, scores and successes."""
    kind = task_info(env).score
    returns: list[float] = []
    scores: list[float] = []
    successes: list[float] = []
    # evaluation must not perturb training: restore the agent's generator afterwards
    rng_state = agent.rng.bit_generator.state
    try:
        _evaluate_episodes(agent, env, episodes, action_repeat, seed, max_steps, kind, returns, scores, successes)
    finally:
        agent.rng.bit_generator.state = rng_state
    return {"returns": returns, "scores": scores, "successes": successes}


def _evaluate_episodes(agent: Agent[Any], env: Any, episodes: int, action_repeat: int, seed: int,
                       max_steps: int | None, kind: str, returns: list[float], scores: list[float],
                       successes: list[float]) -> None:
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        ret, steps, done = 0.0, 0, False
        while not done:
            a = checked_action(agent, agent.act(obs, greedy=True), agent.info.action_low, agent.info.action_high)
            for _ in range(action_repeat):
                obs, r, term, trunc, info = env.step(a)
                ret += float(r)
                steps += 1
                done = term or trunc or (max_steps is not None and steps >= max_steps)
                if done:
                    break
        returns.append(ret)
        scores.append(episode_score(kind, ret, info))
        successes.append(float(bool(info.get("is_success", False))))
