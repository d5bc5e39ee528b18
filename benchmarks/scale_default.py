"""How the field's scale rule is chosen (issue 22): aggregate an ablation over every cell it covers.

Reads the result files of :mod:`ablate` runs (``<dir>/<variant>/<run>.json``, any number of
directories) and prints, per variant, the interquartile mean of the final normalised scores over
every (task, agent) cell the variant shares with the reference variant, the probability of
improvement over the reference on those cells (rliable's definitions,
grl_bench.harness.scoring), and every cell where the variant's mean falls below the reference's.

    python benchmarks/scale_default.py leaderboards/ablations/scale_default/* --reference fixed
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import grl_bench  # noqa: F401  (before numpy: its numeric defaults apply only then, docs/design.md §8)

# isort: split
import numpy as np

from grl_bench.harness.results import load_result
from grl_bench.harness.scoring import interquartile_mean, probability_of_improvement

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ablate  # noqa: E402  (a sibling script, not a package)


def cell_tables(d: Path) -> str:
    """Per-seed table of one ablation directory (ablate's report), with the runs' commits and budget."""
    results = [load_result(p) for p in sorted(Path(d).glob("*/*.json"))]
    tasks = sorted({r.config.task for r in results})
    agents = sorted({r.config.agent for r in results})
    seeds = sorted({r.config.seed for r in results})
    variants = [ablate.Variant(n, ()) for n in sorted({Path(r.path).parent.name for r in results if r.path})]
    commits = sorted({f"{r.provenance.git_commit}" for r in results})
    steps = sorted({r.config.steps for r in results})
    head = f"`{d}`: {len(results)} runs, env steps {', '.join(map(str, steps))}, commit {', '.join(commits)}"
    return head + "\n\n" + ablate.report(tasks, agents, seeds, variants, Path(d))


def collect(dirs: list[Path]) -> dict[str, dict[tuple[str, str], dict[int, float]]]:
    """{variant: {(task, agent): {seed: final normalised score}}} from the result files under ``dirs``."""
    out: dict[str, dict[tuple[str, str], dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for d in dirs:
        for path in sorted(Path(d).glob("*/*.json")):
            res = load_result(path)
            score = res.final.normalised_score
            if score is None:
                raise ValueError(f"{path}: the task has no reference scores to normalise by")
            out[path.parent.name][(res.config.task, res.config.agent)][res.config.seed] = float(score)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="ablation output directories (one subdirectory per variant)")
    ap.add_argument("--reference", default="fixed", help="the variant the others are compared with")
    args = ap.parse_args(argv)
    for d in args.dirs:
        print(cell_tables(d) + "\n")
    data = collect(args.dirs)
    if args.reference not in data:
        raise SystemExit(f"no variant {args.reference!r} under {args.dirs}; found {sorted(data)}")
    ref = data[args.reference]
    print("| variant | cells | runs | IQM | reference IQM on the same cells | P(variant > reference) |")
    print("|---|---|---|---|---|---|")
    losses: list[str] = []
    for name in sorted(data):
        cells = [c for c in sorted(data[name]) if c in ref]
        seeds = [sorted(set(data[name][c]) & set(ref[c])) for c in cells]
        cells = [c for c, s in zip(cells, seeds, strict=True) if s]
        seeds = [s for s in seeds if s]
        if not cells:
            continue
        n = min(len(s) for s in seeds)  # a (runs × cells) matrix needs as many seeds in every cell
        x = np.array([[data[name][c][s] for c, ss in zip(cells, seeds, strict=True) for s in [ss[i]]]
                      for i in range(n)])
        y = np.array([[ref[c][s] for c, ss in zip(cells, seeds, strict=True) for s in [ss[i]]] for i in range(n)])
        print(f"| {name} | {len(cells)} | {x.size} | {interquartile_mean(x):.3f} | {interquartile_mean(y):.3f} "
              f"| {probability_of_improvement(x, y):.2f} |")
        if name != args.reference:
            for j, (task, agent) in enumerate(cells):
                if x[:, j].mean() < y[:, j].mean():
                    losses.append(f"- {name}: {task} {agent}: {x[:, j].mean():.2f} against {y[:, j].mean():.2f}")
    if losses:
        print("\nCells where a variant's mean is below the reference's:\n")
        print("\n".join(losses))


if __name__ == "__main__":
    main()
