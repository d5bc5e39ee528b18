"""Published scores of standard agents, shown on the external page only, marked "published, not run
here" (docs/design.md §6)."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from grl_bench.harness.leaderboard.fmt import _table
from grl_bench.harness.leaderboard.rows import Row

PUBLISHED_SCORES_PATH = Path(__file__).resolve().parents[3] / "leaderboards" / "published_scores.json"
"""Default published-scores file (relative to the repository)."""
PUBLISHED_SCHEMA = "grl-bench/published-scores/v1"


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

