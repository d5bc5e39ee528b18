"""Leaderboards from result files: Markdown pages and PNG plots (docs/design.md §6).

:func:`collect_results` reads and checks every ``*.json`` under a results directory once,
with :func:`grl_bench.results.load_result`, into :class:`Run` s; :func:`render_leaderboards`
writes

=============================  ===========================================================
``<out>/<family>.md``          one row per (task, agent) of that task family: normalised-score
                               IQM [95 % CI] over seeds, per-seed scores, median return, seeds,
                               env steps, decisions, action repeat, wall time, particles; the
                               family's score-vs-action-dimension figure on top, a learning
                               curve and a per-seed strip plot per task; on the ``external``
                               page also the published scores, in their own table
``<out>/summary.md``           per agent and family (and over all tasks): IQM, median, mean and
                               optimality gap of the normalised scores with intervals
                               (:func:`grl_bench.scoring.aggregate_table`), the probability of
                               improvement over the reference agents, the skipped files
``<out>/plots/*.png``          ``action_dim.png`` (headline, one panel per family),
                               ``<family>__action_dim.png``, ``<task>__curve.png``,
                               ``<task>__seeds.png``
=============================  ===========================================================

Every page starts with its provenance: what the caller passes (commit, suite, command,
date, machine, package versions — missing entries are filled in from this process) and
what the result files on the page say (their distinct commits, dates, machines and
package versions).

Rules chosen here (each is also stated on the pages):

* **Statistics** (rliable, Agarwal et al., 2021): IQM with stratified-bootstrap 95 %
  percentile intervals, :data:`REPS` replicates. Every interval has its own generator seeded
  from (:data:`SEED`, what it describes), so a row never changes when another agent or
  task is added. With one seed an interval collapses to the point.
* **Agent label**: the agent name, plus its hyperparameter overrides (``config.agent_options``)
  in brackets when there are any — runs with different overrides are different entries.
* **Missing references**: a run whose ``normalised_score`` is None shows "n/a" and is
  left out of every normalised aggregate and of the action-dimension figure; its raw
  return is still shown. Learning curves and strip plots of such a task show raw scores.
* **Aggregates over tasks** use only the tasks an agent ran (the ``tasks`` column says how
  many of the scope's tasks that is). :func:`grl_bench.scoring.aggregate_table` needs a
  (runs × tasks) matrix, so when an agent has different numbers of scored seeds on its
  tasks, each task keeps its lowest seeds up to the smallest count (noted on the page).
* **Probability of improvement** (vs ``random`` and vs ``continuous_rf_sarsa``, whichever
  ran) is computed on the tasks both agents ran, from the raw final scores: it compares
  runs of the same task only, so it needs no normalisation and tasks without references
  count too.
* **Action-dimension figure**: at each d_a the IQM over seeds × the family's tasks of that d_a.
* **Learning curves**: when the seeds of a row evaluated at the same number of points, point
  i is placed at the median of their env steps; otherwise each seed is linearly
  interpolated onto the union of the evaluation steps (no extrapolation).
* **Duplicates**: a second file with the same (task, agent label, seed) is reported and
  skipped (files are visited in sorted path order), so no seed counts twice.
* Published scores (``leaderboards/published_scores.json``, transcribed from
  the project's table of published scores) appear only on the external page, in a separate table marked
  "published, not run here"; they never enter our rows, aggregates or plots.

Result files are only read, never written. Plots use matplotlib's Agg canvas directly
(no pyplot, no global backend switch); every file is written atomically.
"""

from __future__ import annotations

import io
import json
import math
import re
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench import scoring
from grl_bench.io import atomic_write_bytes
from grl_bench.provenance import Machine, git_commit, package_versions, utc_now
from grl_bench.results import RunResult, load_result

REPS = 2000
"""Stratified-bootstrap replicates of every interval."""
CONFIDENCE = 0.95
"""Coverage of every interval."""
SEED = 0
"""Root seed of the bootstrap generators."""
BASELINES: tuple[str, ...] = ("random", "continuous_rf_sarsa")
"""Agents the others are compared with by the probability of improvement (those that ran)."""
FAMILY_ORDER: tuple[str, ...] = ("navigation", "point_mass", "reacher", "external")
"""Page order of the known families (others follow alphabetically)."""
PUBLISHED_SCORES_PATH = Path(__file__).resolve().parents[1] / "leaderboards" / "published_scores.json"
"""Default published-scores file (relative to the repository)."""
PUBLISHED_SCHEMA = "grl-bench/published-scores/v1"
PLOTS = "plots"

Interval = tuple[float, float, float]


# ----------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class Run:
    """One result on a leaderboard: its record, its file and the label it is listed under."""

    result: RunResult
    path: str
    agent: str
    """Agent label: name, plus ``[key=value, …]`` for hyperparameter overrides."""

    @property
    def task(self) -> str:
        return self.result.task.id

    @property
    def family(self) -> str:
        return self.result.task.family

    @property
    def action_dim(self) -> int:
        return self.result.task.action_dim

    @property
    def score_kind(self) -> str:
        return self.result.task.score

    @property
    def seed(self) -> int:
        return self.result.seed

    @property
    def steps(self) -> int:
        """Budget (``config.steps``)."""
        return self.result.config.steps

    @property
    def action_repeat(self) -> int | None:
        return self.result.config.action_repeat

    @property
    def env_steps(self) -> int:
        return self.result.env_steps

    @property
    def decisions(self) -> int:
        return self.result.decisions

    @property
    def particles(self) -> int:
        return self.result.particles

    @property
    def normalised(self) -> float | None:
        return self.result.final.normalised_score

    @property
    def score(self) -> float:
        """Final raw score (return, or SPL for navigation)."""
        return self.result.final.mean_score

    @property
    def ret(self) -> float:
        """Final mean evaluation return."""
        return self.result.final.mean_return

    @property
    def us_per_env_step(self) -> float:
        return self.result.timings.per_env_step_us

    @property
    def total_s(self) -> float:
        return self.result.timings.total_s

    @property
    def curve(self) -> tuple[tuple[float, float | None, float], ...]:
        """(env steps, normalised score or None, raw score) per evaluation."""
        return tuple((float(e.env_steps), e.normalised_score, e.mean_score) for e in self.result.curve)

    @property
    def commit(self) -> str:
        return self.result.provenance.git_commit

    @property
    def date(self) -> str:
        return self.result.provenance.date

    @property
    def machine(self) -> str:
        return self.result.provenance.machine.label

    @property
    def versions(self) -> tuple[tuple[str, str], ...]:
        return tuple(sorted(self.result.provenance.versions.items()))


def _agent_label(agent: str, options: Mapping[str, Any]) -> str:
    if not options:
        return agent
    return agent + "[" + ", ".join(f"{k}={options[k]}" for k in sorted(options)) + "]"


def parse_run(data: RunResult | Mapping[str, Any], path: str | Path = "") -> Run:
    """The leaderboard view of a result (a record, or a result file's content, which is checked
    with :meth:`RunResult.from_json`: ValueError naming the schema or the first bad field)."""
    result = data if isinstance(data, RunResult) else RunResult.from_json(data, path)
    return Run(result=result, path=str(path or result.path or ""),
               agent=_agent_label(result.config.agent, result.config.agent_options))


def collect_results(results_dir: str | Path) -> tuple[list[Run], list[str]]:
    """Every valid result file under ``results_dir`` (recursively), and what was skipped.

    Files are read (never written) in sorted path order, each once, with
    :func:`grl_bench.results.load_result`. A file that is not valid JSON, is foreign or of
    another schema, lacks a field or has a bad value, or repeats the (task, agent label,
    seed) of an earlier file is skipped and reported as ``"<path>: <reason>"`` in
    ``problems``; nothing here is fatal.

    Returns:
        (runs, problems): the runs, and one line per skipped file.
    """
    root = Path(results_dir)
    if not root.is_dir():
        return [], [f"{root}: results directory does not exist"]
    runs: list[Run] = []
    problems: list[str] = []
    seen: dict[tuple[str, str, int], Path] = {}
    for path in sorted(p for p in root.rglob("*.json") if p.is_file()):
        try:
            run = parse_run(load_result(path), path)
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError) as exc:
            reason = str(exc)
            prefix = f"{path}: "
            problems.append(prefix + (reason[len(prefix):] if reason.startswith(prefix) else reason))
            continue
        key = (run.task, run.agent, run.seed)
        if key in seen:
            problems.append(f"{path}: duplicate of {seen[key]} (task {run.task}, agent {run.agent}, "
                            f"seed {run.seed}); skipped")
            continue
        seen[key] = path
        runs.append(run)
    return runs, problems


# ------------------------------------------------------------------------ statistics
def _rng(*what: object) -> np.random.Generator:
    """A generator seeded from (SEED, what): stable whatever else is on the leaderboard."""
    text = "\0".join(str(w) for w in what).encode("utf-8")
    return np.random.default_rng(np.random.SeedSequence([SEED, *text]))


def _iqm_ci(matrix: np.ndarray, *what: object, reps: int = REPS) -> Interval:
    """IQM of a (runs × tasks) matrix with its stratified-bootstrap interval."""
    # scoring._iqm is the kernel behind scoring.interquartile_mean, on stacks of matrices.
    return scoring.stratified_bootstrap_ci(scoring._iqm, matrix, reps=reps, confidence=CONFIDENCE,
                                           random_state=_rng("iqm", *what), vectorised=True)


def _rectangular(columns: Sequence[Sequence[float]]) -> tuple[np.ndarray, bool]:
    """(runs × tasks) matrix of the first min-count entries of each column; True if any was cut."""
    k = min(len(c) for c in columns)
    return np.array([list(c[:k]) for c in columns], dtype=np.float64).T, any(len(c) > k for c in columns)


@dataclass(frozen=True)
class Row:
    """One leaderboard row: a (task, agent) pair over its seeds."""

    task: str
    family: str
    action_dim: int
    score_kind: str
    agent: str
    runs: tuple[Run, ...]
    """Sorted by seed."""
    iqm: Interval | None
    """Normalised-score IQM [CI] over the seeds that have one; None if none has."""

    @property
    def seeds(self) -> int:
        return len(self.runs)

    @property
    def scored(self) -> int:
        """Seeds with a normalised score."""
        return sum(r.normalised is not None for r in self.runs)

    @property
    def median_return(self) -> float:
        return float(np.median([r.ret for r in self.runs]))

    @property
    def median_score(self) -> float:
        return float(np.median([r.score for r in self.runs]))


def _median(values: Iterable[float | int | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def leaderboard_rows(runs: Iterable[Run], reps: int = REPS) -> list[Row]:
    """One :class:`Row` per (task, agent), sorted by (d_a, task, IQM descending, agent)."""
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        groups[(run.task, run.agent)].append(run)
    rows = []
    for (task, agent), members in groups.items():
        members.sort(key=lambda r: r.seed)
        scored = [r.normalised for r in members if r.normalised is not None]
        iqm = _iqm_ci(np.array(scored)[:, None], "row", task, agent, reps=reps) if scored else None
        first = members[0]
        rows.append(Row(task, first.family, first.action_dim, first.score_kind, agent, tuple(members), iqm))
    rows.sort(key=lambda r: (r.action_dim, r.task, r.iqm is None, -(r.iqm[0] if r.iqm else 0.0), r.agent))
    return rows


def _scope_matrices(rows: Sequence[Row], attr: str) -> dict[str, tuple[np.ndarray, list[str], bool]]:
    """agent → ((runs × tasks) matrix of ``attr`` scores, its tasks, whether seeds were cut)."""
    columns: dict[str, list[tuple[str, list[float]]]] = defaultdict(list)
    for row in sorted(rows, key=lambda r: r.task):
        vals = [getattr(r, attr) for r in row.runs if getattr(r, attr) is not None]
        if vals:
            columns[row.agent].append((row.task, vals))
    out = {}
    for agent, cols in columns.items():
        matrix, cut = _rectangular([c for _, c in cols])
        out[agent] = (matrix, [t for t, _ in cols], cut)
    return out


# ------------------------------------------------------------------------ formatting
def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None:
        return "n/a"
    return f"{x:.{digits}f}"


def _fmt_ci(ci: Interval | None, digits: int = 3) -> str:
    if ci is None:
        return "n/a"
    return f"{ci[0]:.{digits}f} [{ci[1]:.{digits}f}, {ci[2]:.{digits}f}]"


def _fmt_value(x: float | None) -> str:
    """A raw return or score: one decimal from 100 up, else three significant digits."""
    if x is None:
        return "n/a"
    return f"{x:.1f}" if abs(x) >= 100 else f"{x:.3g}"


def _fmt_range(values: Sequence[int | None]) -> str:
    vals = sorted({v for v in values if v is not None})
    if not vals:
        return "n/a"
    return str(vals[0]) if len(vals) == 1 else f"{vals[0]}–{vals[-1]}"


def _fmt_count(x: float | None) -> str:
    if x is None:
        return "n/a"
    return str(int(x)) if float(x).is_integer() else f"{x:.1f}"


def _md_cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
    return lines


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "_"


def _family_order(families: Iterable[str]) -> list[str]:
    fams = set(families)
    return [f for f in FAMILY_ORDER if f in fams] + sorted(fams - set(FAMILY_ORDER))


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


# ------------------------------------------------------------------------ plotting
def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())
    return path


def _colours(agents: Sequence[str]) -> dict[str, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {a: cmap(i % 10) for i, a in enumerate(sorted(agents))}


MARKERS = "osD^vP*Xph"


def _style(agents: Sequence[str], agent: str, colours: Mapping[str, Any]) -> dict[str, Any]:
    i = sorted(agents).index(agent)
    return {"color": colours[agent], "marker": MARKERS[(i // 10 + i) % len(MARKERS)]}


def _reference_lines(ax: Any) -> None:
    """Dashed line at 0 (random policy) and dotted line at 1 (reference policy), labelled at the right."""
    for y, ls, label in ((0.0, "--", "random"), (1.0, ":", "oracle")):
        ax.axhline(y, color="0.6", lw=0.8, ls=ls, zorder=0)
        ax.text(0.995, y, label, transform=ax.get_yaxis_transform(), ha="right", va="bottom", fontsize=7,
                color="0.45")


def _action_dim_series(rows: Sequence[Row], family: str, reps: int) -> dict[str, list[tuple[int, Interval]]]:
    """agent → [(d_a, IQM [CI] over seeds × the family's tasks of that d_a)]."""
    by: dict[tuple[str, int], list[Row]] = defaultdict(list)
    for row in rows:
        if row.family == family:
            by[(row.agent, row.action_dim)].append(row)
    series: dict[str, list[tuple[int, Interval]]] = defaultdict(list)
    for (agent, d_a), group in sorted(by.items()):
        cols = [[r.normalised for r in row.runs if r.normalised is not None] for row in group]
        cols = [c for c in cols if c]
        if cols:
            matrix, _ = _rectangular(cols)
            series[agent].append((d_a, _iqm_ci(matrix, "action_dim", family, agent, d_a, reps=reps)))
    return dict(series)


def _plot_action_dim(ax: Any, series: Mapping[str, list[tuple[int, Interval]]], agents: Sequence[str],
                     colours: Mapping[str, Any], title: str) -> None:
    _reference_lines(ax)
    present = [a for a in sorted(agents) if a in series]
    dims = sorted({d for a in present for d, _ in series[a]})
    for i, agent in enumerate(present):
        pts = series[agent]
        shift = 2.0 ** ((i - (len(present) - 1) / 2) * 0.04)  # dodge on the log axis
        x = np.array([d for d, _ in pts], dtype=float) * shift
        y = np.array([c[0] for _, c in pts])
        err = np.array([[c[0] - c[1] for _, c in pts], [c[2] - c[0] for _, c in pts]])
        ax.errorbar(x, y, yerr=np.clip(err, 0, None), capsize=3, lw=1.5, ms=5, label=agent,
                    **_style(agents, agent, colours))
    if dims:
        ax.set_xscale("log", base=2)
        ax.set_xticks(dims, [str(d) for d in dims])
        ax.minorticks_off()
        lo, hi = min(dims), max(dims)
        ax.set_xlim(lo / 1.35, hi * 1.35)
    else:
        ax.text(0.5, 0.5, "no normalised scores\n(references missing)", ha="center", va="center",
                transform=ax.transAxes, color="0.4")
        ax.set_xticks([])
        ax.set_yticks([])
    ax.set_xlabel("action dimension $d_a$")
    ax.set_ylabel("final normalised score (IQM, 95% CI)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def _curve_points(runs: Sequence[Run], normalised: bool) -> tuple[np.ndarray, np.ndarray]:
    """(x of P points, (seeds × P) values with NaN where a seed has no value)."""
    pick = 1 if normalised else 2
    curves = [[(p[0], p[pick]) for p in r.curve if p[pick] is not None] for r in runs]
    curves = [c for c in curves if c]
    if not curves:
        return np.empty(0), np.empty((0, 0))
    if len({len(c) for c in curves}) == 1:
        x = np.median(np.array([[p[0] for p in c] for c in curves]), axis=0)
        return x, np.array([[p[1] for p in c] for c in curves], dtype=float)
    grid = np.array(sorted({p[0] for c in curves for p in c}))
    values = np.full((len(curves), len(grid)), np.nan)
    for i, c in enumerate(curves):
        xs, ys = np.array([p[0] for p in c]), np.array([p[1] for p in c], dtype=float)
        inside = (grid >= xs[0]) & (grid <= xs[-1])
        values[i, inside] = np.interp(grid[inside], xs, ys)
    return grid, values


def _plot_curves(path: Path, task: str, rows: Sequence[Row], agents: Sequence[str], colours: Mapping[str, Any],
                 normalised: bool, reps: int) -> Path:
    fig = _figure(6.4, 4.0)
    ax = fig.subplots()
    if normalised:
        _reference_lines(ax)
    kind = "SPL" if rows[0].score_kind == "spl" else "score"
    for row in sorted(rows, key=lambda r: r.agent):
        x, values = _curve_points(row.runs, normalised)
        xs, mid, lo, hi = [], [], [], []
        for j in range(len(x)):
            col = values[:, j][np.isfinite(values[:, j])]
            if col.size:
                ci = _iqm_ci(col[:, None], "curve", task, row.agent, j, reps=reps)
                xs.append(x[j])
                mid.append(ci[0])
                lo.append(ci[1])
                hi.append(ci[2])
        if not xs:
            continue
        style = _style(agents, row.agent, colours)
        ax.plot(xs, mid, lw=1.6, ms=3.5, label=f"{row.agent} (n={row.seeds})", **style)
        ax.fill_between(xs, lo, hi, color=style["color"], alpha=0.18, lw=0)
    ax.set_xlabel("env steps")
    ax.set_ylabel("normalised score (IQM over seeds, 95% CI)" if normalised
                  else f"raw {kind} (IQM over seeds, 95% CI)\nno reference: not normalised")
    ax.set_title(f"{task}: learning curves", fontsize=10)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return _save(fig, path)


def _plot_seeds(path: Path, task: str, rows: Sequence[Row], agents: Sequence[str], colours: Mapping[str, Any],
                normalised: bool) -> Path:
    fig = _figure(max(4.8, 1.2 + 1.1 * len(rows)), 4.0)
    ax = fig.subplots()
    kind = "SPL" if rows[0].score_kind == "spl" else "score"
    if normalised:
        _reference_lines(ax)
    jitter = np.random.default_rng(0)
    for i, row in enumerate(rows):
        vals = np.array([r.normalised if normalised else r.score for r in row.runs], dtype=float)
        style = _style(agents, row.agent, colours)
        ax.scatter(i + jitter.uniform(-0.15, 0.15, vals.size), vals, s=28, alpha=0.8, color=style["color"],
                   marker=style["marker"], edgecolors="none", zorder=3)
        centre = row.iqm[0] if (normalised and row.iqm) else float(np.median(vals))
        ax.hlines(centre, i - 0.3, i + 0.3, color="k", lw=1.6, zorder=4)
    ax.set_xticks(range(len(rows)), [f"{r.agent}\n(n={r.seeds})" for r in rows], fontsize=8)
    ax.set_xlim(-0.6, len(rows) - 0.4)
    ax.set_ylabel("final normalised score" if normalised else f"final raw {kind} (no reference)")
    ax.set_title(f"{task}\nfinal {kind} per seed (bar: {'IQM' if normalised else 'median'})", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)


# ------------------------------------------------------------------------ published scores
def load_published_scores(path: str | Path | None) -> tuple[dict[str, Any] | None, str | None]:
    """(the published-scores document, None) or (None, why it is not shown)."""
    if path is None:
        return None, "no published-scores file was given"
    p = Path(path)
    if not p.is_file():
        return None, f"no published-scores file at `{p}`"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return None, f"`{p}` could not be read ({exc})"
    if not isinstance(doc, dict) or doc.get("schema") != PUBLISHED_SCHEMA or not isinstance(doc.get("rows"), list):
        return None, f"`{p}` is not a {PUBLISHED_SCHEMA} file"
    return doc, None


def _display_path(path: str | Path | None) -> str:
    """``path`` relative to the repository when it lies inside it."""
    p = Path(str(path)).resolve()
    try:
        return str(p.relative_to(PUBLISHED_SCORES_PATH.parents[1]))
    except ValueError:
        return str(path)


def _published_lines(doc: dict[str, Any] | None, why: str | None, path: str | Path | None,
                     rows: Sequence[Row]) -> list[str]:
    lines = ["## Published scores — published, not run here", ""]
    if doc is None:
        return lines + [f"Not shown: {why}.", ""]
    ours = defaultdict(set)
    for row in rows:
        for r in row.runs:
            ours[row.task].add((r.env_steps, r.action_repeat))
    lines += [
        "**Published, not run here.** These returns are copied from the literature "
        f"(`{_display_path(path)}`, transcribed from {doc.get('source', 'published tables')}) with their sources. "
        "They are not our runs: they are not in the rows above, in any aggregate or in any plot.",
        "",
    ]
    if doc.get("description"):
        lines += [f"> {doc['description']}", ""]
    budget = "; ".join(f"{t}: {', '.join(f'{s} env steps, action repeat {a}' for s, a in sorted(v, key=str))}"
                       for t, v in sorted(ours.items()))
    if budget:
        lines += [f"Our runs on this page: {budget}.", ""]
    run_here = set(ours)
    table = []
    for pr in doc["rows"]:
        if not isinstance(pr, Mapping):
            continue
        task = pr.get("task")
        if task is None:
            task_cell = f"{pr.get('task_name', '?')} (no task of this suite)"
        else:
            task_cell = task + ("" if task in run_here else " (not run here)")
        mean, std = pr.get("mean"), pr.get("std")
        ret = f"{mean} ± {std}" if std is not None else str(mean)
        note = pr.get("note", "")
        table.append([task_cell, pr.get("agent", "?"), pr.get("steps_label", pr.get("steps", "?")), ret,
                      pr.get("seeds") if pr.get("seeds") is not None else "not stated",
                      pr.get("action_repeat", "not stated"), pr.get("source", "?") + (f" — {note}" if note else "")])
    lines += _table(["task", "agent (published)", "env steps", "return mean ± std", "seeds", "action repeat",
                     "source"], table)
    lines.append("")
    for note in doc.get("notes", []):
        lines.append(f"- {note}")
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


def _poi_matrices(rows: Sequence[Row], agent: str, base: str) -> tuple[np.ndarray, np.ndarray, int] | None:
    by = {(r.task, r.agent): [run.score for run in r.runs] for r in rows}
    common = sorted({t for t, a in by if a == agent} & {t for t, a in by if a == base})
    if not common:
        return None
    x, _ = _rectangular([by[(t, agent)] for t in common])
    y, _ = _rectangular([by[(t, base)] for t in common])
    return x, y, len(common)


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
