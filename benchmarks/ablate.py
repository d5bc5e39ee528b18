"""Ablation of agent options: named variants of ``-o`` overrides, run side by side (issue 12).

A variant is ``NAME:key=value,key=value`` (``NAME:`` alone is the agent's defaults). Each run is
one ``grl-bench run`` with the variant's overrides and the standard evaluation schedule, written
to ``<out>/<NAME>/``; finished runs are skipped, so the script resumes. It prints, per task and
agent, the final normalised score per seed under each variant, their means, and the mean
particle count (a proxy for the insert rate).

    python benchmarks/ablate.py --tasks grl_bench/PointMass-d8-v0 --agents continuous_rf_sarsa \\
        --variant sqrt:lengthscale_rule=sqrt_dim --variant ucb:lengthscale_rule=sqrt_dim,ucb_bonus=2 \\
        --steps 30000 --seeds 0 1 2 --out results/ablate --workers 2
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from grl_bench.agent import agent_options
from grl_bench.harness.results import RunConfig, load_result

_NAME = re.compile(r"^[A-Za-z0-9_.=+-]+$")


@dataclass(frozen=True)
class Variant:
    """A named set of ``-o key=value`` overrides; its results go to ``<out>/<name>/``."""

    name: str
    overrides: tuple[str, ...]


def parse_variant(text: str) -> Variant:
    """``NAME:k=v,k=v`` → Variant; a clear error names the bad text and the expected form."""
    name, sep, rest = text.partition(":")
    if not sep or not _NAME.match(name):
        raise argparse.ArgumentTypeError(
            f"variant {text!r} is not NAME:key=value,... (NAME of letters, digits and _.=+-; "
            f"'NAME:' alone for the defaults)")
    overrides = tuple(o for o in rest.split(",") if o)
    bad = [o for o in overrides if "=" not in o]
    if bad:
        raise argparse.ArgumentTypeError(f"variant {text!r}: overrides {bad} are not key=value")
    return Variant(name, overrides)


def result_file(out: Path, task: str, agent: str, seed: int, overrides: tuple[str, ...]) -> Path:
    """The runner's own result file for (task, agent, seed, overrides) in ``out``: named by its
    file stem (run name and options digest), or the run name alone for a result written before."""
    cfg = RunConfig(task=task, agent=agent, seed=seed, agent_options=agent_options(agent, overrides))
    new, legacy = out / f"{cfg.file_stem}.json", out / f"{cfg.run_name}.json"
    return legacy if legacy.exists() and not new.exists() and cfg.agent_options else new


def commands(tasks: list[str], agents: list[str], seeds: list[int], variants: list[Variant], steps: int,
             eval_every: int, out: Path) -> list[list[str]]:
    """The ``grl-bench run`` command of every run not yet finished."""
    jobs = []
    for v in variants:
        for task in tasks:
            for agent in agents:
                for seed in seeds:
                    if result_file(out / v.name, task, agent, seed, v.overrides).exists():
                        continue
                    cmd = [sys.executable, "-m", "grl_bench.cli", "run", "--task", task, "--agent", agent,
                           "--seed", str(seed), "--steps", str(steps), "--eval-every", str(eval_every),
                           "--out", str(out / v.name), "--no-progress"]
                    for o in v.overrides:
                        cmd += ["-o", o]
                    jobs.append(cmd)
    return jobs


def report(tasks: list[str], agents: list[str], seeds: list[int], variants: list[Variant], out: Path) -> str:
    """The markdown table of the finished runs."""
    names = [v.name for v in variants]
    overrides = {v.name: v.overrides for v in variants}
    lines = ["| task | agent | " + " | ".join(f"{n} (per seed)" for n in names) + " | "
             + " | ".join(f"{n} mean" for n in names) + " | particles " + " / ".join(names) + " |",
             "|---|---|" + "---|" * (2 * len(names) + 1)]  # per-seed and mean columns, one particles column
    for task in tasks:
        for agent in agents:
            per, means, parts = [], [], []
            for n in names:
                paths = [result_file(out / n, task, agent, s, overrides[n]) for s in seeds]
                res = [load_result(p) for p in paths if p.exists()]
                scores = [r.final.normalised_score for r in res]
                per.append(" / ".join(f"{x:.2f}" for x in scores) or "—")
                means.append(f"{sum(scores) / len(scores):.2f}" if scores else "—")
                parts.append(f"{sum(r.particles for r in res) / len(res):.0f}" if res else "—")
            lines.append(f"| {task.split('/')[-1]} | {agent} | " + " | ".join(per) + " | " + " | ".join(means)
                         + " | " + " / ".join(parts) + " |")
    return "\n".join(lines)


def run_all(jobs: list[list[str]], workers: int) -> int:
    """Run the commands ``workers`` at a time, printing each run's last line; returns the failures."""
    failures = 0

    def one(cmd: list[str]) -> None:
        nonlocal failures
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode:
            failures += 1
        print((r.stdout.strip().splitlines() or [""])[-1] if r.returncode == 0 else r.stderr[-2000:], flush=True)

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(one, jobs))
    return failures


def add_sweep_arguments(ap: argparse.ArgumentParser, agents_help: str = "agents",
                        out_help: str = "output directory (one subdirectory per variant)") -> None:
    """The arguments of an ablation grid: tasks, agents, seeds, budget, schedule, output, workers."""
    ap.add_argument("--tasks", nargs="+", required=True, help="task ids")
    ap.add_argument("--agents", nargs="+", required=True, help=agents_help)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="run seeds")
    ap.add_argument("--steps", type=int, required=True, help="budget in env steps")
    ap.add_argument("--eval-every", type=int, default=10000, help="env steps between evaluations")
    ap.add_argument("--out", type=Path, required=True, help=out_help)
    ap.add_argument("--workers", type=int, default=2, help="parallel runs")
    ap.add_argument("--report", action="store_true", help="only print the table of the finished runs")


def run_ablation(args: argparse.Namespace, variants: list[Variant]) -> None:
    """Run the grid's unfinished runs (none with ``--report``), then print the table."""
    jobs = [] if args.report else commands(args.tasks, args.agents, args.seeds, variants, args.steps,
                                           args.eval_every, args.out)
    print(f"{len(jobs)} runs to do", flush=True)
    failures = run_all(jobs, args.workers)
    print("\n" + report(args.tasks, args.agents, args.seeds, variants, args.out))
    if failures:
        sys.exit(f"{failures} run(s) failed")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_sweep_arguments(ap)
    ap.add_argument("--variant", dest="variants", action="append", type=parse_variant, required=True,
                    help="NAME:key=value,... (repeat for each variant)")
    args = ap.parse_args(argv)
    names = [v.name for v in args.variants]
    if len(set(names)) != len(names):
        ap.error(f"variant names must differ, got {names}")
    run_ablation(args, args.variants)


if __name__ == "__main__":
    main()
