"""The greedy mean against the sampled actions of a Gaussian-actor agent on Pendulum-v1 (README).

    python greedy_vs_sampled_probe.py AGENT [STEPS]

Trains AGENT as in the README (seed 0, 5 evaluation episodes every 5k env steps; STEPS default
20000). After the last evaluation it rolls out, from the 5 evaluation starts, the greedy policy
and the sampled one (``act(obs, greedy=False)``: the training policy, held random actions
included), and prints for each the mean return and the fraction of actions within 5 % of the box
edge. Writes the run's result file into ./results (not committed).
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from grl_bench.envs import make_env
from grl_bench.harness import runner
from grl_bench.harness.evaluation import EVAL_START_SEED

EDGE = 0.95
"""|θ_i| at or above this counts as at the box edge (the box is [-1, 1])."""


class LastEvaluation(runner.NullRecorder):
    """Keeps the agent seen at the run's last evaluation."""

    def __init__(self) -> None:
        self.agent: Any = None

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float, normalised: float) -> None:
        self.agent = agent


def rollouts(agent: Any, greedy: bool, episodes: int = 5) -> tuple[float, float]:
    """(mean return, fraction of action coordinates at the box edge) over ``episodes`` episodes."""
    env = make_env("Pendulum-v1")
    returns, edge = [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_START_SEED + i)
        total, done = 0.0, False
        while not done:
            action = np.asarray(agent.act(obs, greedy=greedy))
            edge.append(float(np.mean(np.abs(action) >= EDGE)))
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns)), float(np.mean(edge))


if __name__ == "__main__":
    agent_name = sys.argv[1]
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
    rec = LastEvaluation()
    runner.run(runner.RunConfig(task="Pendulum-v1", agent=agent_name, seed=0, steps=steps, eval_every=5000,
                                eval_episodes=5), recorder=rec, progress=False)
    for greedy in (True, False):
        ret, at_edge = rollouts(rec.agent, greedy)
        side = "greedy " if greedy else "sampled"
        print(f"{agent_name} {side}: mean return {ret:.0f}, at the box edge {at_edge:.2f}")
