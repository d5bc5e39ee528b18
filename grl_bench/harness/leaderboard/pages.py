"""The Markdown pages (family pages, summary) with their provenance, and :func:`render_leaderboards`,
which writes them with their plots (docs/design.md §6)."""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from grl_bench.harness import scoring
from grl_bench.harness.bench import low_budgets, same_defaults
from grl_bench.harness.leaderboard.fmt import (
    _family_order,
    _fmt,
    _fmt_ci,
    _fmt_count,
    _fmt_range,
    _fmt_value,
    _slug,
    _table,
    format_duration,
)
from grl_bench.harness.leaderboard.plots import (
    PLOTS,
    _colours,
    _plot_curves,
    _plot_seeds,
    _save,
    family_action_dim_figure,
    headline_figure,
)
from grl_bench.harness.leaderboard.published import PUBLISHED_SCORES_PATH, _published_lines, load_published_scores
from grl_bench.harness.leaderboard.rows import (
    BASELINES,
    CONFIDENCE,
    REFERENCE_AGENT,
    REPS,
    SEED,
    SOLUTIONS,
    Row,
    _action_dim_series,
    _median,
    _scope_matrices,
    leaderboard_rows,
    probability_of_improvement,
)
from grl_bench.harness.leaderboard.runs import Run, collect_results, commit_base, suite_commits, summed_run_time
from grl_bench.harness.provenance import Machine, git_commit, package_versions, utc_now
from grl_bench.harness.splits import tuned_on
from grl_bench.io import atomic_write_bytes


# ------------------------------------------------------------------------ provenance
def _fill_provenance(provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The caller's provenance with commit, suite, date, machine and versions filled in if missing."""
    prov = dict(provenance)
    if "versions" not in prov and "package_versions" in prov:
        prov["versions"] = prov.pop("package_versions")
    if not prov.get("commit"):
        prov["commit"] = git_commit()
    if not prov.get("versions"):
        prov["versions"] = package_versions()
    if not prov.get("suite"):
        versions = prov["versions"]
        suite_version = versions.get("grl-bench") if isinstance(versions, Mapping) else None
        prov["suite"] = f"grl-bench {suite_version}" if suite_version else "grl-bench"
    prov.setdefault("date", utc_now())
    prov.setdefault("machine", Machine.current().label)
    prov.setdefault("command", "not given")
    return prov


def _fmt_prov_value(value: Any) -> str:
    if isinstance(value, Mapping):
        return ", ".join(f"{k} {v}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return " ".join(str(v) for v in value)
    return str(value)


def _counted(counter: Counter[str]) -> str:
    return "; ".join(f"`{k}` ({n} run{'s' if n != 1 else ''})" for k, n in sorted(counter.items()))


WALL_TIME_KEY = "wall_time_s"
"""Provenance key: wall time of the sweep that made the results, in seconds (optional)."""
WORKERS_KEY = "workers"
"""Provenance key: how many workers ran that sweep in parallel (optional)."""
_PROVENANCE_KEYS = ("commit", "suite", "command", "date", "machine", "versions", WALL_TIME_KEY, WORKERS_KEY)


def _commit_line(runs: Sequence[Run]) -> str:
    """"one commit: <sha>" or "MIXED COMMITS: …", and how many runs were made from a dirty tree."""
    commits = suite_commits(runs)
    bases: Counter[str] = Counter()
    dirty = 0
    for commit, n in commits.items():
        base, is_dirty = commit_base(commit)
        bases[base] += n
        dirty += n * is_dirty
    n_runs = sum(commits.values())
    dirt = (f"all {n_runs} runs from a clean tree" if not dirty else
            f"**{dirty} of {n_runs} run{'s' if n_runs != 1 else ''} `+dirty`** (made with uncommitted changes, "
            "so their code may differ from the commit)")
    if len(bases) == 1:
        return f"- commit check: one commit: `{next(iter(bases))}`; {dirt}"
    listed = ", ".join(f"`{b[:12]}` ({n})" for b, n in sorted(bases.items(), key=lambda kv: (-kv[1], kv[0])))
    return (f"- commit check: **MIXED COMMITS**: the {n_runs} runs come from {len(bases)} commits ({listed}); "
            f"compare them with care; {dirt}")


def _compute_lines(prov: Mapping[str, Any], runs: Sequence[Run], page: str) -> list[str]:
    """The page's compute: summed run time of its runs, and the sweep's wall time and workers if given."""
    total, timed, missing = summed_run_time(runs)
    n = len(runs)
    where = f"the {n} run{'s' if n != 1 else ''} on this page"
    if not n:
        compute = "- compute: no runs"
    elif not timed:
        compute = f"- compute: unknown (none of {where} records `timings.total_s`)"
    elif missing:
        compute = (f"- compute: {format_duration(total)} summed over {timed} of {where} (`timings.total_s`, one "
                   f"process per run); {missing} run{'s lack' if missing != 1 else ' lacks'} it: unknown, not counted")
    else:
        compute = f"- compute: {format_duration(total)} summed over {where} (`timings.total_s`, one process per run)"
    scope = "the whole sweep (all pages)" if page != "summary" else "the sweep"
    wall, workers = prov.get(WALL_TIME_KEY), prov.get(WORKERS_KEY)
    on = f" on {workers} worker{'s' if str(workers) != '1' else ''}" if workers not in (None, "") else ""
    if wall in (None, ""):
        line = "- wall time: not recorded" + (f" (workers: {workers})" if on else "")
    else:
        try:
            seconds = float(wall)
        except (TypeError, ValueError):
            seconds = math.nan
        shown = format_duration(seconds) if math.isfinite(seconds) and seconds >= 0 else f"`{wall}` (not seconds)"
        line = f"- wall time: {shown} for {scope}{on or ' (workers: not recorded)'}"
    return [compute, line]


def _provenance_lines(prov: Mapping[str, Any], runs: Sequence[Run], results_dir: Path | str,
                      page: str = "summary") -> list[str]:
    lines = ["## Provenance", ""]
    for key, label in (("commit", "commit"), ("suite", "suite"), ("command", "command"), ("date", "date"),
                       ("machine", "machine"), ("versions", "package versions")):
        value = _fmt_prov_value(prov.get(key))
        lines.append(f"- {label}: `{value}`" if key in ("commit", "command") else f"- {label}: {value}")
    for key in prov:
        if key not in _PROVENANCE_KEYS:
            lines.append(f"- {key}: {_fmt_prov_value(prov[key])}")
    where = results_dir if isinstance(results_dir, str) else f"`{results_dir}`"  # a str: the caller's own words
    lines.append(f"- results: {len(runs)} run{'s' if len(runs) != 1 else ''} read from {where}")
    lines += _compute_lines(prov, runs, page)
    if runs:
        lines.append(f"- commits of the runs: {_counted(suite_commits(runs))}")
        lines.append(_commit_line(runs))
        dates = sorted(r.date for r in runs)
        lines.append(f"- dates of the runs: {dates[0]}" + (f" … {dates[-1]}" if dates[-1] != dates[0] else ""))
        lines.append(f"- machines of the runs: {_counted(Counter(r.machine for r in runs))}")
        per_pkg: dict[str, Counter[str]] = defaultdict(Counter)
        for r in runs:
            for pkg, ver in r.versions:
                per_pkg[pkg][ver] += 1
        if per_pkg:
            parts = []
            for pkg in sorted(per_pkg):
                vers = per_pkg[pkg]
                parts.append(f"{pkg} {next(iter(vers))}" if len(vers) == 1 else
                             f"{pkg} " + " / ".join(f"{v} ({n} runs)" for v, n in sorted(vers.items())))
            lines.append(f"- package versions of the runs: {', '.join(parts)}")
    lines.append(f"- statistics: interquartile mean with {int(CONFIDENCE * 100)} % stratified-bootstrap percentile "
                 f"intervals (rliable; Agarwal et al., 2021), {REPS} replicates, seed {SEED}")
    lines.append("")
    return lines


# ------------------------------------------------------------------------ pages
def row_low_budget(row: Row, lows: Mapping[tuple[str, int], int]) -> int | None:
    """The low budget a row's page reads from its curve (``lows``: grl_bench.harness.bench.low_budgets),
    or None when its suite declares none, its seeds ran different budgets, or it is not below the budget."""
    budgets = {r.steps for r in row.runs}
    if len(budgets) != 1:
        return None
    (steps,) = budgets
    low = lows.get((row.task, steps))
    return low if low is not None and low < steps else None


def _low_cell(row: Row, low: int | None) -> str:
    if low is None:
        return "—"
    label = f"{low // 1000}k" if low % 1000 == 0 else str(low)
    have = sum(r.normalised_at(low) is not None for r in row.runs)
    seeds = f" ({have} of {row.seeds} seeds)" if 0 < have < row.seeds else ""
    return f"{_fmt(row.median_at(low), 2)} at {label}{seeds}"


def _row_cells(row: Row, with_score: bool, low_cell: str | None = None) -> list[object]:
    """The cells of a results row; ``low_cell``: the low-budget column's cell (:func:`_low_cell`), None
    when the table has no such column."""
    iqm = _fmt_ci(row.iqm)
    if row.iqm is not None and row.scored < row.seeds:
        iqm += f" ({row.scored} of {row.seeds} seeds)†"
    per_seed = ", ".join(_fmt(r.normalised, 2) for r in row.runs)
    agent = row.agent + (TUNED_MARK if row.task in tuned_on(row.agent) else "")
    cells: list[object] = [row.task, row.action_dim, agent, iqm, per_seed, _fmt(row.median_auc, 2)]
    if low_cell is not None:
        cells.append(low_cell)
    cells.append(_fmt_value(row.median_return))
    if with_score:
        cells.append(_fmt_value(row.median_score) if row.score_kind != "return" else "= return")
    cells += [
        row.seeds,
        _fmt_range([r.env_steps for r in row.runs]),
        _fmt_range([r.decisions for r in row.runs]),
        _fmt_range([r.action_repeat for r in row.runs]),
        _fmt_count(None if (m := _median(r.us_per_env_step for r in row.runs)) is None else round(m)),
        _fmt_value(_median(r.total_s for r in row.runs)),
        _fmt_count(_median(r.particles for r in row.runs)),
    ]
    return cells


def row_header(with_score: bool = False, with_low: bool = False) -> list[str]:
    """Column names of a family page's results table (``with_low``: the low-budget read-off column)."""
    head = ["task", "d_a", "agent", "normalised IQM [95% CI]", "per-seed normalised", "normalised AUC"]
    head += ["normalised at the low budget"] if with_low else []
    head += ["median return"]
    if with_score:
        head.append("median score")
    return head + ["seeds", "env steps", "decisions", "action repeat", "µs / env step", "wall s / run",
                   "particles"]


def _na_notes(rows: Sequence[Row]) -> list[str]:
    missing = [(row, [r.seed for r in row.runs if r.normalised is None]) for row in rows]
    missing = [(row, seeds) for row, seeds in missing if seeds]
    if not missing:
        return []
    detail = "; ".join(f"{row.task} × {row.agent} (seed{'s' if len(s) > 1 else ''} {', '.join(map(str, s))})"
                       for row, s in missing)
    return [f"- **n/a**: no reference score was available when these runs were made, so they have no normalised "
            f"score; they show \"n/a\", are left out of every normalised aggregate and of the action-dimension "
            f"figure (their raw returns are still shown; † marks an IQM over fewer seeds than the row has): "
            f"{detail}."]


TUNED_MARK = " ‡"
"""Marks an agent on a task its committed tuning study ran on (grl_bench.harness.splits.tuned_on)."""


def _tuned_notes(rows: Sequence[Row]) -> list[str]:
    tuned = sorted({row.agent for row in rows if row.task in tuned_on(row.agent)})
    if not tuned:
        return []
    names = ", ".join(f"`{a}`" for a in tuned)
    lines = [f"- **‡ tuned here**: the tuning studies of {names} ran on the marked tasks (grl-bench tune, the "
             "tuning split; leaderboards/tuning/AGENT), so those rows are no test of the tuned defaults; their other "
             "rows are tasks the studies never read. `sac` and `td3` run their authors' published configurations."]
    older = sorted({row.agent for row in rows if row.agent in tuned and any(same_defaults(r.result) for r in row.runs)})
    if older:
        lines.append(f"- **‡ runs from before the tuning**: the runs of {', '.join(f'`{a}`' for a in older)} on this "
                     "page were made at other defaults than their configs hold now (grl_bench.harness.bench."
                     "same_defaults), i.e. before the tuned defaults were committed: they show the hand defaults.")
    return lines


def _mixed_notes(rows: Sequence[Row]) -> list[str]:
    out = []
    for row in rows:
        budgets = {r.steps for r in row.runs}
        repeats = {r.action_repeat for r in row.runs}
        if len(budgets) > 1 or len(repeats) > 1:
            out.append(f"- **mixed settings**: {row.task} × {row.agent} pools seeds with budgets "
                       f"{sorted(budgets, key=str)} and action repeats {sorted(repeats, key=str)}; compare with care.")
    return out


def _reference_name(family: str) -> str:
    """What score 1 means on a family's page (tasks/external.py: the published maximum)."""
    if family == "external":
        return "published maximum return (dm_control 1000; Gymnasium reward_threshold)"
    return "reference policy's return (the task's oracle)"


def _family_page(family: str, rows: Sequence[Row], prov: Mapping[str, Any], results_dir: Path | str,
                 plots: Mapping[str, Path], published: tuple[dict[str, Any] | None, str | None] | None,
                 published_path: str | Path | None) -> str:
    runs = [r for row in rows for r in row.runs]
    tasks = sorted({(row.action_dim, row.task) for row in rows})
    with_score = any(row.score_kind != "return" for row in rows)
    lines = [f"# grl-bench leaderboard — {family}", ""]
    lines += _provenance_lines(prov, runs, results_dir, family)
    lines += [f"![normalised score vs action dimension — {family}]({PLOTS}/{plots['action_dim'].name})", "",
              f"*Final normalised score against action dimension ({family}): at each d_a the IQM over seeds × "
              "tasks with a 95 % stratified-bootstrap interval, one line per agent; 0 = random policy, "
              f"1 = {_reference_name(family)}. Runs without a normalised score are not plotted.*", "",
              "## Results", "",
              "One row per (task, agent). Normalised score of the final greedy evaluation, "
              f"(R − R_random) / (R_ref − R_random) with R_ref the {_reference_name(family)}"
              + (" (SPL for navigation)" if family == "navigation" else "")
              + ": IQM over seeds [95 % stratified-bootstrap interval]; "
              "normalised AUC = median over seeds of the area under the normalised learning curve divided by "
              "the run's env steps (its mean normalised score over training: sample efficiency beside the final "
              "score); median return = median over seeds of the final mean evaluation return; "
              "µs / env step = median over seeds of the wall time per env step (training, without evaluation); "
              "wall s / run and particles = medians over seeds.", ""]
    table_lows = low_budgets()
    lows = [row_low_budget(row, table_lows) for row in rows]
    with_low = any(low is not None for low in lows)
    if with_low:
        lines += ["**Low budget, read from the curve:** \"normalised at the low budget\" is the median over seeds "
                  "of the normalised score of the evaluation each run made at the suite's `low_budget` env steps "
                  "(the budget an earlier page ran), read from these longer runs — not a run of that budget. An agent "
                  "whose schedule scales with its run is at another point of it there than a run of that budget "
                  "would be: `sac`'s and `td3`'s warm-up and first gradient step come at 10 % of the run's "
                  "decisions (`warmup_fraction`).", ""]
    lines += _table(row_header(with_score, with_low),
                    [_row_cells(row, with_score, _low_cell(row, low) if with_low else None)
                     for row, low in zip(rows, lows, strict=True)])
    lines += ["", "## Tasks", ""]
    for d_a, task in tasks:
        kind = next(row.score_kind for row in rows if row.task == task)
        lines += [f"### {task} (d_a = {d_a}, score: {kind})", "",
                  f"![learning curves — {task}]({PLOTS}/{plots['curve:' + task].name}) "
                  f"![per-seed final scores — {task}]({PLOTS}/{plots['seeds:' + task].name})", ""]
    if family == "external":
        lines += _published_lines(*(published or (None, "not loaded")), published_path, rows)
    notes = _na_notes(rows) + _tuned_notes(rows) + _mixed_notes(rows)
    notes.append("- Agents are listed on the tasks they ran; a missing row means no result file for that pair.")
    lines += ["## Notes", "", *notes, ""]
    return "\n".join(lines)


def _summary_page(rows: Sequence[Row], prov: Mapping[str, Any], results_dir: Path | str, families: Sequence[str],
                  problems: Sequence[str], reps: int, headline: Path) -> str:
    runs = [r for row in rows for r in row.runs]
    lines = ["# grl-bench leaderboard — summary", ""]
    lines += _provenance_lines(prov, runs, results_dir)
    if not rows:
        lines += ["No valid result files were found.", ""]
    else:
        lines += [f"![normalised score vs action dimension]({PLOTS}/{headline.name})", "",
                  "*The suite's headline figure: final normalised score against action dimension, one panel per "
                  "family, one line per agent (IQM over seeds × tasks at each d_a, 95 % stratified-bootstrap "
                  "interval).*", ""]
        lines += ["## Aggregate normalised scores", "",
                  "IQM, median, mean and optimality gap (γ = 1; lower is better) of the final normalised scores over "
                  "seeds × tasks (rliable; `grl_bench.harness.scoring.aggregate_table`), with 95 % "
                  "stratified-bootstrap "
                  "intervals. **Each agent is aggregated only over the tasks it ran** (column *tasks*: how many of "
                  "the scope's tasks with normalised scores); agents with different task sets are not strictly "
                  "comparable. Runs without a normalised score (n/a) are excluded.", ""]
        ref_ran = any(r.agent == REFERENCE_AGENT for r in rows)
        poi_col = f"P(X > {REFERENCE_AGENT})"
        lines += [f"Column *{poi_col}*: the probability of improvement of the row's agent over the reference "
                  f"`{REFERENCE_AGENT}` on the scope's tasks both ran (raw final scores, as in the section "
                  "below; (k) = common tasks; — = none in common).", ""] if ref_ran else [
                  f"`{REFERENCE_AGENT}` has no run here, so the tables have no P(X > {REFERENCE_AGENT}) column.", ""]
        notes: list[str] = []
        aggregates: dict[str, Aggregate] = {}
        scopes = [("all tasks", list(rows))] + [(f, [r for r in rows if r.family == f]) for f in families]
        for scope, scope_rows in scopes:
            lines += [f"### {scope}", ""]
            mats = _scope_matrices(scope_rows, "normalised")
            scope_tasks = sorted({r.task for r in scope_rows})
            if not mats:
                lines += ["No normalised scores in this scope (references missing).", ""]
                continue
            table = scoring.aggregate_table({a: m for a, (m, _, _) in mats.items()}, reps=reps, seed=SEED,
                                            confidence=CONFIDENCE)
            aggregates[scope] = (table, mats)
            order = sorted(table, key=lambda a: (-table[a]["iqm"][0], a))
            header = ["agent", "tasks", "runs", "IQM [95% CI]", "median [95% CI]", "mean [95% CI]",
                      "optimality gap [95% CI]"]
            body = [[a, f"{len(mats[a][1])} of {len(scope_tasks)}", mats[a][0].size,
                     *(_fmt_ci(table[a][m]) for m in scoring.METRICS)] for a in order]
            if ref_ran:
                header.append(poi_col)
                for cells in body:
                    cells.append(_poi_cell(scope_rows, str(cells[0]), REFERENCE_AGENT, scope, reps))
            lines += _table(header, body)
            lines.append("")
            for a in order:
                missing = sorted(set(scope_tasks) - set(mats[a][1]))
                if missing:
                    lines.append(f"- {a}: not over {', '.join(missing)} (no run or no normalised score)")
                if mats[a][2]:
                    notes.append(f"- {scope}, {a}: unequal numbers of scored seeds per task; each task keeps its "
                                 f"lowest {mats[a][0].shape[0]} seeds for the (runs × tasks) matrix.")
            lines.append("")
        lines += _solution_ranking_lines(rows, families, aggregates, reps)
        lines += _poi_lines(rows, families, reps)
        lines += ["## Pages", ""] + [f"- [{f}]({f}.md)" for f in families] + [""]
        lines += ["## Notes", "", *notes, *_na_notes(rows), *_mixed_notes(rows), ""]
    lines += ["## Skipped files", ""]
    lines += [f"- `{p}`" for p in problems] if problems else ["None."]
    lines.append("")
    return "\n".join(lines)


Aggregate = tuple[Mapping[str, Any], Mapping[str, tuple[Any, list[str], bool]]]
"""A scope's aggregate table (agent → metric → interval) and its (runs × tasks) matrices (_scope_matrices)."""


def _solution_ranking_lines(rows: Sequence[Row], families: Sequence[str], aggregates: Mapping[str, Aggregate],
                            reps: int) -> list[str]:
    """Per family, the chapter's five solutions (those that ran) ranked by the IQM of their final
    normalised scores over the family's tasks, each with its probability of improvement over ``sac``.

    ``aggregates``: scope → (aggregate table, matrices) as the summary's aggregate tables computed
    them, so the ranking shows the same intervals without a second bootstrap."""
    if not any(r.agent in SOLUTIONS for r in rows):
        return []
    lines = ["## The five solutions, ranked", "",
             "Per family, the chapter's five solutions ranked by the IQM of their final normalised scores over "
             "seeds × the family's tasks (the aggregate tables above), with the probability of improvement over "
             f"`{REFERENCE_AGENT}` on the tasks both ran (raw final scores; (k) = common tasks). Where two "
             "intervals overlap, their order is not resolved by these seeds.", ""]
    for fam in families:
        fam_rows = [r for r in rows if r.family == fam]
        table, all_mats = aggregates.get(fam, ({}, {}))
        mats = {a: m for a, m in all_mats.items() if a in SOLUTIONS}
        if not mats:
            continue
        order = sorted(mats, key=lambda a: (-table[a]["iqm"][0], a))
        n_tasks = len({r.task for r in fam_rows})
        body = [[i + 1, SOLUTIONS[a], a, f"{len(mats[a][1])} of {n_tasks}", _fmt_ci(table[a]["iqm"]),
                 _poi_cell(fam_rows, a, REFERENCE_AGENT, fam, reps)] for i, a in enumerate(order)]
        lines += [f"### {fam}", ""]
        lines += _table(["rank", "solution", "agent", "tasks", "IQM [95% CI]", f"P(X > {REFERENCE_AGENT})"], body)
        missing = [a for a in SOLUTIONS if a not in mats]
        if missing:
            lines += ["", f"- not run on {fam} (or no normalised score): {', '.join(missing)}"]
        lines.append("")
    return lines


def _poi_cell(rows: Sequence[Row], agent: str, base: str, scope: str, reps: int) -> str:
    """"P [lo, hi] (k)" of ``agent`` over ``base`` on ``rows`` (the scope named ``scope``), "—" for the
    reference itself or when they share no task."""
    poi = None if agent == base else probability_of_improvement(rows, agent, base, scope, reps)
    if poi is None:
        return "—"
    ci, k = poi
    return f"{_fmt_ci(ci, 2)} ({k})"


def _poi_lines(rows: Sequence[Row], families: Sequence[str], reps: int) -> list[str]:
    agents = sorted({r.agent for r in rows})
    baselines = [b for b in BASELINES if b in agents]
    lines = ["## Probability of improvement", ""]
    if not baselines:
        return lines + [f"None of the reference agents ({', '.join(BASELINES)}) ran; no comparison.", ""]
    lines += ["P(X > Y): the probability that a run of agent X scores higher than a run of the reference Y on the "
              "same task, averaged over the tasks both ran (Mann–Whitney U / (n·m); rliable), with a 95 % "
              "stratified-bootstrap interval; (k) = number of common tasks. Computed on the raw final scores — "
              "it compares runs of one task only, so it needs no normalisation. 0.5 = no difference.", ""]
    scopes = [("all tasks", list(rows))] + [(f, [r for r in rows if r.family == f]) for f in families]
    for base in baselines:
        table = []
        for agent in agents:
            if agent == base:
                continue
            table.append([agent, *(_poi_cell(scope_rows, agent, base, scope, reps) for scope, scope_rows in scopes)])
        lines += [f"### vs {base}", ""]
        lines += _table(["agent X", *(s for s, _ in scopes)], table) if table else ["No other agent ran."]
        lines.append("")
    return lines


# ------------------------------------------------------------------------ entry point
def _save_figure(path: Path, fig: Any) -> Path:
    return _save(fig, path)


def render_leaderboards(results_dir: str | Path, out_dir: str | Path, provenance: Mapping[str, Any],
                        published_scores: str | Path | None = PUBLISHED_SCORES_PATH, reps: int = REPS,
                        collected: tuple[Sequence[Run], Sequence[str]] | None = None,
                        results_label: str | None = None) -> list[Path]:
    """Write the family pages, the summary page and their plots; return the written paths.

    Args:
        results_dir: directory searched recursively for result files (only read).
        out_dir: where ``<family>.md``, ``summary.md`` and ``plots/*.png`` go (created).
        provenance: what produced the pages — ``commit``, ``suite``, ``command``, ``date``,
            ``machine``, ``versions`` (missing ones are filled in from this process; other
            keys are listed too).
        published_scores: the published-scores JSON shown on the external page (None or a
            missing file: the section says so and nothing else changes).
        reps: bootstrap replicates of every interval.
        collected: what :func:`collect_results` returned for ``results_dir``, when the caller
            has it already (the files are then not read again).
        results_label: where the runs were read from, as the pages say it (default: ``results_dir``;
            ``grl-bench compare`` names the committed page's directory and the user's).

    Skipped files (see :func:`collect_results`) are listed on the summary page.
    """
    results_dir, out = Path(results_dir), Path(out_dir)
    runs, problems = collected if collected is not None else collect_results(results_dir)
    rows = leaderboard_rows(runs, reps=reps)
    prov = _fill_provenance(provenance)
    families = _family_order(r.family for r in rows)
    shown_dir: Path | str = results_label if results_label is not None else results_dir
    agents = sorted({r.agent for r in rows})
    colours = _colours(agents)
    plot_dir = out / PLOTS
    written_plots: list[Path] = []
    pages: list[Path] = []

    def plot(fn: Callable[..., Path], path: Path, *args: Any) -> Path:
        written_plots.append(fn(path, *args))
        return path

    series = {f: _action_dim_series(rows, f, reps) for f in families}
    ran = {f: {r.agent for r in rows if r.family == f} for f in families}
    headline = None
    if rows:
        headline = plot(_save_figure, plot_dir / "action_dim.png", headline_figure(series, agents, colours, ran))

    published = load_published_scores(published_scores) if "external" in families else None
    for fam in families:
        fam_rows = [r for r in rows if r.family == fam]
        paths: dict[str, Path] = {}
        paths["action_dim"] = plot(_save_figure, plot_dir / f"{_slug(fam)}__action_dim.png",
                                   family_action_dim_figure(fam, series[fam], agents, colours, ran[fam]))
        for task in sorted({r.task for r in fam_rows}):
            task_rows = [r for r in fam_rows if r.task == task]
            task_runs = [run for r in task_rows for run in r.runs]
            curve_norm = all(p[1] is not None for run in task_runs for p in run.curve)
            final_norm = all(run.normalised is not None for run in task_runs)
            paths["curve:" + task] = plot(_plot_curves, plot_dir / f"{_slug(task)}__curve.png", task, task_rows,
                                          agents, colours, curve_norm, reps)
            paths["seeds:" + task] = plot(_plot_seeds, plot_dir / f"{_slug(task)}__seeds.png", task, task_rows,
                                          agents, colours, final_norm)
        text = _family_page(fam, fam_rows, prov, shown_dir, paths, published, published_scores)
        page = out / f"{_slug(fam)}.md"
        atomic_write_bytes(page, text.encode("utf-8"))
        pages.append(page)

    summary = out / "summary.md"
    text = _summary_page(rows, prov, shown_dir, families, problems, reps, headline or plot_dir / "action_dim.png")
    atomic_write_bytes(summary, text.encode("utf-8"))
    return [summary, *pages, *written_plots]
