"""Your runs beside a committed page: ``grl-bench compare RESULTS --page NAME --out DIR`` (issue 40).

A committed page (:data:`PAGES`: ``standard``, ``external``, ``axis``) is the pages rendered
from one directory of committed result files under ``leaderboards/results/``. :func:`compare`
reads those files and the user's, refuses every user run that is not a run of the page's
protocol, and renders the page again with the accepted runs added, each under its agent label
plus :data:`YOURS`, so the user's rows stand beside the committed ones and are told apart from
them (also when the user ran a built-in agent again).

**The page's protocol** is what its committed runs did, per task (:func:`page_protocols`):
the budget (``config.steps``) and the suite's evaluation settings (action repeat, evaluation
interval, episodes per evaluation, evaluation step cap). A user run is refused, with a one-line
reason (:func:`refusal`), when

* its task is not one of the page's tasks (the task set: a page's aggregates are over its tasks,
  so a run of another task has no row to join; the reason names the page that has the task, if any);
* its budget differs from the page's on that task;
* its evaluation settings differ (another suite: ``--suite smoke`` or ``--eval-every`` given by hand).

The seeds are not checked (any number of seeds makes a row; the interval says how sure it is).
Rows keep their numbers: every interval of the leaderboards is seeded by what it describes
(:mod:`grl_bench.harness.leaderboard.rows`), so adding rows changes no committed row, aggregate or
probability of improvement, only the plots' colours. An agent of yours that ran some of the page's
tasks is aggregated over those only (the summary's *tasks* column says how many).

Normalised scores are those the runs recorded, against the references of their own time
(``grl_bench/references.json``); the references are the same for runs of the same commit.
"""

from __future__ import annotations

import dataclasses
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from grl_bench.harness.bench import load_sweep
from grl_bench.harness.leaderboard.runs import REFUSED, Run, collect_results

LEADERBOARDS = Path(__file__).resolve().parents[3] / "leaderboards"
"""The checkout's ``leaderboards/`` folder (committed pages and their result files)."""

YOURS = " (yours)"
"""Suffix of a user run's agent label on a comparison page."""


@dataclass(frozen=True)
class Page:
    """A committed page: where its runs and its rendered pages are, and how its runs were made."""

    name: str
    results: Path
    """The committed result files the page is rendered from."""
    pages: Path
    """Where the committed pages are (``summary.md`` and one page per family)."""
    suite: str
    """The suite its runs ran (``grl-bench bench --suite``)."""
    families: tuple[str, ...]
    """The task families of the page (``grl-bench bench --families``)."""

    def bench_command(self) -> str:
        """The command that makes runs of this page for an agent ``<agent>``."""
        return (f"grl-bench bench --suite {self.suite} --families {' '.join(self.families)} --agents <agent> "
                "--out <dir>")


_OWN = ("navigation", "point_mass", "reacher")
PAGES: dict[str, Page] = {
    "standard": Page("standard", LEADERBOARDS / "results" / "standard", LEADERBOARDS, "v4", _OWN),
    "external": Page("external", LEADERBOARDS / "results" / "external", LEADERBOARDS / "external", "standard",
                     ("external",)),
    "axis": Page("axis", LEADERBOARDS / "results" / "axis", LEADERBOARDS / "axis", "axis", _OWN),
}
"""The committed pages ``compare`` can add runs to (README, *Reproducing each page*). Each page's
``suite`` is the one its committed runs ran (tests/test_compare.py checks it on the committed files):
the standard pages are suite v4's grid (issue 39), the external page is still the external family's
``standard`` suite, the axis page the ``axis`` suite. The next axis page holds two suites' runs
(``axis_v4`` and v4's at d_a = 2 / 8), which one declared suite cannot say: its entry changes when
it lands."""

PROTOCOL_FIELDS = ("steps", "action_repeat", "eval_every", "eval_episodes", "max_eval_steps")
"""The run settings a user run must share with the page's runs of its task."""
_FIELD_WORDS = {"steps": "budget (env steps)", "action_repeat": "action repeat", "eval_every": "evaluation interval",
                "eval_episodes": "evaluation episodes", "max_eval_steps": "evaluation step cap"}

Protocol = tuple[int | None, ...]
"""The values of :data:`PROTOCOL_FIELDS` of one run."""


def protocol(run: Run) -> Protocol:
    """The run's values of :data:`PROTOCOL_FIELDS` (its action repeat as resolved by the runner)."""
    return tuple(getattr(run.result.config, f) for f in PROTOCOL_FIELDS)


def page_protocols(runs: Iterable[Run]) -> dict[str, Counter[Protocol]]:
    """task → the protocols of the page's runs of that task, with how many runs each."""
    out: dict[str, Counter[Protocol]] = defaultdict(Counter)
    for run in runs:
        out[run.task][protocol(run)] += 1
    return dict(out)


def refusal(run: Run, page: Page, protocols: dict[str, Counter[Protocol]],
            elsewhere: dict[str, str] | None = None) -> str | None:
    """Why ``run`` cannot join ``page`` (one line), or None when it is a run of the page's protocol.

    ``elsewhere``: task → another page that has it, for the hint of a task not on this page."""
    if run.task not in protocols:
        tasks = ", ".join(sorted(protocols))
        other = (elsewhere or {}).get(run.task)
        hint = f"; it is on the {other} page (--page {other})" if other else ""
        return f"task {run.task} is not on the {page.name} page (its tasks: {tasks}){hint}"
    mine = protocol(run)
    if mine in protocols[run.task]:
        return None
    theirs = protocols[run.task].most_common(1)[0][0]
    diffs = [f"{_FIELD_WORDS[f]} {a} here, {b} on the page" for f, a, b in zip(PROTOCOL_FIELDS, mine, theirs,
                                                                              strict=True) if a != b]
    what = "budget" if diffs and diffs[0].startswith("budget") else f"suite ({page.suite})"
    return (f"{what} does not match the {page.name} page on {run.task}: {'; '.join(diffs)} "
            f"(make its runs with: {page.bench_command()})")


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` found: the committed runs, the user's accepted runs (labels marked
    :data:`YOURS`), and one line per committed file skipped and per user file refused or skipped."""

    page: Page
    committed: tuple[Run, ...]
    committed_problems: tuple[str, ...]
    yours: tuple[Run, ...]
    refused: tuple[str, ...]
    """``"<path>: refused: <reason>"`` per user run that cannot join the page (:func:`refusal`)."""
    your_problems: tuple[str, ...]
    """Files of the user's directory that are not valid results (collect_results' lines)."""

    @property
    def runs(self) -> list[Run]:
        """The page's runs: the committed ones and the user's."""
        return [*self.committed, *self.yours]

    @property
    def problems(self) -> list[str]:
        """Every skipped or refused file, as the summary page lists them."""
        return [*self.committed_problems, *self.your_problems, *self.refused]

    def coverage(self) -> dict[str, list[str]]:
        """Each of your agent labels → the page's tasks it has no run of."""
        tasks = sorted({r.task for r in self.committed})
        ran: dict[str, set[str]] = defaultdict(set)
        for r in self.yours:
            ran[r.agent].add(r.task)
        return {agent: [t for t in tasks if t not in done] for agent, done in sorted(ran.items())}


def compare(page_name: str, your_results: str | Path, pages: dict[str, Page] | None = None) -> Comparison:
    """The committed runs of page ``page_name`` and the runs under ``your_results`` that can join it.

    ValueError (one line) for an unknown page, a page whose committed runs are missing (a grl-bench
    installed without its checkout), or a directory of yours that does not exist."""
    pages = PAGES if pages is None else pages
    if page_name not in pages:
        raise ValueError(f"unknown page {page_name!r}; valid: {', '.join(pages)}")
    page = pages[page_name]
    if not page.results.is_dir():
        raise ValueError(f"the committed runs of the {page.name} page are not at {page.results} (compare needs "
                         "the grl-bench checkout with its leaderboards/ folder)")
    if not Path(your_results).is_dir():
        raise ValueError(f"results directory {your_results} does not exist")
    committed, committed_problems = collect_results(page.results)
    protocols = page_protocols(committed)
    elsewhere = _tasks_of_other_pages(pages, page)
    mine, lines = collect_results(your_results, refuse=lambda run: refusal(run, page, protocols, elsewhere))
    yours = tuple(dataclasses.replace(run, agent=run.agent + YOURS) for run in mine)
    return Comparison(page, tuple(committed), tuple(committed_problems), yours,
                      tuple(x for x in lines if REFUSED in x), tuple(x for x in lines if REFUSED not in x))


def _tasks_of_other_pages(pages: dict[str, Page], page: Page) -> dict[str, str]:
    """task → the first other page whose suite runs it (from the sweep specs, for a refusal's hint)."""
    out: dict[str, str] = {}
    for other in pages.values():
        if other.name == page.name:
            continue
        for fam in other.families:
            for task in (load_sweep(fam)["suites"].get(other.suite) or {}).get("tasks", []):
                out.setdefault(task, other.name)
    return out


def shown_path(path: Path, root: Path | None = None) -> str:
    """``path`` relative to the checkout (``root``: the parent of :data:`LEADERBOARDS`) when inside it."""
    root = LEADERBOARDS.parent if root is None else root
    try:
        return Path(path).resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(path)


def describe_comparison(c: Comparison, your_results: str | Path) -> str:
    """The provenance line that says what a comparison page is."""
    labels = sorted({r.agent for r in c.yours})
    refused = f"; {len(c.refused)} refused (listed under Skipped files)" if c.refused else ""
    return (f"the committed {c.page.name} page ({len(c.committed)} runs in `{shown_path(c.page.results)}`, "
            f"rendered at `{shown_path(c.page.pages)}`) with {len(c.yours)} run{'s' if len(c.yours) != 1 else ''} "
            f"of yours from `{your_results}` added, in the rows marked `{YOURS.strip()}` "
            f"({', '.join(labels) or 'none'}); every other row is the committed page's{refused}")


def results_label(c: Comparison, your_results: str | Path) -> str:
    """Where a comparison page's runs come from, as its provenance says it."""
    return f"`{shown_path(c.page.results)}` (committed) and `{your_results}` (yours)"


def refusal_summary(problems: Sequence[str]) -> str:
    """The first refusal's (or problem's) reason, for the one-line error when no run of yours can join
    the page."""
    if not problems:
        return "no result files there"
    first = problems[0]
    return first.split(REFUSED, 1)[1] if REFUSED in first else first
