"""What a task's opaque primitive set lets a policy do: the oracle, rounded to the primitives.

    python benchmarks/primitive_ceiling.py --tasks grl_bench/PointMass-d2-v0 grl_bench/PointMass-d8-v0

``learned_embedding`` (Ch. 7a §4) acts with the task's opaque primitives only, so its score is
bounded by what those primitives can do, not by what the box can. This script measures that
reference: at every decision the **rounded oracle** sends the primitive nearest (Euclidean) to the
oracle's action, and the greedy evaluation of the harness (``grl_bench.harness.evaluation.evaluate``
with the task's suite settings: the same starts, episodes, action repeat and step cap as every run's
final evaluation) scores it, normalised by the suite's references over the same starts.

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

from grl_bench.agent import agent_class
from grl_bench.envs import task_info, task_spec
from grl_bench.field.kernel import Array
from grl_bench.harness.evaluation import EVAL_START_SEED, evaluate
from grl_bench.harness.references import normalise, reference_pair
from grl_bench.harness.splits import run_settings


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


def ceiling(task: str, episodes: int | None = None) -> dict[str, float]:
    """The rounded oracle on ``task``, evaluated as a run's final evaluation is (the suite's action
    repeat, episodes and step cap, :func:`grl_bench.harness.splits.run_settings`; ``episodes``
    overrides the episodes): its mean score, its normalised score, the references it is normalised
    by (``reference_random``, ``reference_top``: :func:`grl_bench.harness.references.reference_pair`
    over the same starts) and the number of primitives."""
    env = grl_bench.make_env(task)
    settings = run_settings(task)
    n = settings["eval_episodes"] if episodes is None else episodes
    repeat = settings["action_repeat"] or task_spec(task).default_action_repeat
    policy = RoundedOracle(env)
    score = float(np.mean(evaluate(policy, env, n, repeat, EVAL_START_SEED, settings["max_eval_steps"])["scores"]))
    pair = reference_pair(task, n)
    normalised = normalise(task, score, n)
    return {"primitives": float(len(policy.vectors)), "episodes": float(n), "rounded_oracle": score,
            "rounded_oracle_normalised": float("nan") if normalised is None else normalised,
            "reference_random": float("nan") if pair is None else pair[0],
            "reference_top": float("nan") if pair is None else pair[1]}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", required=True, help="task ids with an oracle and a primitive set")
    ap.add_argument("--episodes", type=int, default=None,
                    help="evaluation episodes (default: the task's suite's, as its runs' final evaluation)")
    args = ap.parse_args(argv)
    if args.episodes is not None and args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    print("| task | primitives | episodes | rounded oracle | reference: random | reference: top | "
          "rounded oracle, normalised |")
    print("|---|---|---|---|---|---|---|")
    for task in args.tasks:
        r = ceiling(task, args.episodes)
        print(f"| {task.split('/')[-1]} | {r['primitives']:.0f} | {r['episodes']:.0f} | {r['rounded_oracle']:.1f} | "
              f"{r['reference_random']:.1f} | {r['reference_top']:.1f} | {r['rounded_oracle_normalised']:.3f} |",
              flush=True)


if __name__ == "__main__":
    main()
