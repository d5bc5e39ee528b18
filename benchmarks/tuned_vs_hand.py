"""The tuning protocol's test (issue 38; docs/design.md §12): each tuned agent's committed defaults
against its hand defaults, on the test split only, at a suite's budgets (default v4, the standard pages').

    python benchmarks/tuned_vs_hand.py --suite v4 --tuned results/v4 --hand results/v4-hand \\
        --families point_mass reacher navigation --workers 2 --page tuned_vs_hand.md

**The runs.** For every agent with a tuning page (``leaderboards/tuning/<agent>/summary.json``) and
every task of the suite (``--suite``) that is in the test split (grl_bench.harness.splits): the suite's
runs at the agent's defaults, which are the tuned ones, in ``--tuned`` (the pages' own results
folder of this code serves: finished runs are read, not run again; a folder holding runs of other
code is refused before anything runs), and the same runs at the hand defaults in
``--hand``. The hand defaults are the page's ``settings.defaults`` (the searched knobs' values when
the study started), given as ``-o`` options where they differ from the tuned ones. Both sides run
through ``grl_bench.harness.bench.execute``, so they resume, checkpoint and carry provenance.
On a family's tasks only the agents its suite lists are judged (the external page runs three).
``--report`` runs nothing; with it each side may name several folders, each run read from the
first that has it, so one page covers the own families and the external one:

    python benchmarks/tuned_vs_hand.py --suite v4 --report \
        --tuned leaderboards/results/standard leaderboards/results/external \
        --hand leaderboards/tuning/hand leaderboards/tuning/hand-external --page tuned_vs_hand.md

**The report** (``--page`` writes it): per agent, over the test tasks where both sides have every
seed, P(tuned > hand) (grl_bench.harness.scoring.probability_of_improvement: per task the fraction
of (tuned, hand) seed pairs in which tuned scores higher, a tie counting ½, then the mean over
tasks), the IQM of the final normalised scores of each side, and the per-task means. The issue's
target: P ≥ 0.6 for at least 4 of the 6 agents, and the best agent's IQM up. A comparison of runs of
two different source digests (other code) is refused.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench.agent import agent_class
from grl_bench.config import canonical_options, flat_view, search_space
from grl_bench.harness import scoring
from grl_bench.harness.bench import SUITES, done_path, execute, plan, sweep_families
from grl_bench.harness.provenance import git_commit, source_digest, utc_now
from grl_bench.harness.results import RunConfig, RunResult, load_result
from grl_bench.harness.splits import TUNING_PAGES, split_of, tuning_page
from grl_bench.io import atomic_write_bytes

TARGET_P = 0.6
"""P(tuned > hand) an agent must reach (issue 38)."""
TARGET_AGENTS = 4
"""How many of the six tuned agents must reach it."""


def tuned_agents(pages: Path = TUNING_PAGES) -> list[str]:
    """The agents with a committed tuning page, in name order."""
    return sorted(p.parent.name for p in Path(pages).glob("*/summary.json"))


def hand_options(agent: str, pages: Path = TUNING_PAGES) -> dict[str, Any]:
    """The ``-o`` options that turn ``agent``'s defaults back into its hand defaults: every searched
    knob whose value when its study started (the page's ``settings.defaults``) differs from the
    config's default now. ValueError when the agent has no tuning page."""
    page = tuning_page(agent, pages)
    if page is None:
        raise ValueError(f"agent {agent!r} has no tuning page in {pages}; tuned agents: "
                         f"{', '.join(tuned_agents(pages)) or 'none'}")
    cls = agent_class(agent).Config
    now = flat_view(cls())
    hand = page["settings"]["defaults"]
    space = search_space(cls)
    unknown = sorted(h.option for h in space if h.option not in hand)
    if unknown:
        raise ValueError(f"{pages / agent}: its study's defaults lack the searched knobs {', '.join(unknown)} "
                         "(the search space grew after the study); tune again, or compare by hand")
    options = {h.option: hand[h.option] for h in space if now[h.name] != hand[h.option]}
    if not options:
        raise ValueError(f"{pages / agent}: the defaults its study started from are the config's defaults now "
                         f"(is {cls.__name__}.tuned_by set and the tuned values committed?); nothing to compare")
    return canonical_options(cls, options)


def split_runs(agents: list[str], families: list[str], seeds: list[int] | None = None,
              steps: int | None = None, pages: Path = TUNING_PAGES,
              suite: str = "standard") -> tuple[list[RunConfig], list[RunConfig]]:
    """(tuned, hand): ``suite``'s runs of ``agents`` on its test-split tasks of ``families``, and the
    same runs at the hand defaults (``seeds`` and ``steps`` override the suite's, for a quick look;
    the page then says the budget is not the suite's). A family's runs are those of the agents its
    suite lists: the external page runs three of the six tuned agents, so only those three are
    judged on its tasks."""
    tuned: list[RunConfig] = []
    for fam in families:
        listed = {c.agent for c in plan(suite, [fam])}  # the agents the family's suite runs
        tuned += [c for c in plan(suite, [fam], agents=agents, seeds=seeds, steps=steps)
                  if split_of(c.task) == "test" and not c.agent_options and c.agent in listed]
    hand = [dataclasses.replace(c, agent_options=hand_options(c.agent, pages)) for c in tuned]
    return tuned, hand


def _folders(out: Path | Sequence[Path]) -> list[Path]:
    return [Path(out)] if isinstance(out, str | Path) else [Path(o) for o in out]


def _finished(out: Path | Sequence[Path], configs: list[RunConfig]) -> dict[tuple[str, str, int], RunResult]:
    """(agent, task, seed) → the finished run of each config, from the first of the folders ``out``
    that has it (the own families' runs and the external ones live in different folders)."""
    found = {}
    for c in configs:
        for folder in _folders(out):
            p = done_path(folder, c)
            if p is not None:
                found[(c.agent, c.task, c.seed)] = load_result(p)
                break
    return found


def check_same_code(configs: list[RunConfig], out: Path) -> None:
    """ValueError, before anything runs, when ``out`` holds finished runs of ``configs`` made by other
    code than this checkout's (another source digest): their comparison would be refused after hours
    of hand-default runs."""
    here = source_digest()
    other = {r.provenance.source_digest: r.provenance.git_commit for r in _finished(out, configs).values()
             if r.provenance.source_digest != here}
    if other:
        found = ", ".join(f"{d} (commit {c[:10]})" for d, c in sorted(other.items(), key=str))
        raise ValueError(f"{out} holds runs made by other code ({found}; this checkout: {here}); give a "
                         "results folder of this commit, or an empty one")


def compare(tuned: list[RunConfig], hand: list[RunConfig], tuned_dir: Path | Sequence[Path],
            hand_dir: Path | Sequence[Path]) -> list[dict[str, Any]]:
    """One entry per agent, over the tasks both sides finished for every seed of the task (the own
    families have 3 seeds, the external one 5): P(tuned > hand), the mean over those tasks of each
    task's P over its own seeds; both IQMs, over every final normalised score of those tasks pooled;
    the per-task means; and how many planned runs, of either side, are not finished (None values
    without a complete task). Each side's runs are read from its folder, or from the first of its
    folders that has the run. ValueError when the runs were made by different code (source digests,
    a run without one counting as other code)."""
    t_res, h_res = _finished(tuned_dir, tuned), _finished(hand_dir, hand)
    digests = {r.provenance.source_digest for r in [*t_res.values(), *h_res.values()]}
    if len(digests) > 1:
        raise ValueError(f"the runs were made by {len(digests)} different source digests "
                         f"({', '.join(sorted(map(str, digests)))}); compare runs of one commit")
    seeds: dict[tuple[str, str], list[int]] = defaultdict(list)
    for c in tuned:
        seeds[(c.agent, c.task)].append(c.seed)
    out = []
    for agent in dict.fromkeys(c.agent for c in tuned):
        planned = {t: ss for (a, t), ss in seeds.items() if a == agent}
        done = {t: [s for s in ss if (agent, t, s) in t_res and (agent, t, s) in h_res] for t, ss in planned.items()}
        tasks = [t for t, ss in planned.items() if len(done[t]) == len(ss)]
        missing = sum(((agent, t, s) not in t_res) + ((agent, t, s) not in h_res)
                      for t, ss in planned.items() for s in ss)
        entry: dict[str, Any] = {"agent": agent, "tasks": tasks, "p": None, "iqm_tuned": None, "iqm_hand": None,
                                 "missing": missing, "per_task": []}
        if tasks:
            xs = {t: np.array([t_res[(agent, t, s)].final.normalised_score for s in planned[t]]) for t in tasks}
            ys = {t: np.array([h_res[(agent, t, s)].final.normalised_score for s in planned[t]]) for t in tasks}
            p_task = [scoring.probability_of_improvement(xs[t][:, None], ys[t][:, None]) for t in tasks]
            entry.update(p=float(np.mean(p_task)),
                         iqm_tuned=scoring.interquartile_mean(np.concatenate(list(xs.values()))[:, None]),
                         iqm_hand=scoring.interquartile_mean(np.concatenate(list(ys.values()))[:, None]),
                         per_task=[(t, float(xs[t].mean()), float(ys[t].mean()), len(planned[t]), pt)
                                   for t, pt in zip(tasks, p_task, strict=True)])
        out.append(entry)
    return out


def page(entries: list[dict[str, Any]], command: str, standard: bool, suite: str = "standard") -> str:
    """The markdown page of :func:`compare`'s entries (``standard``: at the suite's own budgets)."""
    met = [e["agent"] for e in entries if e["p"] is not None and e["p"] >= TARGET_P]
    judged = [e for e in entries if e["p"] is not None]
    budget = f"suite {suite}'s" if standard else f"**not** suite {suite}'s (--steps or --seeds given)"
    lines = ["# Tuned against hand defaults, on the test split (issue 38)", "",
             f"- commit: `{git_commit()}`", f"- date: {utc_now()}", f"- command: `{command}`", f"- budget: {budget}",
             "", "P(tuned > hand): per task the fraction of seed pairs in which the tuned defaults' final normalised "
             "score is higher (a tie counts ½), mean over the tasks both sides finished for every seed. "
             f"Target: P ≥ {TARGET_P} for at least {TARGET_AGENTS} of the six agents.", "",
             "| agent | test tasks | P(tuned > hand) | IQM tuned | IQM hand | runs not finished (either side) |",
             "|---|---|---|---|---|---|"]
    for e in entries:
        fmt = (lambda v: "—" if v is None else f"{v:.3f}")  # noqa: E731
        lines.append(f"| {e['agent']} | {len(e['tasks'])} | {fmt(e['p'])} | {fmt(e['iqm_tuned'])} | "
                     f"{fmt(e['iqm_hand'])} | {e['missing']} |")
    lines += ["", f"**{len(met)} of {len(judged)} judged agents reach P ≥ {TARGET_P}**"
              + (f" ({', '.join(met)})." if met else "."), "", "## Per task (mean final normalised score)", "",
              "| agent | task | seeds | tuned | hand | P(tuned > hand) |", "|---|---|---|---|---|---|"]
    for e in entries:
        for task, t, h, n, pt in e["per_task"]:
            lines.append(f"| {e['agent']} | {task} | {n} | {t:.3f} | {h:.3f} | {pt:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tuned", type=Path, nargs="+", required=True,
                    help="results folder of the tuned-default runs (bench's); several with --report (each run "
                         "is read from the first that has it)")
    ap.add_argument("--hand", type=Path, nargs="+", required=True,
                    help="results folder of the hand-default runs; several with --report")
    ap.add_argument("--suite", default="v4", choices=SUITES,
                    help="the suite whose runs (budgets, seeds) are compared (default v4, the committed standard "
                         "pages' suite)")
    ap.add_argument("--agents", nargs="+", default=None, help="default: every agent with a tuning page")
    ap.add_argument("--families", nargs="+", default=None, choices=sweep_families(), help="default: every family")
    ap.add_argument("--seeds", nargs="+", type=int, default=None, help="default: the suite's")
    ap.add_argument("--steps", type=int, default=None, help="default: the suite's budget")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--report", action="store_true", help="run nothing; report the finished runs")
    ap.add_argument("--page", type=Path, default=None, help="write the report here (markdown)")
    args = ap.parse_args(argv)
    agents = args.agents or tuned_agents()
    if not agents:
        sys.exit("no agent has a tuning page (leaderboards/tuning/<agent>/summary.json); nothing to compare")
    try:
        tuned, hand = split_runs(agents, args.families or sweep_families(), args.seeds, args.steps,
                                 suite=args.suite)
    except (KeyError, ValueError) as exc:
        sys.exit(f"error: {exc}")
    if not args.report:
        if len(args.tuned) > 1 or len(args.hand) > 1:
            sys.exit(f"error: several --tuned ({len(args.tuned)}) or --hand ({len(args.hand)}) folders need "
                     "--report: runs are written into one folder per side")
        try:
            check_same_code(tuned, args.tuned[0])
            check_same_code(hand, args.hand[0])
        except ValueError as exc:
            sys.exit(f"error: {exc}")
        execute(tuned, args.tuned[0], workers=args.workers, progress=False)
        execute(hand, args.hand[0], workers=args.workers, progress=False)
    command = "python benchmarks/tuned_vs_hand.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    try:
        entries = compare(tuned, hand, args.tuned, args.hand)
    except ValueError as exc:
        sys.exit(f"error: {exc}")
    text = page(entries, command, args.seeds is None and args.steps is None,
                args.suite)
    print(text)
    if args.page is not None:
        atomic_write_bytes(args.page, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
