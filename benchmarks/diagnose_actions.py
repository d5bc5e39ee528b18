"""What an agent's actions do over training: a first look when a policy ends below random.

    python benchmarks/diagnose_actions.py --task grl_bench/PointMass-d8-v0 --agent staged_hybrid --steps 40000

Runs one training run (``grl_bench.harness.runner.run``) with a recorder that keeps every
``--every``-th decision's action and the agent's update stats, then prints the greedy
evaluations and, per eighth of the run, the mean |θ|, the fraction of action coordinates
within 5 % of the box edge (saturated), the mean action and the last update's stats (TD
error, particles, memory horizon, stage). A policy whose saturation grows while its
evaluations fall, with a TD error near 0, drifts on noise: the critic has nothing to say.
On a MuJoCo task it also prints the fraction of the limited slide and hinge joints within 5 % of
an end of their range (:func:`joints_at_limit`): a policy of small but biased actions does not
saturate, yet it can hold the bodies against their stops.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import grl_bench  # noqa: F401  (before numpy: its numeric defaults apply only then, docs/design.md §8)

# isort: split
import numpy as np

from grl_bench.harness.runner import NullRecorder, run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from probe import add_run_arguments, run_config  # noqa: E402  (a sibling module, not a package)

SLIDE_OR_HINGE = (2, 3)
"""MuJoCo's mjJNT_SLIDE and mjJNT_HINGE: the joints with one coordinate and a range."""


def joints_at_limit(env: Any, margin: float = 0.05) -> float | None:
    """The fraction of ``env``'s limited slide and hinge joints within ``margin`` of their range
    (of its width) from either end; None when the env has no MuJoCo physics or no such joint."""
    physics = getattr(env.unwrapped, "physics", None)
    if physics is None:
        return None
    m = physics.model
    use = np.asarray(m.jnt_limited, dtype=bool) & np.isin(m.jnt_type, SLIDE_OR_HINGE)
    if not use.any():
        return None
    lo, hi = np.asarray(m.jnt_range)[use].T
    q = np.asarray(physics.data.qpos)[np.asarray(m.jnt_qposadr)[use]]
    tol = margin * (hi - lo)
    return float(((q <= lo + tol) | (q >= hi - tol)).mean())


class ActionLog(NullRecorder):
    """A recorder (the runner's hooks) that keeps sampled actions and update stats."""

    def __init__(self, every: int) -> None:
        self.every = every
        self.rows: list[tuple[int, np.ndarray, dict[str, Any]]] = []

    def on_decision(self, env_steps: int, decisions: int, env: Any, agent: Any, obs: Any, action: Any,
                    stats: dict[str, Any] | None) -> None:
        if decisions % self.every == 0:
            self.rows.append((env_steps, np.asarray(action, dtype=float).copy(), dict(stats or {}),
                              joints_at_limit(env)))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_run_arguments(ap, steps=40000)
    ap.add_argument("--every", type=int, default=50, help="keep every n-th decision")
    args = ap.parse_args(argv)
    log = ActionLog(args.every)
    res = run(run_config(ap, args, eval_episodes=3), recorder=log)
    print("greedy evaluations (env steps: mean return):",
          ", ".join(f"{c.env_steps}: {np.mean(c.eval_returns):.1f}" for c in res.curve))
    print("| from env step | mean abs(θ) | saturated | joints at a limit | mean θ | last stats |\n"
          "|---|---|---|---|---|---|")
    for idx in np.array_split(np.arange(len(log.rows)), min(8, len(log.rows))):
        chunk = [log.rows[i] for i in idx]
        acts = np.array([r[1] for r in chunk])
        stats = {k: round(float(v), 3) for k, v in chunk[-1][2].items() if np.isscalar(v)}
        limits = [r[3] for r in chunk if r[3] is not None]
        at_limit = f"{np.mean(limits):.2f}" if limits else "–"
        print(f"| {chunk[0][0]} | {np.abs(acts).mean():.2f} | {(np.abs(acts) > 0.95).mean():.2f} | {at_limit} | "
              f"{np.round(acts.mean(0), 2).tolist()} | {stats} |")


if __name__ == "__main__":
    main()
