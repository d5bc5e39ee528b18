"""Is the reward's scale why an agent stays near random on Pendulum-v1? (this folder's README)

    python reward_scale_probe.py AGENT

One run as in the README (20k env steps, seed 0, 5 evaluation episodes every 5k), with the reward
of the training and the evaluation env divided by PENDULUM_RANGE, so it lies in [-1, 0] like the
[0, 1] rewards the field defaults were set for. Prints the greedy curve multiplied back to the task's
return and the particle count; it writes the run's result file into ./results (not committed).
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium

from grl_bench.harness import runner

PENDULUM_RANGE = 16.2736044
"""Pendulum-v1's reward range per step: -(π² + 0.1·8² + 0.001·2²) to 0."""


def scaled_env(task_id: str, seed: int | None = None, **kwargs: Any) -> gymnasium.Env:
    """The runner's env with the reward divided by PENDULUM_RANGE."""
    env = make_env(task_id, seed=seed, **kwargs)
    return gymnasium.wrappers.TransformReward(env, lambda r: r / PENDULUM_RANGE)


make_env = runner.make_env
runner.make_env = scaled_env  # the runner builds both the training and the evaluation env with it

if __name__ == "__main__":
    agent = sys.argv[1]
    res = runner.run(runner.RunConfig(task="Pendulum-v1", agent=agent, seed=0, steps=20000, eval_every=5000,
                                      eval_episodes=5), progress=False)
    print(agent, [round(p.mean_score * PENDULUM_RANGE) for p in res.curve], res.particles)
