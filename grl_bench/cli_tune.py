"""``grl-bench tune`` and ``grl-bench tune-report``: the tuning protocol's commands (issue 38;
docs/design.md §12), beside the other subcommands of grl_bench.cli."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from grl_bench.cli_paths import check_out_dir


def add_tune_parsers(sub: Any) -> None:
    """Add the ``tune`` and ``tune-report`` subcommands to ``sub`` (the parser's subparsers)."""
    s = sub.add_parser("tune", help="tune an agent's declared search space on the tuning split (Optuna)",
                       description="An Optuna study (TPE, a pruner on the runs' greedy evaluations) of the agent's "
                       "search space (see describe), one setting for every tuning task: the objective is the final "
                       "normalised score over tasks x seeds (IQM from 4 runs). Resumable: rerun the same command "
                       "(docs/design.md section 12).")
    s.add_argument("agent", help="agent name with a declared search space (see `grl-bench describe`)")
    s.add_argument("--split", default="tuning", help="the split to tune on; only tuning (the test split is refused)")
    s.add_argument("--tasks", nargs="*", default=None, help="only these tuning tasks (default: the whole tuning split)")
    s.add_argument("--trials", type=int, required=True, help="finished trials the study ends with")
    s.add_argument("--steps", type=int, required=True,
                   help="env steps per run (capped at the task's budget in its sweep suite)")
    s.add_argument("--seeds", type=int, default=2, help="seeds 0..K-1 per task (default 2)")
    s.add_argument("--eval-every", type=int, default=None,
                   help="env steps between greedy evaluations, the pruner's steps (default: steps // 4)")
    s.add_argument("--eval-episodes", type=int, default=None,
                   help="episodes per evaluation (default: the task's sweep suite's)")
    s.add_argument("--pruner", default="median", choices=("median", "halving", "none"),
                   help="median (default), halving (successive halving) or none")
    s.add_argument("--sampler-seed", type=int, default=0, help="seed of the TPE sampler (default 0)")
    s.add_argument("--score-tail", type=int, default=1,
                   help="a run's score in the objective: the mean normalised score of its last K greedy evaluations "
                   "(default 1: the final one; more reads a curve that swings between evaluations as it is)")
    s.add_argument("--no-default-trial", action="store_true",
                   help="do not start the study with a trial of the agent's hand defaults")
    s.add_argument("--workers", type=int, default=1, help="trials run at once (default 1)")
    s.add_argument("--executor", default="local", help="local (processes on one journal file) or ray")
    s.add_argument("--ray-address", default=None, help="address of an existing Ray cluster (default: local Ray)")
    s.add_argument("--study-dir", required=True,
                   help="the study's folder: journal, settings and the trials' result files (created if missing)")
    s.add_argument("--storage", default=None,
                   help="an RDB URL (e.g. postgresql://...) for a cluster, instead of the journal file in --study-dir")
    s.set_defaults(fn=_cmd_tune)

    s = sub.add_parser("tune-report", help="a study's tuning page: trials CSV, best-so-far, importances, best values",
                       description="Write a study's trials (CSV), its best-so-far curve, Optuna's parameter "
                       "importances and the best values against the defaults into --out; or print the best "
                       "trial's setting as -o options (--best).")
    s.add_argument("study_dir", metavar="STUDY_DIR", help="the --study-dir of a tune command")
    s.add_argument("--out", default=None, help="directory of the page (e.g. leaderboards/tuning/<agent>)")
    s.add_argument("--storage", default=None, help="the study's RDB URL, if it was tuned with --storage")
    s.add_argument("--best", action="store_true", help="print the best trial's setting as -o key=value options")
    s.set_defaults(fn=_cmd_tune_report)


def _cmd_tune(args: argparse.Namespace) -> int:
    from grl_bench.harness.splits import split_tasks
    from grl_bench.harness.tuning import TuneSettings, tune

    if args.split != "tuning":
        print(f"error: --split {args.split!r}: tune reads only the tuning split (the test split judges the tuned "
              "defaults); give --split tuning", file=sys.stderr)
        return 2
    if args.ray_address and args.executor != "ray":
        print(f"error: --ray-address {args.ray_address!r} is for --executor ray (the executor is "
              f"{args.executor!r})", file=sys.stderr)
        return 2
    try:  # the settings first: a bad value makes no study directory
        settings = TuneSettings(agent=args.agent, tasks=tuple(args.tasks or split_tasks("tuning")), seeds=args.seeds,
                                steps=args.steps, trials=args.trials, eval_every=args.eval_every,
                                eval_episodes=args.eval_episodes, pruner=args.pruner, sampler_seed=args.sampler_seed,
                                from_defaults=not args.no_default_trial, score_tail=args.score_tail)
    except (KeyError, ValueError) as exc:
        print(f"error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    problem = check_out_dir(Path(args.study_dir), contents="a study is a directory (journal, settings, runs)")
    if problem:
        print(problem.replace("--out", "--study-dir"), file=sys.stderr)
        return 2
    try:
        tune(settings, args.study_dir, storage=args.storage, workers=args.workers, executor=args.executor,
             ray_address=args.ray_address)
    except (KeyError, ValueError) as exc:
        print(f"error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    return 0


def _cmd_tune_report(args: argparse.Namespace) -> int:
    from grl_bench.harness.tuning import options_text
    from grl_bench.harness.tuning_report import best_options, export, load_study

    try:
        if args.best:
            print(options_text(best_options(load_study(args.study_dir, args.storage))))
            return 0
        if not args.out:
            print("error: give --out DIR (e.g. leaderboards/tuning/<agent>) or --best", file=sys.stderr)
            return 2
        problem = check_out_dir(Path(args.out), contents="the tuning page is written into a directory")
        if problem:
            print(problem, file=sys.stderr)
            return 2
        for path in export(args.study_dir, args.out, args.storage):
            print(f"written: {path}")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
