"""How far back a field agent's memory reaches, against d_a (issue 12, "a memory that keeps what it
learned").

For each (task, agent, variant, seed) one run of the harness (grl_bench.harness.runner.run) with a
recorder that reads the agent's critic at every evaluation. It prints, at the end of each run,
the particles in memory, the **memory horizon** — how many decisions back the oldest surviving
particle was inserted (FieldCritic.memory_horizon; a full LRU memory that only inserts is a FIFO
whose horizon is its capacity divided by the inserts per decision) — the inserts per decision
(replayed updates included) and the final normalised score. Agents without a particle critic
are reported with "—".

    python benchmarks/memory_horizon.py --tasks grl_bench/PointMass-d2-v0 grl_bench/PointMass-d8-v0 \\
        --agents continuous_rf_sarsa --variant fixed: --variant sqrt:lengthscale_rule=sqrt_dim --steps 30000
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import grl_bench  # noqa: F401  (before numpy: its numeric defaults apply only then, docs/design.md §8)

# isort: split
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ablate  # noqa: E402  (a sibling script, not a package)

from grl_bench.agent import agent_options  # noqa: E402
from grl_bench.harness.provenance import git_commit  # noqa: E402
from grl_bench.harness.results import RunConfig  # noqa: E402
from grl_bench.harness.runner import NullRecorder, run  # noqa: E402
from grl_bench.io import atomic_write_bytes  # noqa: E402


class CriticProbe(NullRecorder):
    """A runner recorder that keeps the critic's memory statistics at every evaluation."""

    def __init__(self) -> None:
        self.rows: list[dict[str, float]] = []

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float, normalised: float) -> None:
        critic = getattr(agent, "critic", None)
        if critic is None or not hasattr(critic, "memory_horizon"):
            return
        self.rows.append({"env_steps": env_steps, "particles": critic.field.size,
                          "horizon": critic.memory_horizon,
                          "inserts_per_decision": critic.inserts / max(critic.updates, 1)})


def probe(cfg: RunConfig) -> dict[str, Any]:
    """One run; its final score, decisions and the last evaluation's memory statistics."""
    rec = CriticProbe()
    res = run(cfg, recorder=rec)
    last = rec.rows[-1] if rec.rows else {}
    return {"decisions": res.decisions, "score": res.final.normalised_score, **last}


def _repo_relative(path: Path) -> str:
    """``path`` relative to the root of the git checkout it lies in (as given when it lies in none)."""
    import subprocess

    parent = Path(path).resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=parent, capture_output=True, text=True)
    if top.returncode:
        return str(path)
    return str(Path(path).resolve().relative_to(Path(top.stdout.strip()).resolve()))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", required=True, help="task ids")
    ap.add_argument("--agents", nargs="+", required=True, help="agents")
    ap.add_argument("--variant", dest="variants", action="append", type=ablate.parse_variant,
                    help="NAME:key=value,... (default: one variant, the agent's defaults)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0], help="run seeds")
    ap.add_argument("--steps", type=int, required=True, help="budget in env steps")
    ap.add_argument("--workers", type=int, default=2, help="parallel runs")
    ap.add_argument("--out", type=Path, help="also write the table, the command and its commit to this markdown file")
    args = ap.parse_args(argv)
    variants = args.variants or [ablate.Variant("defaults", ())]
    keys, cfgs = [], []
    for task in args.tasks:
        for agent in args.agents:
            for v in variants:
                options = agent_options(agent, v.overrides)
                for seed in args.seeds:
                    keys.append((task, agent, v.name, seed))
                    cfgs.append(RunConfig(task=task, agent=agent, seed=seed, steps=args.steps,
                                          eval_every=args.steps, agent_options=options))
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(probe, cfgs))
    lines = ["| task | agent | variant | seed | decisions | particles | memory horizon (decisions) "
             "| inserts / decision | score |", "|---|---|---|---|---|---|---|---|---|"]
    for (task, agent, name, seed), r in zip(keys, rows, strict=True):
        if "horizon" in r:
            mem = f"{r['particles']} | {r['horizon']} | {r['inserts_per_decision']:.2f}"
        else:
            mem = "— | — | —"
        score = "—" if r["score"] is None or not np.isfinite(r["score"]) else f"{r['score']:.2f}"
        lines.append(f"| {task.split('/')[-1]} | {agent} | {name} | {seed} | {r['decisions']} | {mem} | {score} |")
    table = "\n".join(lines)
    print(table)
    if args.out is not None:
        given = list(argv if argv is not None else sys.argv[1:])
        # the page names its own path relative to the repository it is written into (portable)
        given[given.index("--out") + 1] = _repo_relative(args.out)
        command = "python benchmarks/memory_horizon.py " + " ".join(given)
        atomic_write_bytes(args.out, (f"# Memory horizon\n\nWritten by `{command}` at commit {git_commit()}.\n\n"
                                    f"{table}\n").encode())


if __name__ == "__main__":
    main()
