"""Ablation of the kernel-scale rule (issue 12): ``lengthscale_rule=fixed`` against ``sqrt_dim``.

Each run is one ``grl-bench run`` with ``-o lengthscale_rule=<rule>`` (the standard suite's
evaluation schedule), written to ``<out>/<rule>/``; finished runs are skipped, so the script
resumes. It prints, per task and agent, the final normalised score per seed under each rule,
their means, and the mean particle count (a proxy for the insert rate).

    python benchmarks/lengthscale_rule.py --tasks grl_bench/PointMass-d2-v0 --steps 30000 \\
        --agents rkhs_actor_critic staged_hybrid --seeds 0 1 2 --out results/lengthscale_rule --workers 2
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from grl_bench.harness.results import RunConfig, load_result

RULES = ("fixed", "sqrt_dim")


def run_name(task: str, agent: str, seed: int) -> str:
    """The runner's own result-file stem for (task, agent, seed)."""
    return RunConfig(task=task, agent=agent, seed=seed).run_name


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", required=True, help="task ids")
    ap.add_argument("--agents", nargs="+", required=True, help="field agents")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="run seeds")
    ap.add_argument("--rules", nargs="+", default=list(RULES), choices=RULES, help="rules to run")
    ap.add_argument("--steps", type=int, required=True, help="budget in env steps")
    ap.add_argument("--eval-every", type=int, default=10000, help="env steps between evaluations")
    ap.add_argument("--out", type=Path, required=True, help="output directory (one subdirectory per rule)")
    ap.add_argument("--workers", type=int, default=2, help="parallel runs")
    ap.add_argument("--report", action="store_true", help="only print the table of the finished runs")
    args = ap.parse_args(argv)
    jobs = []
    for rule in args.rules:
        for task in args.tasks:
            for agent in args.agents:
                for seed in args.seeds:
                    out = args.out / rule
                    if (out / f"{run_name(task, agent, seed)}.json").exists():
                        continue
                    jobs.append([sys.executable, "-m", "grl_bench.cli", "run", "--task", task, "--agent", agent,
                                 "--seed", str(seed), "--steps", str(args.steps), "--eval-every",
                                 str(args.eval_every), "--out", str(out), "-o", f"lengthscale_rule={rule}",
                                 "--no-progress"])
    if args.report:
        jobs = []
    print(f"{len(jobs)} runs to do", flush=True)

    def one(cmd: list[str]) -> None:
        r = subprocess.run(cmd, capture_output=True, text=True)
        print((r.stdout.strip().splitlines() or [""])[-1] if r.returncode == 0 else r.stderr[-2000:], flush=True)

    with ThreadPoolExecutor(args.workers) as pool:
        list(pool.map(one, jobs))
    print("\n| task | agent | " + " | ".join(f"{r} (per seed)" for r in args.rules) + " | " +
          " | ".join(f"{r} mean" for r in args.rules) + " | particles " + " / ".join(args.rules) + " |")
    print("|---|---|" + "---|" * (3 * len(args.rules)))
    for task in args.tasks:
        for agent in args.agents:
            per, means, parts = [], [], []
            for rule in args.rules:
                paths = [args.out / rule / f"{run_name(task, agent, s)}.json" for s in args.seeds]
                res = [load_result(p) for p in paths if p.exists()]
                scores = [r.final.normalised_score for r in res]
                per.append(" / ".join(f"{x:.2f}" for x in scores) or "—")
                means.append(f"{sum(scores) / len(scores):.2f}" if scores else "—")
                parts.append(f"{sum(r.particles for r in res) / len(res):.0f}" if res else "—")
            print(f"| {task.split('/')[-1]} | {agent} | " + " | ".join(per) + " | " + " | ".join(means) + " | " +
                  " / ".join(parts) + " |")


if __name__ == "__main__":
    main()
