"""The leaderboard figures, drawn on matplotlib's Agg canvas directly (no pyplot, no global backend
switch) and written atomically."""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench.harness.leaderboard.rows import REFERENCE_AGENT, Interval, Row, _iqm_ci
from grl_bench.harness.leaderboard.runs import Run
from grl_bench.io import atomic_write_bytes

PLOTS = "plots"
"""Subdirectory of the output directory that holds the PNGs."""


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


REFERENCE_STYLES: dict[str, dict[str, Any]] = {
    "sac": {"color": "k", "ls": "--", "lw": 2.6, "marker": "s", "label": "sac (reference)"},
    "td3": {"color": "0.5", "ls": "--", "lw": 2.0, "marker": "^", "label": "td3 (reference)"},
}
"""Reference agents of the action-dimension figures, drawn in these styles on top of the others (an agent
label with hyperparameter overrides, ``sac[…]``, is an ordinary entry)."""


def _plot_action_dim(ax: Any, series: Mapping[str, list[tuple[int, Interval]]], agents: Sequence[str],
                     colours: Mapping[str, Any], title: str, ran: Iterable[str] | None = None) -> None:
    """One action-dimension panel: a line per agent of ``series``, the reference agents
    (:data:`REFERENCE_STYLES`) in their own styles, and — when ``ran`` (the agents with a run on this
    panel's family) is given — a note when :data:`REFERENCE_AGENT` did not run there or has no
    normalised score there."""
    _reference_lines(ax)
    present = [a for a in sorted(agents) if a in series]
    dims = sorted({d for a in present for d, _ in series[a]})
    for i, agent in enumerate(present):
        pts = series[agent]
        shift = 2.0 ** ((i - (len(present) - 1) / 2) * 0.04)  # dodge on the log axis
        x = np.array([d for d, _ in pts], dtype=float) * shift
        y = np.array([c[0] for _, c in pts])
        err = np.array([[c[0] - c[1] for _, c in pts], [c[2] - c[0] for _, c in pts]])
        if agent in REFERENCE_STYLES:
            ax.errorbar(x, y, yerr=np.clip(err, 0, None), capsize=3, ms=5, zorder=5, **REFERENCE_STYLES[agent])
        else:
            ax.errorbar(x, y, yerr=np.clip(err, 0, None), capsize=3, lw=1.5, ms=5, label=agent,
                        **_style(agents, agent, colours))
    if ran is not None and REFERENCE_AGENT not in series:
        note = (f"{REFERENCE_AGENT} ran here but has no normalised score" if REFERENCE_AGENT in set(ran)
                else f"no {REFERENCE_AGENT} run in this family")
        ax.text(0.01, 0.01, note, transform=ax.transAxes, ha="left", va="bottom", fontsize=7, color="0.35",
                style="italic")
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


def headline_figure(series: Mapping[str, Mapping[str, list[tuple[int, Interval]]]], agents: Sequence[str],
                    colours: Mapping[str, Any], ran: Mapping[str, Iterable[str]]) -> Any:
    """The headline figure: one action-dimension panel per family of ``series`` (family → agent →
    points, in page order), one shared legend; ``ran``: family → the agents with a run there."""
    families = list(series)
    ncols = min(len(families), 2)
    nrows = math.ceil(len(families) / ncols)
    fig = _figure(5.2 * ncols, 3.9 * nrows + 0.5)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, fam in zip(axes, families, strict=False):
        _plot_action_dim(ax, series[fam], agents, colours, fam, ran.get(fam, ()))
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
    return fig


def family_action_dim_figure(family: str, series: Mapping[str, list[tuple[int, Interval]]], agents: Sequence[str],
                             colours: Mapping[str, Any], ran: Iterable[str]) -> Any:
    """The action-dimension figure of one family's page."""
    fig = _figure(6.0, 4.2)
    _plot_action_dim(fig.subplots(), series, agents, colours, f"{family}: final normalised score vs d_a", ran)
    if series:
        fig.axes[0].legend(fontsize=8)
    return fig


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

