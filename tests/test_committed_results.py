"""The committed leaderboards come from one clean commit each (issues 11 and 14).

Every result file under ``leaderboards/results/<sweep>`` (``standard``: the own families;
``external``: the external page) was written by a sweep at one git commit, from a clean tree
(no ``+dirty``), with one source digest, and at the configuration the current standard sweep
specs ask for, so that a page can be reproduced from one commit. Earlier suites, which mixed
commits, are kept in ``leaderboards/archive/``.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path

import pytest
from bench_scripts import load_script

from grl_bench.harness.bench import SESSIONS_FILE, legacy_result_path, plan, result_path
from grl_bench.harness.results import RunResult, load_result

RESULTS = Path(__file__).parents[1] / "leaderboards" / "results"
OWN = ["navigation", "point_mass", "reacher"]
SWEEPS = {"standard": (("v4",), OWN), "external": (("standard",), ["external"]),
          "axis": (("axis", "axis_v4", "v4"), OWN), "section7": (("section7",), OWN)}
"""Each committed sweep's directory under leaderboards/results/, the suites it runs and its families
(a sweep in progress is checked as it lands: its files must already be runs of its suites, from one
commit). The axis directory holds the runs of one axis suite: ``axis`` (the v3 page, whose grid has
the standard d_a too) or ``axis_v4`` with the v4 grid's d_a = 2 / 8 files of its agents, which are
the same runs; the one-commit check keeps the two pages from mixing. The §7 page's own runs (its
agents beside the standard grid's, which it reads with ``--also``) are ``section7``'s; that folder
is committed once, with its grid complete (it is in COMPLETE)."""


def _files(sweep: str) -> list[Path]:
    files = sorted(p for p in (RESULTS / sweep).rglob("*.json") if p.name != SESSIONS_FILE)
    if not files and sweep != "standard":
        pytest.skip(f"no committed results of the {sweep} sweep yet")
    return files


def _assert_one_clean_commit(name: str, results: list[RunResult]) -> None:
    commits = Counter(r.provenance.git_commit for r in results)
    assert len(commits) == 1, f"the {name} results mix commits: {dict(commits)}"
    (commit,) = commits
    assert not commit.endswith("+dirty"), f"the {name} results were run from a dirty tree ({commit})"
    digests = Counter(r.provenance.source_digest for r in results)
    assert len(digests) == 1 and None not in digests, f"source digests differ: {dict(digests)}"


@pytest.mark.parametrize("sweep", sorted(SWEEPS))
def test_a_sweeps_results_come_from_one_clean_commit(sweep: str) -> None:
    files = _files(sweep)
    assert files, f"no committed results in {RESULTS / sweep}"
    _assert_one_clean_commit(sweep, [load_result(p) for p in files])


@pytest.mark.parametrize("sweep", sorted(SWEEPS))
def test_every_result_is_a_run_of_its_sweeps_specs_where_it_belongs(sweep: str) -> None:
    """No stray files: each one is at ``result_path`` of a config of one of the sweep's suites of its
    families, with that config (so the pages hold only what ``grl-bench bench --suite <suite>`` would run)."""
    out = RESULTS / sweep
    suites, families = SWEEPS[sweep]
    # a path → every planned config written there (two suites can plan one path at two budgets); a
    # variant written before file names carried the options digest sits at its legacy path (an alias)
    expected: dict[Path, list[tuple[object, ...]]] = {}
    for suite in suites:
        for c in plan(suite, families=families):
            key = (c.task, c.agent, c.seed, c.steps, c.eval_every, c.agent_options)
            for path in {result_path(out, c), legacy_result_path(out, c)}:
                expected.setdefault(path, []).append(key)
    for path in _files(sweep):
        assert path in expected, f"{path} is not a run of the current {'/'.join(suites)} suites of {families}"
        got = load_result(path).config
        assert (got.task, got.agent, got.seed, got.steps, got.eval_every, got.agent_options) in expected[path], path


COMPLETE = ("standard", "external", "section7")
"""The sweeps whose pages are rendered from a finished grid (the axis sweep runs chosen agents only)."""


@pytest.mark.parametrize("sweep", COMPLETE)
def test_a_finished_sweep_has_every_run_of_its_suite(sweep: str) -> None:
    """A rendered page is of the whole grid: no planned run is missing."""
    out = RESULTS / sweep
    (suite,), families = SWEEPS[sweep]
    have = set(_files(sweep))
    missing = [c for c in plan(suite, families=families)
               if result_path(out, c) not in have and legacy_result_path(out, c) not in have]
    assert not missing, f"{len(missing)} runs of {sweep} missing, e.g. {missing[0]}"


CALIBRATION_V2 = Path(__file__).parents[1] / "leaderboards" / "calibration-v2"
"""The budget calibration re-run with issue 23's `sac` (docs/calibration.md), possibly in progress."""


def test_the_calibration_rerun_comes_from_one_clean_commit_and_plans_runs() -> None:
    files = sorted(p for p in CALIBRATION_V2.glob("*.json") if p.name != SESSIONS_FILE)
    if not files:
        pytest.skip("no committed results of the calibration re-run yet")
    cal = load_script("calibrate")
    configs = cal.plan_runs(cal.own_ids(), list(cal.SEEDS), list(cal.LONG_SEEDS), list(cal.BUDGETS))
    expected = {result_path(CALIBRATION_V2, c): c for c in configs}
    results = {p: load_result(p) for p in files}
    _assert_one_clean_commit("calibration-v2", list(results.values()))
    for path, res in results.items():
        assert path in expected, f"{path} is not a run that benchmarks/calibrate.py plans"
        want = expected[path]
        assert res.config == dataclasses.replace(want, action_repeat=res.config.action_repeat), path
        assert want.action_repeat in (None, res.config.action_repeat), path
