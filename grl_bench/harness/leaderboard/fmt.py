"""Markdown formatting of numbers, intervals and tables."""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

from grl_bench.harness.leaderboard.rows import Interval

FAMILY_ORDER: tuple[str, ...] = ("navigation", "point_mass", "reacher", "external")
"""Page order of the known families (others follow alphabetically)."""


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


def format_duration(seconds: float) -> str:
    """Seconds as "12.3 s", "4.5 min" or "5.46 h" (the one duration format of pages and scripts)."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.2f} h"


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

