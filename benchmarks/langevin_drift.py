"""Does a Langevin chain feel the field? Drift against noise per step (issue 12, exploration).

One harness run of a Langevin-based agent; at every evaluation after the first, at 50 particle
states of its memory and 8 uniform actions each, it prints the mean per-step drift of the
chain, ε‖∇_θQ⁺‖, the drift a posterior-std bonus of β = 1 would add, ε‖∇_θσ‖, and the norm
of the per-step noise, √(2ελ d_a) (grl_bench.field.langevin, F7). When the drift is far below
the noise, K steps move a chain by a random walk from its uniform start and the action is close
to uniform, whatever the field says. It also prints the spread (std) of Q⁺ over the 8 actions,
in units of λ: how sharp the Boltzmann law exp(Q⁺/λ) itself is.

    python benchmarks/langevin_drift.py --task grl_bench/PointMass-d8-v0 --agent continuous_rf_sarsa \\
        --steps 20000 -o lengthscale_rule=sqrt_dim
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


class DriftProbe(NullRecorder):
    """A runner recorder that measures drift and noise of the agent's Langevin step at each evaluation."""

    def __init__(self, states: int = 50, actions: int = 8, seed: int = 0) -> None:
        self.states, self.actions = states, actions
        self.rng = np.random.default_rng(seed)
        self.rows: list[dict[str, float]] = []

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float, normalised: float) -> None:
        critic, cfg = getattr(agent, "critic", None), getattr(agent.config, "langevin", None)
        if env_steps == 0 or critic is None or cfg is None or critic.field.size == 0:
            return
        f, d_s, d_a = critic.field, critic.state_dim, critic.action_dim
        idx = self.rng.choice(f.size, size=min(self.states, f.size), replace=False)
        g_q, g_s, spread = [], [], []
        for phi in f.memory.Z[idx, :d_s]:
            theta = self.rng.uniform(-1.0, 1.0, (self.actions, d_a))
            q, gq, _, gs = f.value_gradient_and_std(np.hstack([np.tile(phi, (self.actions, 1)), theta]))
            g_q.append(np.linalg.norm(gq, axis=1).mean())
            g_s.append(np.linalg.norm(gs, axis=1).mean())
            spread.append(q.std())
        eps, lam = cfg.step_size, cfg.temperature
        self.rows.append({"env_steps": env_steps, "score": normalised, "particles": f.size,
                          "drift_q": eps * float(np.mean(g_q)), "drift_std": eps * float(np.mean(g_s)),
                          "noise": float(np.sqrt(2 * eps * lam * d_a)),
                          "spread_over_lambda": float(np.mean(spread)) / lam})


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_run_arguments(ap, steps=20000)
    args = ap.parse_args(argv)
    probe = DriftProbe()
    run(run_config(ap, args), recorder=probe)
    if not probe.rows:
        raise SystemExit(f"agent {args.agent!r} has no Langevin step on a particle critic to probe")
    print("| env steps | score | particles | ε‖∇Q⁺‖ per step | ε‖∇σ‖ per step (β = 1) | noise √(2ελd_a) per step "
          "| std of Q⁺ over actions / λ |")
    print("|---|---|---|---|---|---|---|")
    for r in probe.rows:
        print(f"| {r['env_steps']} | {r['score']:.2f} | {r['particles']} | {r['drift_q']:.4f} | {r['drift_std']:.4f} "
              f"| {r['noise']:.4f} | {r['spread_over_lambda']:.2f} |")


if __name__ == "__main__":
    main()
