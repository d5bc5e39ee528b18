"""What a task's opaque primitive set lets a policy do: the oracle, rounded to the primitives.

    python benchmarks/primitive_ceiling.py --tasks grl_bench/PointMass-d2-v0 grl_bench/PointMass-d8-v0

``learned_embedding`` (Ch. 7a §4) acts with the task's opaque primitives only, so its score is
bounded by what those primitives can do, not by what the box can. This script measures that
reference: at every decision the **rounded oracle** sends the primitive nearest (Euclidean) to the
oracle's action, and the greedy evaluation of the harness (``grl_bench.harness.evaluation.evaluate``:
the same starts, episodes and action repeat as every run's final evaluation) scores it beside
``oracle`` and ``random``, normalised by the suite's references.

It is a reference, not an upper bound: a policy that plans a sequence of primitives could beat the
rounding of the oracle's one-step action. A learner far below it is short of the primitive set's
reach; a learner near it is held back by the set, not by its learning.
"""

from __future__ import annotations

import argparse
from typing import Any

import grl_bench  # noqa: F401  (before numpy: its numeric defaults apply only then, docs/design.md §8)

# isort: split
import numpy as np

from grl_bench.agent import Agent, agent_class, make_agent
from grl_bench.envs import task_info, task_spec
from grl_bench.field.kernel import Array
from grl_bench.harness.evaluation import EVAL_START_SEED, evaluate
from grl_bench.harness.references import normalise


def primitive_vectors_of(env: Any) -> Array:
    """The env's primitive vectors, read through the set's opaque ``execute``."""
    prims = task_info(env).primitives
    return np.array([prims.execute(i) for i in range(len(prims))])


class RoundedOracle(agent_class("oracle")):  # type: ignore[misc]  (the registered oracle's class)
    """The task's oracle with each action replaced by the nearest vector of its primitive set."""

    name = "rounded_oracle"

    def __init__(self, env: Any, seed: int = 0) -> None:
        super().__init__(env, seed=seed)
        self.vectors = primitive_vectors_of(env)

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """The primitive nearest to the oracle's action at ``obs``."""
        a = super().act(obs, greedy)
        return self.vectors[int(np.argmin(((self.vectors - a) ** 2).sum(1)))]


def ceiling(task: str, episodes: int) -> dict[str, float]:
    """Mean score and normalised score of oracle, rounded oracle and random on ``task``'s
    evaluation starts, plus the number of primitives."""
    env = grl_bench.make_env(task)
    repeat = task_spec(task).default_action_repeat
    policies: dict[str, Agent[Any]] = {"oracle": make_agent("oracle", env), "rounded_oracle": RoundedOracle(env),
                                       "random": make_agent("random", env)}
    out: dict[str, float] = {"primitives": float(len(task_info(env).primitives))}
    for name, policy in policies.items():
        score = float(np.mean(evaluate(policy, env, episodes, repeat, EVAL_START_SEED)["scores"]))
        out[name] = score
        out[f"{name}_normalised"] = float("nan") if (n := normalise(task, score, episodes)) is None else n
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", required=True, help="task ids with an oracle and a primitive set")
    ap.add_argument("--episodes", type=int, default=10, help="evaluation episodes (the suites' final evaluation: 10)")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    print("| task | primitives | oracle | rounded oracle | random | rounded oracle, normalised |")
    print("|---|---|---|---|---|---|")
    for task in args.tasks:
        r = ceiling(task, args.episodes)
        print(f"| {task.split('/')[-1]} | {r['primitives']:.0f} | {r['oracle']:.1f} | {r['rounded_oracle']:.1f} | "
              f"{r['random']:.1f} | {r['rounded_oracle_normalised']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
