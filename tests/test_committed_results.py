"""The committed standard leaderboard comes from one clean commit (issue 14).

Every result file under ``leaderboards/results/standard`` was written by a sweep at the same
git commit, from a clean tree (no ``+dirty``), with the same source digest, and at the
configuration the current standard sweep specs ask for, so that a page can be reproduced from
one commit. Earlier suites, which mixed commits, are kept in ``leaderboards/archive/``.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from grl_bench.harness.bench import SESSIONS_FILE, plan, result_path
from grl_bench.harness.results import load_result

STANDARD = Path(__file__).parents[1] / "leaderboards" / "results" / "standard"
OWN_FAMILIES = ["navigation", "point_mass", "reacher"]


def _files() -> list[Path]:
    return sorted(p for p in STANDARD.rglob("*.json") if p.name != SESSIONS_FILE)


def test_the_standard_results_come_from_one_clean_commit() -> None:
    files = _files()
    assert files, f"no committed results in {STANDARD}"
    results = [load_result(p) for p in files]
    commits = Counter(r.provenance.git_commit for r in results)
    assert len(commits) == 1, f"the standard results mix commits: {dict(commits)}"
    (commit,) = commits
    assert not commit.endswith("+dirty"), f"the standard results were run from a dirty tree ({commit})"
    digests = Counter(r.provenance.source_digest for r in results)
    assert len(digests) == 1 and None not in digests, f"source digests differ: {dict(digests)}"


def test_every_standard_result_is_a_run_of_the_standard_specs_where_it_belongs() -> None:
    """No stray files: each one is at ``result_path`` of a config of the current standard suite
    (so the pages hold only what ``grl-bench bench --suite standard`` would run)."""
    expected = {result_path(STANDARD, c): c for c in plan("standard")}
    for path in _files():
        assert path in expected, f"{path} is not a run of the current standard suite"
        got, want = load_result(path).config, expected[path]
        assert (got.task, got.agent, got.seed, got.steps, got.eval_every, got.agent_options) == (
            want.task, want.agent, want.seed, want.steps, want.eval_every, want.agent_options), path
