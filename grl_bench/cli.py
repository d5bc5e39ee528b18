"""The ``grl-bench`` command line: list, run, demo, references (and the harness commands)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from grl_bench.cli_paths import check_out_dir
from grl_bench.cli_tune import add_tune_parsers

DEMO: dict[str, Any] = {
    "task": "grl_bench/Navigation-Polar-v0",
    "agent": "field_policy_gradient",
    "seed": 0,
    "steps": 3000,
    "action_repeat": 1,
    "eval_every": 1000,
    "eval_episodes": 5,
    # Every hyperparameter of FieldPolicyGradientConfig, pinned at the values the demo was measured
    # with (README, "The two commands"), so that a change of an agent or field default cannot
    # change the demo. tests/test_cli.py checks that these cover every field of the config.
    "options": {
        "gamma": 0.8, "capacity": 1000, "noise_variance": 0.5, "signal_variance": 4.0, "prior_mean": 0.0,
        "state_lengthscale": 1.0, "action_lengthscale": 0.5, "lengthscale_rule": "fixed", "tau": 0.6, "eta": 0.5,
        "novelty": 0.0, "eviction": "lru",
        "clip_targets": True, "replay_per_step": 0, "n_step": 8, "replay_capacity": 20000, "ard_every": 0,
        "ard_subset": 200, "ard_min_lengthscale": 0.05, "ard_max_signal_variance": 1000.0, "ard_prior_width": 0.0,
        "step_size": 0.05, "temperature": 0.1, "langevin_steps": 20, "n_chains": 8, "metropolis": True,
        "greedy_temperature_factor": 0.1, "explore_hold_prob": 0.0, "explore_hold_decisions": 10,
        "ucb_bonus": 0.0, "elite_starts": 0, "temperature_spread": 0.0, "action_kernel": "product",
        "pg_lr": 30.0, "return_horizon": 20, "update_every": 25, "baseline": "value", "baseline_rate": 0.01,
        "value_capacity": 300, "score_chains": 8, "score_keep": 5, "max_energy_step": 4.0,
        "update_threshold": 0.001,
        # issue 22's options, at the values that leave the demo as it was measured
        "prior_mean_rule": "fixed", "data_lengthscale": 0.5, "rescale_every": 1000, "scale_fit_width": 0.0,
        "baseline_weight": 1.0, "gradient_scale": 1.0, "train_gradient": True,
        # issue 37's options, at the values that leave the demo as it was measured
        "tau_rule": "fixed", "fill_tau": 0.95, "field_solver": "exact", "solver_block": 32, "solver_steps": 2,
        "gamma_rule": "fixed", "pg_parameters": "values", "novelty_reward": 0.0,
        # issue 39's: the chains in float64, as the demo was measured
        "single_precision": False,
    },
}
"""The default main job (``grl-bench demo``, ``make demo``): the direct field policy gradient
(Ch. 7a §6, Solution 5) on the GRL paper's navigation domain, recorded. It learns visibly within
about two minutes on one core: normalised SPL 0 at the start, above 0.5 at the end at this seed."""


_DEMO_DESCRIPTION = (f"The default main job: {DEMO['agent']} on {DEMO['task']} at seed {DEMO['seed']} with every "
                     "hyperparameter pinned (grl_bench.cli.DEMO), recorded to <out>/demo.rrd (field heatmaps, "
                     "Langevin chains, rollout); prints the score at the start and at the end.")


def demo_options() -> list[str]:
    """The demo's hyperparameters as ``key=value`` strings (what ``-o`` takes)."""
    return [f"{k}={v}" for k, v in DEMO["options"].items()]


def demo_command(out: str = "results/demo", record: bool = True) -> list[str]:
    """The ``grl-bench run`` argument list equivalent to ``grl-bench demo --out OUT``."""
    argv = ["run", "--task", str(DEMO["task"]), "--agent", str(DEMO["agent"]), "--seed", str(DEMO["seed"]),
            "--steps", str(DEMO["steps"]), "--action-repeat", str(DEMO["action_repeat"]),
            "--eval-every", str(DEMO["eval_every"]), "--eval-episodes", str(DEMO["eval_episodes"]), "--out", out]
    if record:
        argv += ["--record", str(Path(out) / "demo.rrd")]
    for o in demo_options():
        argv += ["-o", o]
    return argv


def _cmd_list(args: argparse.Namespace) -> int:
    from grl_bench.agent import agent_class, agent_names
    from grl_bench.envs import listed_external_ids, task_registry, task_spec

    print(f"{'task id':40s} {'d_a':>4s}  {'family':11s} tags")
    for spec in sorted(task_registry().values(), key=lambda s: (s.family, s.action_dim, s.id)):
        print(f"{spec.id:40s} {spec.action_dim:4d}  {spec.family:11s} {', '.join(spec.tags)}")
    for tid in listed_external_ids():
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


def _cmd_describe(args: argparse.Namespace) -> int:
    import json

    from grl_bench.agent import describe_agent

    try:
        info = describe_agent(args.agent)
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2
    except ImportError as exc:
        print(f"error: agent {args.agent!r} cannot be imported: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info, indent=2, ensure_ascii=False))
        return 0
    hp = info["hyperparameters"]
    print(f"agent: {info['agent']}  ({info['class']})")
    print(f"description: {info['description'] or '—'}")
    print(f"chapter section: {info['section'] or '— (cites no section of Ch. 7a)'}")
    print(f"config: {info['config']}, {len(hp)} hyperparameter{'s' if len(hp) != 1 else ''}")
    print("defaults: " + (f"the searched ones tuned by {info['tuned_by']} (issue 38), the rest by hand"
                          if info["tuned_by"] else "set by hand (no tuning page)"))
    if info["parts"]:
        print("parts:")
        for part in info["parts"]:
            changed = ", ".join(f"{k}={v!r}" for k, v in part["defaults_changed"].items())
            print(f"  {part['name']:10s} {part['config']} ({part['module']}): {part['doc']}"
                  + (f" Defaults changed here: {changed}." if changed else ""))
    if not hp:
        print("hyperparameters: none")
        return 0
    print()
    rows = [["hyperparameter", "-o name", "type", "default", "constraint", "search space", "meaning"]]
    rows += [[h["name"], h["option"], h["type"], repr(h["default"]), h["constraint"] or "—", h["search"] or "—",
              h["doc"] or "—"] for h in hp]
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r[:6], widths, strict=True)) + "  " + r[6])
    from grl_bench.harness.results import option_text

    first = hp[0]
    qualified = f" (or -o {first['name']}=...)" if first["name"] != first["option"] else ""
    print(f"\nSet one with -o NAME=VALUE, e.g. grl-bench run ... -o {first['option']}={option_text(first['default'])}"
          f"{qualified}; a rule that ties two fields is checked when the config is built.")
    searched = sum(h["search"] is not None for h in hp)
    if searched:
        print(f"grl-bench tune {info['agent']} samples the {searched} search space(s) above (docs/design.md §12).")
    return 0


def _run(task: str, agent: str, seed: int, steps: int, out: Path, options: list[str], action_repeat: int | None,
         eval_every: int, eval_episodes: int, record: str | None, progress: bool, overwrite: bool = False) -> int:
    from grl_bench.agent import TaskUnsupportedError, agent_options, make_agent
    from grl_bench.envs import make_env, task_spec
    from grl_bench.harness.runner import RunConfig, run

    try:
        task_spec(task)
        overrides = agent_options(agent, options)  # parsed once: the run records these typed values
        cfg = RunConfig(task=task, agent=agent, seed=seed, steps=steps, action_repeat=action_repeat,
                        eval_every=eval_every, eval_episodes=eval_episodes, agent_options=overrides)
    except (KeyError, ValueError, TypeError) as exc:
        print(f"error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    problem = check_out_dir(out, cfg.file_stem)
    if problem:
        print(problem, file=sys.stderr)
        return 2
    from grl_bench.harness.results import RunExistsError, check_can_write

    try:
        check_can_write(out / f"{cfg.file_stem}.json", cfg, overwrite)
    except RunExistsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    def unsupported(exc: TaskUnsupportedError) -> int:
        where = "" if task in str(exc) else f" (task {task}, agent {agent})"
        print(f"error: {exc}{where}", file=sys.stderr)
        return 2

    recorder = None
    if record:
        from grl_bench.harness.recording import RerunRecorder, check_record_path

        check_record_path(record)
        probe = make_env(task)  # the recorder replaces the file when it opens: first build the agent once
        try:
            make_agent(agent, probe, overrides=overrides)
        except TaskUnsupportedError as exc:
            return unsupported(exc)
        finally:
            probe.close()
        recorder = RerunRecorder(record, task)
    try:
        result = run(cfg, out_dir=out, recorder=recorder, progress=progress, overwrite=overwrite)
    except TaskUnsupportedError as exc:
        return unsupported(exc)
    fin = result.final
    norm = fin.normalised_score
    start = result.curve[0]
    print(f"{cfg.run_name}: score at the start {_score(start.mean_score, start.normalised_score)}"
          f" -> at the end {_score(fin.mean_score, norm)}")
    print(f"{cfg.run_name}: final score {fin.mean_score:.3f}"
          + (f" (normalised {norm:.3f})" if norm is not None else "")
          + f", {result.env_steps} env steps, {result.decisions} decisions, {result.particles} particles,"
          f" {result.timings.total_s:.1f} s")
    print(f"result: {result.path}")
    if record:
        print(f"recording: {record}  (open with: rerun {record})")
    return 0


def _score(mean_score: float, normalised: float | None) -> str:
    return f"{mean_score:.3f}" + (f" (normalised {normalised:.3f})" if normalised is not None else "")


def _cmd_run(args: argparse.Namespace) -> int:
    return _run(args.task, args.agent, args.seed, args.steps, Path(args.out), args.option or [], args.action_repeat,
                args.eval_every, args.eval_episodes, args.record, not args.no_progress, args.overwrite)


def _cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    record = None if args.no_record else str(out / "demo.rrd")
    print(f"demo: {DEMO['agent']} on {DEMO['task']}, seed {DEMO['seed']}, {args.steps} env steps (= decisions),"
          " every hyperparameter pinned in grl_bench.cli.DEMO")
    return _run(str(DEMO["task"]), str(DEMO["agent"]), int(DEMO["seed"]), args.steps, out, demo_options(),
                int(DEMO["action_repeat"]), int(DEMO["eval_every"]), args.eval_episodes, record,
                not args.no_progress, overwrite=True)  # the demo's folder is its own: a rerun replaces it


def _cmd_references(args: argparse.Namespace) -> int:
    from grl_bench.envs import listed_external_ids, task_registry
    from grl_bench.harness.references import REFERENCES_PATH, measure_references

    ids = args.tasks or sorted(task_registry()) + listed_external_ids()
    refs = measure_references(ids, repeats=args.repeats, seed=args.seed, starts=args.starts)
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
    from grl_bench.harness.bench import execute, plan

    try:
        configs = plan(args.suite, args.families, args.tasks, args.agents, args.seeds, args.steps)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not configs:
        print(f"error: suite {args.suite!r} has no runs for these filters", file=sys.stderr)
        return 2
    if args.ray_address and args.executor != "ray":
        print(f"error: --ray-address {args.ray_address!r} is for --executor ray (the executor is "
              f"{args.executor!r})", file=sys.stderr)
        return 2
    problem = check_out_dir(Path(args.out))
    if problem:
        print(problem, file=sys.stderr)
        return 2
    try:
        counts = execute(configs, args.out, workers=args.workers, executor=args.executor,
                         ray_address=args.ray_address, progress=not args.no_progress, overwrite=args.overwrite,
                         checkpoint_every_s=None if args.checkpoint_every == 0 else args.checkpoint_every)
    except ValueError as exc:  # RunExistsError, a bad executor or Ray address: nothing has run
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"bench: {counts['done']} run, {counts['skipped']} skipped (already done), {counts['failed']} failed")
    return 1 if counts["failed"] else 0


DIRTY_FILES_KEY = "uncommitted files"
"""Provenance key of a page: the files of the render's code and inputs that differ from its commit."""


def _render_provenance(args: argparse.Namespace, inputs: list[Path]) -> dict[str, Any] | str:
    """The provenance of pages rendered now from ``inputs`` (commit, dirty files, suite, command,
    machine, versions), or the one-line error when the render's code or inputs are uncommitted and
    ``--allow-dirty`` was not given."""
    from grl_bench.harness.provenance import RENDER_CODE, host_description, package_versions, render_tree

    commit, dirty = render_tree(inputs)
    if dirty and not args.allow_dirty:
        shown = ", ".join(dirty[:5]) + (f" (and {len(dirty) - 5} more)" if len(dirty) > 5 else "")
        return (f"error: the tree has uncommitted changes that this render depends on ({shown}); a page records "
                "the commit it is rendered from, so commit or stash them, or give --allow-dirty (the page then "
                "lists these files)")
    return {"commit": commit, "suite": args.suite, "command": " ".join(["grl-bench", *sys.argv[1:]]),
            "machine": host_description(), "versions": package_versions(),
            DIRTY_FILES_KEY: ", ".join(f"`{f}`" for f in dirty) if dirty else
            f"none (the code, {', '.join(RENDER_CODE)}, and the files read are as committed)"}


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from grl_bench.harness.leaderboard import collect_results, render_leaderboards

    for d in [args.results_dir, *args.also]:
        if not Path(d).is_dir():
            print(f"error: results directory {d} does not exist", file=sys.stderr)
            return 2
    problem = check_out_dir(Path(args.out), contents="the pages are written into a directory "
                             "(<out>/summary.md, <out>/<family>.md, <out>/plots/)")
    if problem:
        print(problem, file=sys.stderr)
        return 2
    provenance = _render_provenance(args, [Path(args.results_dir), *map(Path, args.also), Path(args.published)])
    if isinstance(provenance, str):
        print(provenance, file=sys.stderr)
        return 2
    provenance["results_dir"] = str(args.results_dir) + "".join(f"; also {d}" for d in args.also)
    from grl_bench.harness.bench import SESSIONS_FILE, sweep_wall_time

    logged = sweep_wall_time(Path(args.results_dir))
    if logged is not None:
        provenance["wall_time_s"] = logged[0]
        provenance["workers"] = "/".join(map(str, logged[1]))
        provenance["wall_time_source"] = f"{args.results_dir}/{SESSIONS_FILE} (written by grl-bench bench)"
    runs, problems = collect_results(Path(args.results_dir))
    for d in args.also:  # the same (task, agent, seed) twice is a problem line, as within one directory
        seen = {(r.task, r.agent, r.seed): r.path for r in runs}
        more, more_problems = collect_results(Path(d))
        problems += more_problems
        for r in more:
            key = (r.task, r.agent, r.seed)
            if key in seen:
                problems.append(f"{r.path}: duplicate of {seen[key]} (task {r.task}, agent {r.agent}, seed {r.seed}); "
                                "skipped")
            else:
                runs.append(r)
    written = render_leaderboards(Path(args.results_dir), Path(args.out), provenance,
                                  published_scores=Path(args.published), collected=(runs, problems))
    for p in problems:
        print(f"skipped: {p}", file=sys.stderr)
    for w in written:
        print(f"written: {w}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from grl_bench.harness.leaderboard import PUBLISHED_SCORES_PATH, render_leaderboards
    from grl_bench.harness.leaderboard.compare import (
        YOURS,
        compare,
        describe_comparison,
        refusal_summary,
        results_label,
    )

    try:
        found = compare(args.page, args.results_dir)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.resolve() == found.page.pages.resolve():
        print(f"error: --out {args.out!r} is where the committed {args.page} page lives; a comparison is written "
              "beside it, so give another directory", file=sys.stderr)
        return 2
    if not found.yours:
        n = len(found.refused) + len(found.your_problems)
        print(f"error: none of the {n} file(s) in {args.results_dir} can join the {args.page} page: "
              f"{refusal_summary([*found.refused, *found.your_problems])}", file=sys.stderr)
        return 2
    problem = check_out_dir(out, contents="the pages are written into a directory (<out>/summary.md, "
                             "<out>/<family>.md, <out>/plots/)")
    if problem:
        print(problem, file=sys.stderr)
        return 2
    for line in found.your_problems:
        print(f"skipped: {line}", file=sys.stderr)
    for line in found.refused:
        print(line, file=sys.stderr)
    args.suite = found.page.suite
    published = Path(args.published) if args.published else PUBLISHED_SCORES_PATH
    provenance = _render_provenance(args, [found.page.results, Path(args.results_dir), published])
    if isinstance(provenance, str):
        print(provenance, file=sys.stderr)
        return 2
    provenance["comparison"] = describe_comparison(found, args.results_dir)
    written = render_leaderboards(found.page.results, out, provenance, published_scores=published,
                                  collected=(found.runs, found.problems),
                                  results_label=results_label(found, args.results_dir))
    for w in written:
        print(f"written: {w}")
    for agent, missing in found.coverage().items():
        print(f"compare: {agent} on the {args.page} page"
              + (f", without runs of {', '.join(missing)}" if missing else ", on every task of the page"))
    print(f"compare: {len(found.yours)} run(s) of yours added to the {args.page} page (rows marked "
          f"'{YOURS.strip()}'), {len(found.refused)} refused; open {out / 'summary.md'}")
    return 0


def _cmd_regress(args: argparse.Namespace) -> int:
    from grl_bench.harness.regression import regress

    command = " ".join(["grl-bench", *sys.argv[1:]]) if sys.argv[0].endswith("grl-bench") else "grl-bench regress"
    problem = check_out_dir(Path(args.out))
    if problem:
        print(problem, file=sys.stderr)
        return 2
    return regress(args.suite, Path(args.baseline), Path(args.out), args.workers, args.update, command)


def _non_negative_float(text: str) -> float:
    """An argparse type: a float ≥ 0, or a usage error naming the bad value."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative; give seconds >= 0 (0: no checkpoints)")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = argparse.ArgumentParser(prog="grl-bench", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    workers = max(1, (os.cpu_count() or 2))

    s = sub.add_parser("list", help="task ids (with d_a and tags) and agents", description="Print every task id "
                       "(action dimension d_a, family, tags) and every agent with its chapter section.")
    s.set_defaults(fn=_cmd_list)

    s = sub.add_parser("describe", help="an agent's chapter section, parts and every hyperparameter",
                       description="Print an agent's chapter section, its parts and a table of every "
                       "hyperparameter (qualified name, -o name, type, default, declared constraint, the first "
                       "sentence of its docstring), read from its config's declarations.")
    s.add_argument("agent", help="agent name (see `grl-bench list`)")
    s.add_argument("--json", action="store_true", help="print the description as JSON (for tools)")
    s.set_defaults(fn=_cmd_describe)

    s = sub.add_parser("run", help="train and evaluate one agent on one task",
                       description="Train one agent on one task, evaluate it greedily along the way, write the "
                       "result JSON into --out and print the score at the start and at the end.")
    s.add_argument("--task", required=True, help="task id, e.g. grl_bench/PointMass-d2-v0 (see `grl-bench list`)")
    s.add_argument("--agent", required=True, help="agent name, e.g. continuous_rf_sarsa (see `grl-bench list`)")
    s.add_argument("--seed", type=int, default=0, help="run seed: the same seed gives the same result (default 0)")
    s.add_argument("--steps", type=int, default=20000, help="budget in env (control) steps (default 20000)")
    s.add_argument("--out", default="results",
                   help="directory for the result file <out>/<run>.json, created if missing (default results)")
    s.add_argument("--action-repeat", type=int, default=None,
                   help="control steps each decision is held for (default: the task's)")
    s.add_argument("--eval-every", type=int, default=5000,
                   help="env steps between greedy evaluations; one also runs at the start and the end (default 5000)")
    s.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation (default 5)")
    s.add_argument("--option", "-o", action="append", metavar="KEY=VALUE",
                   help="agent hyperparameter, validated against the agent's config (repeatable)")
    s.add_argument("--record", default=None, metavar="PATH.rrd", help="write a rerun recording (.rrd) of the run")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--overwrite", action="store_true",
                   help="replace a result file of another run (other budget or options) at the same path")
    s.set_defaults(fn=_cmd_run)

    s = sub.add_parser("demo", help="the default main job: a short recorded run that learns",
                       description=_DEMO_DESCRIPTION)
    s.add_argument("--out", default="results/demo",
                   help="directory for the result file and demo.rrd (default results/demo)")
    s.add_argument("--steps", type=int, default=DEMO["steps"],
                   help=f"budget in env steps, one decision each on navigation (default {DEMO['steps']})")
    s.add_argument("--eval-episodes", type=int, default=DEMO["eval_episodes"],
                   help=f"episodes per evaluation (default {DEMO['eval_episodes']})")
    s.add_argument("--no-record", action="store_true", help="do not write the rerun recording")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(fn=_cmd_demo)

    s = sub.add_parser("references", help="measure random/oracle reference scores into grl_bench/references.json")
    s.add_argument("--tasks", nargs="*", default=None, help="task ids (default: every own and listed external id)")
    s.add_argument("--repeats", type=int, default=50,
                   help="plays of each fixed evaluation start by the random policy (default 50; the oracle: 2)")
    s.add_argument("--starts", type=int, default=10,
                   help="fixed evaluation starts measured (default 10, the most episodes any suite evaluates)")
    s.add_argument("--seed", type=int, default=12345, help="seed of the first random policy (default 12345)")
    s.set_defaults(fn=_cmd_references)

    s = sub.add_parser("bench", help="run a sweep suite (resumable) with a local pool or Ray")
    s.add_argument("--suite", required=True,
                   help="smoke, standard, v4, axis, axis_v4, section7 or full (grl_bench.harness.bench.SUITES)")
    s.add_argument("--families", nargs="*", default=None, help="task families (default: all with a sweep spec)")
    s.add_argument("--tasks", nargs="*", default=None, help="only these task ids of the suite")
    s.add_argument("--agents", nargs="*", default=None, help="only these agents of the suite")
    s.add_argument("--seeds", nargs="*", type=int, default=None, help="only these seeds (default: the suite's)")
    s.add_argument("--steps", type=int, default=None, help="override the suite's budget")
    s.add_argument("--out", required=True, help="directory of the result files; finished runs there are skipped")
    s.add_argument("--workers", type=int, default=workers, help=f"parallel runs (default {workers}, the cores)")
    s.add_argument("--executor", default="local", help="local or ray")
    s.add_argument("--ray-address", default=None, help="address of an existing Ray cluster (default: local Ray)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--overwrite", action="store_true",
                   help="replace result files of other runs (another budget or options) at the same paths")
    s.add_argument("--checkpoint-every", type=_non_negative_float, default=600.0, metavar="SECONDS",
                   help="local workers save a run's state every SECONDS (at an episode end) to <out>/<run>.ckpt, "
                        "and a rerun continues from it (default 600; 0: no checkpoints)")
    s.set_defaults(fn=_cmd_bench)

    s = sub.add_parser("leaderboard", help="render Markdown leaderboards and plots from result files")
    s.add_argument("results_dir", help="directory of result JSON files (searched recursively)")
    s.add_argument("--out", default="leaderboards", help="directory of the pages and plots (default leaderboards)")
    s.add_argument("--suite", default="standard", help="suite name recorded in the provenance")
    s.add_argument("--also", action="append", default=[], metavar="DIR",
                   help="another directory of result files whose runs join the pages (repeatable), e.g. the "
                        "§7 page: its sweep's runs beside the standard grid's; the wall time stated is "
                        "results_dir's sweep's alone")
    s.add_argument("--published", default="leaderboards/published_scores.json",
                   help="published scores shown on the external page (default leaderboards/published_scores.json)")
    s.add_argument("--allow-dirty", action="store_true",
                   help="render although the code (grl_bench/, tasks/, agents/, pyproject.toml) or the files read "
                        "have uncommitted changes; the provenance lists those files")
    s.set_defaults(fn=_cmd_leaderboard)

    s = sub.add_parser("compare", help="a committed page with your runs added as rows of their own",
                       description="Render the committed standard, external or axis page with the runs under "
                       "RESULTS added, each under its agent label marked '(yours)'; the committed rows keep their "
                       "numbers. A run whose task, budget or suite settings do not match the page's runs is refused "
                       "with a one-line reason.")
    s.add_argument("results_dir", metavar="RESULTS", help="directory of your result files (searched recursively), "
                   "e.g. what `grl-bench bench --suite v4 --agents <yours> --out RESULTS` wrote (the standard "
                   "page's suite; the external page's is standard, the axis page's axis)")
    s.add_argument("--page", required=True, choices=("standard", "external", "axis"),
                   help="the committed page: standard (leaderboards/), external (leaderboards/external/) or axis "
                        "(leaderboards/axis/)")
    s.add_argument("--out", required=True, help="directory of the comparison pages and plots (created)")
    s.add_argument("--published", default=None,
                   help="published scores shown on the external page (default: the checkout's "
                        "leaderboards/published_scores.json)")
    s.add_argument("--allow-dirty", action="store_true",
                   help="render although the code (grl_bench/, tasks/, agents/, pyproject.toml) or the committed "
                        "runs have uncommitted changes; the provenance lists those files")
    s.set_defaults(fn=_cmd_compare)

    s = sub.add_parser("regress", help="rerun a suite and fail if a score fell below its baseline")
    s.add_argument("--suite", default="smoke", help="suite to rerun (default smoke)")
    s.add_argument("--baseline", default="leaderboards/regression.json",
                   help="baseline scores (default leaderboards/regression.json)")
    s.add_argument("--out", default="results/regress", help="directory of the rerun's result files")
    s.add_argument("--workers", type=int, default=workers, help=f"parallel runs (default {workers}, the cores)")
    s.add_argument("--update", action="store_true", help="write the baseline instead of checking (commit it)")
    s.set_defaults(fn=_cmd_regress)

    add_tune_parsers(sub)

    s = sub.add_parser("recommend", help="the decision tree of Ch. 7a §8.1 for a task's action spec")
    s.add_argument("--task", required=True, help="task id (see `grl-bench list`)")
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

