"""Does Solution 3's learned embedding learn the primitives' geometry? (issue 12, Solution 3.)

One harness run of ``learned_embedding``; at every evaluation it compares the agent's embedding
f_ψ(i) with the primitives' true action vectors (which the agent never sees; this diagnostic
peeks through ``execute``): the Spearman rank correlation, over all pairs i < j, between the
embedding similarity ⟨f_i, f_j⟩ and −‖a_i − a_j‖. A random embedding has a correlation near 0;
one that has learned which primitives act alike has a clearly positive one. It also prints the
last InfoNCE loss and the normalised score.

    python benchmarks/embedding_geometry.py --task grl_bench/PointMass-d2-v0 --steps 30000
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import grl_bench  # noqa: F401  (before numpy: its numeric defaults apply only then, docs/design.md §8)

# isort: split
import numpy as np
import scipy.stats

from grl_bench.harness.runner import NullRecorder, run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from probe import add_run_arguments, run_config  # noqa: E402  (a sibling module, not a package)


def geometry_correlation(embedding: np.ndarray, vectors: np.ndarray) -> float:
    """Spearman ρ over pairs i < j between ⟨f_i, f_j⟩ and −‖a_i − a_j‖."""
    i, j = np.triu_indices(len(vectors), k=1)
    sim = np.einsum("pd,pd->p", embedding[i], embedding[j])
    close = -np.linalg.norm(vectors[i] - vectors[j], axis=1)
    return float(scipy.stats.spearmanr(sim, close).statistic)


class GeometryProbe(NullRecorder):
    """A runner recorder that scores the agent's embedding against the primitives at each evaluation."""

    def __init__(self) -> None:
        self.rows: list[dict[str, float]] = []

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float, normalised: float) -> None:
        prims = agent.info.primitives
        vectors = np.stack([prims.execute(i) for i in range(len(prims))])
        self.rows.append({"env_steps": env_steps, "score": normalised, "loss": agent.last_loss,
                          "rho": geometry_correlation(agent.embedding, vectors)})


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_run_arguments(ap, steps=30000, agent=False)
    args = ap.parse_args(argv)
    probe = GeometryProbe()
    run(run_config(ap, args, agent="learned_embedding"), recorder=probe)
    print("| env steps | score | InfoNCE loss | Spearman ρ(⟨f_i, f_j⟩, −‖a_i − a_j‖) |")
    print("|---|---|---|---|")
    for r in probe.rows:
        print(f"| {r['env_steps']} | {r['score']:.2f} | {r['loss']:.3f} | {r['rho']:.3f} |")


if __name__ == "__main__":
    main()
