"""The Markdown pages (family pages, summary) with their provenance, and :func:`render_leaderboards`,
which writes them with their plots (docs/design.md §6)."""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench import scoring
from grl_bench.io import atomic_write_bytes
from grl_bench.leaderboard.fmt import (
    _family_order,
    _fmt,
    _fmt_ci,
    _fmt_count,
    _fmt_range,
    _fmt_value,
    _slug,
    _table,
)
from grl_bench.leaderboard.plots import (
    PLOTS,
    _colours,
    _figure,
    _plot_action_dim,
    _plot_curves,
    _plot_seeds,
    _save,
)
from grl_bench.leaderboard.published import PUBLISHED_SCORES_PATH, _published_lines, load_published_scores
from grl_bench.leaderboard.rows import (
    BASELINES,
    CONFIDENCE,
    REPS,
    SEED,
    Row,
    _action_dim_series,
    _median,
    _poi_matrices,
    _rng,
    _scope_matrices,
    leaderboard_rows,
)
from grl_bench.leaderboard.runs import Run, collect_results
from grl_bench.provenance import Machine, git_commit, package_versions, utc_now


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


def _provenance_lines(prov: Mapping[str, Any], runs: Sequence[Run], results_dir: Path) -> list[str]:
    lines = ["## Provenance", ""]
    for key, label in (("commit", "commit"), ("suite", "suite"), ("command", "command"), ("date", "date"),
                       ("machine", "machine"), ("versions", "package versions")):
        value = _fmt_prov_value(prov.get(key))
        lines.append(f"- {label}: `{value}`" if key in ("commit", "command") else f"- {label}: {value}")
    for key in prov:
        if key not in ("commit", "suite", "command", "date", "machine", "versions"):
            lines.append(f"- {key}: {_fmt_prov_value(prov[key])}")
    lines.append(f"- results: {len(runs)} run{'s' if len(runs) != 1 else ''} read from `{results_dir}`")
    if runs:
        lines.append(f"- commits of the runs: {_counted(Counter(r.commit for r in runs))}")
        dates = sorted(r.date for r in runs)
        lines.append(f"- dates of the runs: {dates[0]}" + (f" … {dates[-1]}" if dates[-1] != dates[0] else ""))
        lines.append(f"- machines of the runs: {_counted(Counter(r.machine for r in runs))}")
        timed = [r.total_s for r in runs if r.total_s is not None]
        if timed:
            lines.append(f"- compute: {sum(timed) / 3600:.2f} h summed over {len(timed)} timed runs (one process "
                         f"each; divide by the workers for wall time)")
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
def _row_cells(row: Row, with_score: bool) -> list[object]:
    iqm = _fmt_ci(row.iqm)
    if row.iqm is not None and row.scored < row.seeds:
        iqm += f" ({row.scored} of {row.seeds} seeds)†"
    per_seed = ", ".join(_fmt(r.normalised, 2) for r in row.runs)
    cells: list[object] = [row.task, row.action_dim, row.agent, iqm, per_seed, _fmt_value(row.median_return)]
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


def row_header(with_score: bool = False) -> list[str]:
    """Column names of a family page's results table."""
    head = ["task", "d_a", "agent", "normalised IQM [95% CI]", "per-seed normalised", "median return"]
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


def _mixed_notes(rows: Sequence[Row]) -> list[str]:
    out = []
    for row in rows:
        budgets = {r.steps for r in row.runs}
        repeats = {r.action_repeat for r in row.runs}
        if len(budgets) > 1 or len(repeats) > 1:
            out.append(f"- **mixed settings**: {row.task} × {row.agent} pools seeds with budgets "
                       f"{sorted(budgets, key=str)} and action repeats {sorted(repeats, key=str)}; compare with care.")
    return out


def _family_page(family: str, rows: Sequence[Row], prov: Mapping[str, Any], results_dir: Path,
                 plots: Mapping[str, Path], published: tuple[dict[str, Any] | None, str | None] | None,
                 published_path: str | Path | None) -> str:
    runs = [r for row in rows for r in row.runs]
    tasks = sorted({(row.action_dim, row.task) for row in rows})
    with_score = any(row.score_kind != "return" for row in rows)
    lines = [f"# grl-bench leaderboard — {family}", ""]
    lines += _provenance_lines(prov, runs, results_dir)
    lines += [f"![normalised score vs action dimension — {family}]({PLOTS}/{plots['action_dim'].name})", "",
              f"*Final normalised score against action dimension ({family}): at each d_a the IQM over seeds × "
              "tasks with a 95 % stratified-bootstrap interval, one line per agent; 0 = random policy, "
              "1 = reference (oracle). Runs without a normalised score are not plotted.*", "",
              "## Results", "",
              "One row per (task, agent). Normalised score (R − R_random) / (R_oracle − R_random)"
              + (" (SPL for navigation)" if family == "navigation" else "")
              + " of the final greedy evaluation: IQM over seeds [95 % stratified-bootstrap interval]; "
              "median return = median over seeds of the final mean evaluation return; "
              "µs / env step = median over seeds of the wall time per env step (training, without evaluation); "
              "wall s / run and particles = medians over seeds.", ""]
    lines += _table(row_header(with_score), [_row_cells(row, with_score) for row in rows])
    lines += ["", "## Tasks", ""]
    for d_a, task in tasks:
        kind = next(row.score_kind for row in rows if row.task == task)
        lines += [f"### {task} (d_a = {d_a}, score: {kind})", "",
                  f"![learning curves — {task}]({PLOTS}/{plots['curve:' + task].name}) "
                  f"![per-seed final scores — {task}]({PLOTS}/{plots['seeds:' + task].name})", ""]
    if family == "external":
        lines += _published_lines(*(published or (None, "not loaded")), published_path, rows)
    notes = _na_notes(rows) + _mixed_notes(rows)
    notes.append("- Agents are listed on the tasks they ran; a missing row means no result file for that pair.")
    lines += ["## Notes", "", *notes, ""]
    return "\n".join(lines)


def _summary_page(rows: Sequence[Row], prov: Mapping[str, Any], results_dir: Path, families: Sequence[str],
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
                  "seeds × tasks (rliable; `grl_bench.scoring.aggregate_table`), with 95 % stratified-bootstrap "
                  "intervals. **Each agent is aggregated only over the tasks it ran** (column *tasks*: how many of "
                  "the scope's tasks with normalised scores); agents with different task sets are not strictly "
                  "comparable. Runs without a normalised score (n/a) are excluded.", ""]
        notes: list[str] = []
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
            order = sorted(table, key=lambda a: (-table[a]["iqm"][0], a))
            lines += _table(["agent", "tasks", "runs", "IQM [95% CI]", "median [95% CI]", "mean [95% CI]",
                             "optimality gap [95% CI]"],
                            [[a, f"{len(mats[a][1])} of {len(scope_tasks)}", mats[a][0].size,
                              *(_fmt_ci(table[a][m]) for m in scoring.METRICS)] for a in order])
            lines.append("")
            for a in order:
                missing = sorted(set(scope_tasks) - set(mats[a][1]))
                if missing:
                    lines.append(f"- {a}: not over {', '.join(missing)} (no run or no normalised score)")
                if mats[a][2]:
                    notes.append(f"- {scope}, {a}: unequal numbers of scored seeds per task; each task keeps its "
                                 f"lowest {mats[a][0].shape[0]} seeds for the (runs × tasks) matrix.")
            lines.append("")
        lines += _poi_lines(rows, families, reps)
        lines += ["## Pages", ""] + [f"- [{f}]({f}.md)" for f in families] + [""]
        lines += ["## Notes", "", *notes, *_na_notes(rows), *_mixed_notes(rows), ""]
    lines += ["## Skipped files", ""]
    lines += [f"- `{p}`" for p in problems] if problems else ["None."]
    lines.append("")
    return "\n".join(lines)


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
            cells: list[object] = [agent]
            for scope, scope_rows in scopes:
                mats = _poi_matrices(scope_rows, agent, base)
                if mats is None:
                    cells.append("—")
                    continue
                x, y, k = mats
                ci = scoring.stratified_bootstrap_ci(scoring._probability_of_improvement, x, y, reps=reps,
                                                     confidence=CONFIDENCE, vectorised=True,
                                                     random_state=_rng("poi", scope, agent, base))
                cells.append(f"{_fmt_ci(ci, 2)} ({k})")
            table.append(cells)
        lines += [f"### vs {base}", ""]
        lines += _table(["agent X", *(s for s, _ in scopes)], table) if table else ["No other agent ran."]
        lines.append("")
    return lines


# ------------------------------------------------------------------------ entry point
def render_leaderboards(results_dir: str | Path, out_dir: str | Path, provenance: Mapping[str, Any],
                        published_scores: str | Path | None = PUBLISHED_SCORES_PATH, reps: int = REPS,
                        collected: tuple[Sequence[Run], Sequence[str]] | None = None) -> list[Path]:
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

    Skipped files (see :func:`collect_results`) are listed on the summary page.
    """
    results_dir, out = Path(results_dir), Path(out_dir)
    runs, problems = collected if collected is not None else collect_results(results_dir)
    rows = leaderboard_rows(runs, reps=reps)
    prov = _fill_provenance(provenance)
    families = _family_order(r.family for r in rows)
    agents = sorted({r.agent for r in rows})
    colours = _colours(agents)
    plot_dir = out / PLOTS
    written_plots: list[Path] = []
    pages: list[Path] = []

    def plot(fn: Callable[..., Path], path: Path, *args: Any) -> Path:
        written_plots.append(fn(path, *args))
        return path

    series = {f: _action_dim_series(rows, f, reps) for f in families}
    headline = None
    if rows:
        ncols = min(len(families), 2)
        nrows = math.ceil(len(families) / ncols)
        fig = _figure(5.2 * ncols, 3.9 * nrows + 0.5)
        axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
        for ax, fam in zip(axes, families, strict=False):
            _plot_action_dim(ax, series[fam], agents, colours, fam)
        for ax in axes[len(families):]:
            ax.set_visible(False)
        handles, labels = axes[0].get_legend_handles_labels()
        for ax in axes[1:len(families)]:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                if lab not in labels:
                    handles.append(h)
                    labels.append(lab)
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 4), fontsize=8)
        fig.suptitle("grl-bench: final normalised score vs action dimension", fontsize=11)
        headline = plot(lambda p, f: _save(f, p), plot_dir / "action_dim.png", fig)

    published = load_published_scores(published_scores) if "external" in families else None
    for fam in families:
        fam_rows = [r for r in rows if r.family == fam]
        paths: dict[str, Path] = {}
        fig = _figure(6.0, 4.2)
        _plot_action_dim(fig.subplots(), series[fam], agents, colours, f"{fam}: final normalised score vs d_a")
        if series[fam]:
            fig.axes[0].legend(fontsize=8)
        paths["action_dim"] = plot(lambda p, f: _save(f, p), plot_dir / f"{_slug(fam)}__action_dim.png", fig)
        for task in sorted({r.task for r in fam_rows}):
            task_rows = [r for r in fam_rows if r.task == task]
            task_runs = [run for r in task_rows for run in r.runs]
            curve_norm = all(p[1] is not None for run in task_runs for p in run.curve)
            final_norm = all(run.normalised is not None for run in task_runs)
            paths["curve:" + task] = plot(_plot_curves, plot_dir / f"{_slug(task)}__curve.png", task, task_rows,
                                          agents, colours, curve_norm, reps)
            paths["seeds:" + task] = plot(_plot_seeds, plot_dir / f"{_slug(task)}__seeds.png", task, task_rows,
                                          agents, colours, final_norm)
        text = _family_page(fam, fam_rows, prov, results_dir, paths, published, published_scores)
        page = out / f"{_slug(fam)}.md"
        atomic_write_bytes(page, text.encode("utf-8"))
        pages.append(page)

    summary = out / "summary.md"
    text = _summary_page(rows, prov, results_dir, families, problems, reps, headline or plot_dir / "action_dim.png")
    atomic_write_bytes(summary, text.encode("utf-8"))
    return [summary, *pages, *written_plots]
