"""The ``grl-bench`` command line: list, run, demo, references (and the harness commands)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

DEMO = {"task": "grl_bench/Navigation-Polar-v0", "agent": "continuous_rf_sarsa", "steps": 3000, "seed": 0,
        "eval_every": 1000}


def _cmd_list(args: argparse.Namespace) -> int:
    from grl_bench.agent import agent_class, agent_names
    from grl_bench.envs import task_registry

    print(f"{'task id':40s} {'d_a':>4s}  {'family':11s} tags")
    for spec in sorted(task_registry().values(), key=lambda s: (s.family, s.action_dim, s.id)):
        print(f"{spec.id:40s} {spec.action_dim:4d}  {spec.family:11s} {', '.join(spec.tags)}")
    try:
        from tasks.external import EXTERNAL_IDS  # type: ignore[attr-defined]
    except ImportError:
        EXTERNAL_IDS = []
    from grl_bench.envs import task_spec

    for tid in EXTERNAL_IDS:
        spec = task_spec(tid)
        print(f"{spec.id:40s} {spec.action_dim:4d}  {spec.family:11s} {', '.join(spec.tags)}")
    print()
    print(f"{'agent':24s} description")
    for name in agent_names():
        try:
            desc = agent_class(name).description
        except ImportError as exc:
            desc = f"(unavailable: {exc})"
        print(f"{name:24s} {desc}")
    return 0


def _check_writable(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    if not os.access(out, os.W_OK):
        raise SystemExit(f"error: output directory {out} is not writable")


def _run(task: str, agent: str, seed: int, steps: int, out: Path, options: list[str], action_repeat: int | None,
         eval_every: int, eval_episodes: int, record: str | None, progress: bool) -> int:
    from grl_bench.agent import agent_class, parse_overrides
    from grl_bench.envs import task_spec
    from grl_bench.runner import RunConfig, run

    try:
        task_spec(task)
        parse_overrides(agent_class(agent).Config, options)
        overrides = dict(o.split("=", 1) for o in options)
        cfg = RunConfig(task=task, agent=agent, seed=seed, steps=steps, action_repeat=action_repeat,
                        eval_every=eval_every, eval_episodes=eval_episodes, agent_options=overrides)
    except (KeyError, ValueError, TypeError) as exc:
        print(f"error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    _check_writable(out)
    recorder = None
    if record:
        from grl_bench.recording import RerunRecorder, check_record_path

        check_record_path(record)
        recorder = RerunRecorder(record, task)
    result = run(cfg, out_dir=out, recorder=recorder, progress=progress)
    fin = result.final
    norm = fin.normalised_score
    print(f"{cfg.run_name}: final score {fin.mean_score:.3f}"
          + (f" (normalised {norm:.3f})" if norm is not None else "")
          + f", {result.env_steps} env steps, {result.decisions} decisions, {result.particles} particles,"
          f" {result.timings.total_s:.1f} s")
    print(f"result: {result.path}")
    if record:
        print(f"recording: {record}  (open with: rerun {record})")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    return _run(args.task, args.agent, args.seed, args.steps, Path(args.out), args.option or [], args.action_repeat,
                args.eval_every, args.eval_episodes, args.record, not args.no_progress)


def _cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    record = None if args.no_record else str(out / "demo.rrd")
    return _run(str(DEMO["task"]), str(DEMO["agent"]), int(DEMO["seed"]), args.steps, out, [], None,
                int(DEMO["eval_every"]), 3, record, True)


def _cmd_references(args: argparse.Namespace) -> int:
    from grl_bench.envs import task_registry
    from grl_bench.references import REFERENCES_PATH, measure_references

    ids = args.tasks or sorted(task_registry())
    if not args.tasks:
        try:
            from tasks.external import EXTERNAL_IDS  # type: ignore[attr-defined]

            ids += list(EXTERNAL_IDS)
        except ImportError:
            pass
    refs = measure_references(ids, episodes=args.episodes, seed=args.seed)
    for tid in ids:
        e = refs[tid]
        top = e.get("top")
        print(f"{tid:40s} random {e['random']['mean']:9.3f}  top {top if top is None else f'{top:9.3f}'}"
              f"  ({e['top_source']})")
    print(f"written: {REFERENCES_PATH}")
    return 0


def _cmd_recommend(args: argparse.Namespace) -> int:
    from grl_bench.envs import make_env, task_info
    from grl_bench.recommend import recommend

    try:
        env = make_env(args.task)
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2
    n_prim = len(task_info(env).primitives) if args.primitives else None
    rec = recommend(env.action_space, n_prim)
    print(f"task {args.task}: action space {env.action_space}")
    for i, step in enumerate(rec.branch):
        print(f"{'  ' * i}└─ {step}")
    alt = f" (or {', '.join(rec.alternatives)})" if rec.alternatives else ""
    print(f"recommended agent: {rec.agent}{alt}   [Ch. 7a §8.1 decision tree]")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from grl_bench.bench import execute, plan

    try:
        configs = plan(args.suite, args.families, args.tasks, args.agents, args.seeds, args.steps)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not configs:
        print(f"error: suite {args.suite!r} has no runs for these filters", file=sys.stderr)
        return 2
    counts = execute(configs, args.out, workers=args.workers, executor=args.executor, ray_address=args.ray_address,
                     progress=not args.no_progress)
    print(f"bench: {counts['done']} run, {counts['skipped']} skipped (already done), {counts['failed']} failed")
    return 1 if counts["failed"] else 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from grl_bench.leaderboard import collect_results, render_leaderboards
    from grl_bench.provenance import git_commit, host_description, package_versions

    provenance = {"commit": git_commit(), "suite": args.suite, "command": " ".join(["grl-bench", *sys.argv[1:]]),
                  "machine": host_description(), "versions": package_versions(),
                  "results_dir": str(args.results_dir)}
    if not Path(args.results_dir).is_dir():
        print(f"error: results directory {args.results_dir} does not exist", file=sys.stderr)
        return 2
    runs, problems = collect_results(Path(args.results_dir))
    written = render_leaderboards(Path(args.results_dir), Path(args.out), provenance,
                                  published_scores=Path(args.published), collected=(runs, problems))
    for p in problems:
        print(f"skipped: {p}", file=sys.stderr)
    for w in written:
        print(f"written: {w}")
    return 0


def _cmd_regress(args: argparse.Namespace) -> int:
    from grl_bench.bench import regress

    command = " ".join(["grl-bench", *sys.argv[1:]]) if sys.argv[0].endswith("grl-bench") else "grl-bench regress"
    return regress(args.suite, Path(args.baseline), Path(args.out), args.workers, args.update, command)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = argparse.ArgumentParser(prog="grl-bench", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("list", help="task ids (with d_a and tags) and agents")
    s.set_defaults(fn=_cmd_list)

    s = sub.add_parser("run", help="train and evaluate one agent on one task")
    s.add_argument("--task", required=True)
    s.add_argument("--agent", required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--steps", type=int, default=20000, help="budget in env (control) steps")
    s.add_argument("--out", default="results")
    s.add_argument("--action-repeat", type=int, default=None)
    s.add_argument("--eval-every", type=int, default=5000)
    s.add_argument("--eval-episodes", type=int, default=5)
    s.add_argument("--option", "-o", action="append", help="agent hyperparameter key=value (repeatable)")
    s.add_argument("--record", default=None, help="write a rerun recording (.rrd) of the run")
    s.add_argument("--no-progress", action="store_true")
    s.set_defaults(fn=_cmd_run)

    s = sub.add_parser("demo", help="the default main job: a short recorded run")
    s.add_argument("--out", default="results/demo")
    s.add_argument("--steps", type=int, default=DEMO["steps"])
    s.add_argument("--no-record", action="store_true")
    s.set_defaults(fn=_cmd_demo)

    s = sub.add_parser("references", help="measure random/oracle reference scores into grl_bench/references.json")
    s.add_argument("--tasks", nargs="*", default=None)
    s.add_argument("--episodes", type=int, default=20)
    s.add_argument("--seed", type=int, default=12345)
    s.set_defaults(fn=_cmd_references)

    s = sub.add_parser("bench", help="run a sweep suite (resumable) with a local pool or Ray")
    s.add_argument("--suite", required=True, help="smoke, standard or full")
    s.add_argument("--families", nargs="*", default=None, help="task families (default: all with a sweep spec)")
    s.add_argument("--tasks", nargs="*", default=None)
    s.add_argument("--agents", nargs="*", default=None)
    s.add_argument("--seeds", nargs="*", type=int, default=None)
    s.add_argument("--steps", type=int, default=None, help="override the suite's budget")
    s.add_argument("--out", required=True)
    s.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2)))
    s.add_argument("--executor", default="local", help="local or ray")
    s.add_argument("--ray-address", default=None, help="address of an existing Ray cluster (default: local Ray)")
    s.add_argument("--no-progress", action="store_true")
    s.set_defaults(fn=_cmd_bench)

    s = sub.add_parser("leaderboard", help="render Markdown leaderboards and plots from result files")
    s.add_argument("results_dir")
    s.add_argument("--out", default="leaderboards")
    s.add_argument("--suite", default="standard", help="suite name recorded in the provenance")
    s.add_argument("--published", default="leaderboards/published_scores.json")
    s.set_defaults(fn=_cmd_leaderboard)

    s = sub.add_parser("regress", help="rerun a suite and fail if a score fell below its baseline")
    s.add_argument("--suite", default="smoke")
    s.add_argument("--baseline", default="leaderboards/regression.json")
    s.add_argument("--out", default="results/regress")
    s.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2)))
    s.add_argument("--update", action="store_true", help="write the baseline instead of checking (commit it)")
    s.set_defaults(fn=_cmd_regress)

    s = sub.add_parser("recommend", help="the decision tree of Ch. 7a §8.1 for a task's action spec")
    s.add_argument("--task", required=True)
    s.add_argument("--primitives", action="store_true", help="ask about the task's opaque primitive set")
    s.set_defaults(fn=_cmd_recommend)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    args = build_parser().parse_args(argv)
    return int(args.fn(args))


def bench_family(family: str, argv: list[str] | None = None) -> int:
    """``grl-bench bench --families FAMILY ARGV`` with defaults ``--suite standard --out results/bench``.

    The body of every script in benchmarks/ (one per task family).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    given = {a.split("=", 1)[0] for a in args}
    if "--suite" not in given:
        args += ["--suite", "standard"]
    if "--out" not in given:
        args += ["--out", "results/bench"]
    return main(["bench", "--families", family, *args])


if __name__ == "__main__":
    sys.exit(main())

