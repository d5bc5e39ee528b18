"""How well ``successor_field``'s state features carry the reward, over one training run.

    python benchmarks/successor_reward_fit.py --task grl_bench/PointMass-d8-v0 --steps 30000 --eval-every 6000

Q⁺ = ψᵀw is only as good as the ridge fit r ≈ φ_sfᵀw (agents/successor_field.py): if the state
features do not span the reward, w is the constant feature alone and the greedy policy follows the
noise of ψ. At each greedy evaluation this prints, over the fit's window of (feature state, reward)
pairs: R² of the fit, the mean best activation of a stored state (how well the dictionary covers
the visited states), the centres in use, the mean reward and ‖w‖ without the constant. docs/results.md,
"successor_field at d_a = 8: the features' width", reads it.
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


def reward_fit(critic: Any) -> dict[str, float]:
    """R² of r ≈ f_tᵀw over ``critic``'s reward window, the mean best activation of its states, the
    centres in use, the mean reward and ‖w‖ of the bumps (without the constant and a reward feature;
    an empty window: centres only)."""
    n, K = critic.reward_size, critic.features.count
    out = {"centres": float(K)}
    if n == 0:
        return out
    r = critic.rewards[:n]
    F = critic.transition_features(critic.reward_states[:n], r)  # with r itself when reward_feature
    ss = float(((r - r.mean()) ** 2).sum())
    out["r2"] = 1.0 - float(((r - F @ critic.w) ** 2).sum()) / ss if ss > 0 else float("nan")
    out["best_activation"] = float(F[:, 1 : 1 + K].max(axis=1).mean()) if K else 0.0
    out["mean_reward"] = float(r.mean())
    out["w_norm"] = float(np.linalg.norm(critic.w[1 : critic.features.dim]))  # the bumps' weights
    return out


class RewardFitLog(NullRecorder):
    """A recorder that keeps :func:`reward_fit` at every greedy evaluation."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, float, dict[str, float]]] = []

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float, normalised: float) -> None:
        self.rows.append((env_steps, normalised, reward_fit(agent.critic)))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_run_arguments(ap, steps=30000, agent=False)
    args = ap.parse_args(argv)
    log = RewardFitLog()
    run(run_config(ap, args, agent="successor_field", eval_episodes=5), recorder=log)
    print("| env steps | normalised | R² of the reward fit | best activation | centres | mean r | ‖w‖ |\n"
          "|---|---|---|---|---|---|---|")
    for steps, norm, f in log.rows:
        cells = [f"{f[k]:.3f}" if k in f else "–" for k in ("r2", "best_activation")]
        rest = [f"{f[k]:.3f}" if k in f else "–" for k in ("mean_reward", "w_norm")]
        print(f"| {steps} | {norm:.3f} | {cells[0]} | {cells[1]} | {int(f['centres'])} | {rest[0]} | {rest[1]} |")


if __name__ == "__main__":
    main()
