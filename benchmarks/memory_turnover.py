"""What a full memory forgets: the error of Q⁺ on points visited early, after the memory has turned over
(issue 37, "nothing forgotten when full").

A stream of noisy samples of a smooth value function whose visits drift along the first state
dimension (from −0.8 to 0.8 over the stream) is inserted into a field of small capacity, so that
the memory turns over ten times. Afterwards the field's mean absolute error is measured on the
first 300 visited points ("early") and on fresh points around the last visits ("late"), for each
eviction rule (grl_bench.field.memory) and both solvers of the field.

    python benchmarks/memory_turnover.py [--capacity 150] [--inserts 1500] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse

import grl_bench  # noqa: F401  (first, before numpy: the package's numeric defaults, docs/design.md §8)

# isort: split
import numpy as np

from grl_bench.field import ReinforcementField
from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import ARDRBFKernel

D_S, D_A = 3, 2
D = D_S + D_A
RULES = (("exact", "lru"), ("exact", "loo"), ("exact", "project"), ("exact", "redundant"),
         ("iterative", "lru"), ("iterative", "project"), ("iterative", "redundant"))


def value(Z: np.ndarray) -> np.ndarray:
    """The smooth value function the samples come from."""
    return 2.0 * np.sin(Z @ np.linspace(0.5, 1.5, D)) + 1.0


def errors(solver: str, eviction: str, capacity: int, inserts: int, seed: int) -> tuple[float, float, float]:
    """(early error, late error, particles) of one field after the stream."""
    rng = np.random.default_rng(seed)
    kernel = ARDRBFKernel.from_lengthscales(np.full(D, 0.5), 2.0)
    cls = IterativeField if solver == "iterative" else ReinforcementField
    f = cls(kernel, D_S, capacity, 0.5, 0.3, eviction)  # type: ignore[arg-type]
    early = []
    for t in range(inserts):
        centre = np.zeros(D)
        centre[0] = -0.8 + 1.6 * t / inserts
        z = np.clip(centre + 0.35 * rng.normal(size=D), -1, 1)
        if t < 300:
            early.append(z)
        f.insert(z, float(value(z[None])[0] + 0.2 * rng.normal()))
    E = np.array(early)
    late = np.clip(0.35 * rng.normal(size=(200, D)), -1, 1)
    late[:, 0] += 0.7
    return (float(np.abs(f.value(E) - value(E)).mean()), float(np.abs(f.value(late) - value(late)).mean()),
            float(f.size))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--capacity", type=int, default=150)
    ap.add_argument("--inserts", type=int, default=1500)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    print(f"capacity {args.capacity}, {args.inserts} inserts, seeds {args.seeds}: mean |Q⁺ − Q| (mean over seeds)")
    print("| solver | eviction | early visits | late visits |")
    print("|---|---|---|---|")
    for solver, eviction in RULES:
        e = np.array([errors(solver, eviction, args.capacity, args.inserts, s) for s in args.seeds])
        print(f"| {solver} | {eviction} | {e[:, 0].mean():.3f} | {e[:, 1].mean():.3f} |")


if __name__ == "__main__":
    main()
