"""Budget calibration (issue 11, part 2): SAC's learning curve on every own task id.

    python benchmarks/calibrate.py                       # the full sweep (hours; resumable)
    python benchmarks/calibrate.py --quick               # PointMass-d2, seed 0, to 10k env steps
    python benchmarks/calibrate.py --ids grl_bench/PointMass-d8-v0 --seeds 0 1
    python benchmarks/calibrate.py --table-only          # the table from the results written so far

The runs: every own id (``grl-bench list``, external ids excluded), agent ``sac`` with its
library defaults, seed 0 to 300k env steps and seeds 1, 2 to 100k, greedy evaluations every
10k env steps (5 episodes), the task's default action repeat. The score at a budget is read
from the evaluation at that env step (so 10k and 30k come from the same runs as 100k); the
table gives the mean normalised score over the seeds that reached the budget, the seeds in
brackets. Navigation's action repeat is 1, so its budgets are also decisions.

Execution is the sweep machinery's (:func:`grl_bench.harness.bench.execute`): one result file per
run in ``--out``, a finished run is never rerun, ``--workers`` processes with one BLAS/XLA
thread each (``--executor ray`` works too). Rerun the same command to resume.

The rule (issue 11): per family, the standard budget is the smallest budget at which SAC
reaches ≥ 0.7 normalised (mean over seeds) at the family's *middle* d_a — the upper median
of the family's action dimensions (point_mass 2, 4, 8, 16 → 8; reacher 2, 3, 5, 8 → 5;
navigation 2, 4, 8, 16 → 8); "> 300k" when no budget reaches it.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from grl_bench.envs import task_registry, task_spec
from grl_bench.harness.bench import EXECUTORS, execute, result_path
from grl_bench.harness.leaderboard.fmt import format_duration
from grl_bench.harness.runner import RunConfig, load_result

BUDGETS = (10_000, 30_000, 100_000, 300_000)
SEEDS = (0, 1, 2)
LONG_SEEDS = (0,)
"""Seeds run to the largest budget; the others stop at the second largest."""
EVAL_EVERY = 10_000
EVAL_EPISODES = 5
THRESHOLD = 0.7
DEFAULT_MS_PER_DECISION = 20.0
"""Compute estimate when no finished run has measured it (SAC, one XLA thread, this suite's 2-core CPU)."""
QUICK = {"ids": ["grl_bench/PointMass-d2-v0"], "seeds": [0], "long_seeds": [0], "budgets": [10_000]}


def own_ids() -> list[str]:
    """Every own task id, by family and d_a (external ids excluded)."""
    specs = sorted(task_registry().values(), key=lambda s: (s.family, s.action_dim, s.id))
    return [s.id for s in specs if s.family != "external"]


def run_steps(seed: int, budgets: list[int], long_seeds: list[int]) -> int:
    """A seed's budget: the largest for the long seeds, else the second largest."""
    b = sorted(budgets)
    return b[-1] if seed in long_seeds or len(b) == 1 else b[-2]


def plan_runs(ids: list[str], seeds: list[int], long_seeds: list[int], budgets: list[int],
              agent: str = "sac") -> list[RunConfig]:
    """The calibration's run configs (eval every 10k env steps, or at the budget if smaller)."""
    configs = []
    for tid in ids:
        for seed in seeds:
            steps = run_steps(seed, budgets, long_seeds)
            configs.append(RunConfig(task=tid, agent=agent, seed=seed, steps=steps,
                                     eval_every=min(EVAL_EVERY, min(budgets)), eval_episodes=EVAL_EPISODES))
    return configs


def decisions_of(cfg: RunConfig) -> int:
    """Decisions of a run (env steps over the task's action repeat)."""
    return math.ceil(cfg.steps / task_spec(cfg.task).default_action_repeat)


def score_at(curve: Any, steps: int) -> float | None:
    """The normalised score of the evaluation at ``steps`` env steps (None if the run has none there)."""
    for ev in curve:
        if ev.env_steps == steps:
            return None if ev.normalised_score is None else float(ev.normalised_score)
    return None


def collect(out: Path, configs: list[RunConfig], budgets: list[int]) -> dict[str, dict[int, dict[int, float]]]:
    """{task: {budget: {seed: normalised score}}} from the finished runs in ``out``."""
    table: dict[str, dict[int, dict[int, float]]] = {}
    for cfg in configs:
        path = result_path(out, cfg)
        if not path.exists():
            continue
        res = load_result(path)
        for b in budgets:
            s = score_at(res.curve, b)
            if s is not None:
                table.setdefault(cfg.task, {}).setdefault(b, {})[cfg.seed] = s
    return table


def _k(b: int) -> str:
    return f"{b // 1000}k" if b % 1000 == 0 else str(b)


def mean(xs: dict[int, float]) -> float:
    """Mean of the per-seed scores."""
    return sum(xs.values()) / len(xs)


def render_table(ids: list[str], table: dict[str, dict[int, dict[int, float]]], budgets: list[int]) -> str:
    """A Markdown table: mean normalised score per task and budget, per-seed values in brackets."""
    lines = ["| task | d_a | " + " | ".join(_k(b) for b in budgets) + " |",
             "|---|---|" + "---|" * len(budgets)]
    for tid in ids:
        cells = []
        for b in budgets:
            got = table.get(tid, {}).get(b)
            if not got:
                cells.append("")
                continue
            seeds = ", ".join(f"{v:.2f}" for _, v in sorted(got.items()))
            cells.append(f"{mean(got):.2f}" + (f" ({seeds})" if len(got) > 1 else ""))
        lines.append(f"| {tid.split('/')[-1].removesuffix('-v0')} | {task_spec(tid).action_dim} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def middle_task(family: str) -> str:
    """The family's task at its middle d_a (the upper median of its action dimensions)."""
    specs = sorted((s for s in task_registry().values() if s.family == family), key=lambda s: s.action_dim)
    dims = sorted({s.action_dim for s in specs})
    d = dims[len(dims) // 2]
    return next(s.id for s in specs if s.action_dim == d)


def apply_rule(table: dict[str, dict[int, dict[int, float]]], budgets: list[int]) -> dict[str, str]:
    """{family: chosen budget} by the rule (module docstring); "not run" where the middle task has no result."""
    out = {}
    for family in sorted({task_spec(t).family for t in own_ids()}):
        tid = middle_task(family)
        row = table.get(tid)
        if not row:
            out[family] = f"not run ({tid.split('/')[-1].removesuffix('-v0')})"
            continue
        chosen = next((b for b in sorted(budgets) if row.get(b) and mean(row[b]) >= THRESHOLD), None)
        measured = max(b for b in budgets if row.get(b))
        name = tid.split("/")[-1].removesuffix("-v0")
        if chosen is not None:
            out[family] = f"{_k(chosen)} ({name}: {mean(row[chosen]):.2f})"
        else:
            out[family] = f"> {_k(measured)} ({name}: {mean(row[measured]):.2f} at {_k(measured)})"
    return out


def measured_ms_per_decision(out: Path, configs: list[RunConfig]) -> float | None:
    """Mean per-decision time (act + update) of the finished runs, weighted by decisions."""
    total_ms = total_dec = 0.0
    for cfg in configs:
        path = result_path(out, cfg)
        if path.exists():
            res = load_result(path)
            total_ms += res.timings.per_decision_ms * res.decisions
            total_dec += res.decisions
    return total_ms / total_dec if total_dec else None


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="See the module docstring.")
    p.add_argument("--ids", nargs="*", default=None, help="task ids (default: every own id)")
    p.add_argument("--seeds", nargs="*", type=int, default=None, help="seeds (default 0 1 2)")
    p.add_argument("--long-seeds", nargs="*", type=int, default=None,
                   help="seeds run to the largest budget (default 0)")
    p.add_argument("--budgets", nargs="*", type=int, default=None, help="env steps (default 10000 30000 100000 300000)")
    p.add_argument("--quick", action="store_true", help="PointMass-d2, seed 0, to 10k env steps")
    p.add_argument("--agent", default="sac")
    p.add_argument("--out", default="results/calibration")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--executor", default="local", choices=EXECUTORS)
    p.add_argument("--ray-address", default=None)
    p.add_argument("--table-only", action="store_true", help="no runs: the table of what is in --out")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    """Plan, run (resumable), print the table, the rule's budgets and the compute."""
    args = build_parser().parse_args(argv)
    ids = args.ids if args.ids is not None else (QUICK["ids"] if args.quick else own_ids())
    seeds = args.seeds if args.seeds is not None else (QUICK["seeds"] if args.quick else list(SEEDS))
    long_seeds = args.long_seeds if args.long_seeds is not None else (
        QUICK["long_seeds"] if args.quick else list(LONG_SEEDS))
    budgets = sorted(args.budgets if args.budgets is not None else (QUICK["budgets"] if args.quick else BUDGETS))
    unknown = [t for t in ids if t not in own_ids()]
    if unknown:
        print(f"error: not an own task id: {', '.join(unknown)} (see grl-bench list)", file=sys.stderr)
        return 2
    if not budgets or not seeds or min(budgets) < 1:
        print("error: need at least one seed and one positive budget", file=sys.stderr)
        return 2
    out = Path(args.out)
    configs = plan_runs(ids, seeds, long_seeds, budgets, args.agent)
    decisions = sum(decisions_of(c) for c in configs)
    ms = measured_ms_per_decision(out, configs) if out.exists() else None
    est = (ms or DEFAULT_MS_PER_DECISION) * decisions / 1e3
    print(f"calibrate: {len(configs)} runs, {sum(c.steps for c in configs)} env steps, {decisions} decisions; "
          f"≈ {format_duration(est)} of compute at {ms or DEFAULT_MS_PER_DECISION:.1f} ms/decision "
          f"({'measured' if ms else 'assumed'}), ≈ {format_duration(est / max(args.workers, 1))} on {args.workers} "
          f"worker(s), evaluations excluded", flush=True)
    failed = 0
    if not args.table_only:
        counts = execute(configs, out, workers=args.workers, executor=args.executor, ray_address=args.ray_address,
                         progress=not args.no_progress)
        failed = counts["failed"]
    table = collect(out, configs, budgets)
    print()
    print(f"{args.agent}: normalised score at each budget (mean over seeds; per seed in brackets)")
    print(render_table(ids, table, budgets))
    print()
    print(f"rule: smallest budget at which {args.agent} reaches >= {THRESHOLD} normalised at the family's middle d_a")
    for family, choice in apply_rule(table, budgets).items():
        print(f"  {family:11s} {choice}")
    ms = measured_ms_per_decision(out, configs)
    if ms is not None:
        print(f"measured: {ms:.1f} ms per decision (act + update), mean over the finished runs")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
