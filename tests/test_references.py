"""References measured on the runs' own episodes (grl_bench/harness/references.py, issue 24 item 1)."""

from __future__ import annotations

import numpy as np
import pytest

import grl_bench  # noqa: F401  (registers the ids)
from grl_bench.harness import references
from grl_bench.harness.evaluation import EVAL_START_SEED
from grl_bench.harness.runner import RunConfig, run

TASK = "grl_bench/PointMass-d2-v0"


def test_every_own_and_listed_reference_holds_per_start_means_of_the_fixed_starts() -> None:
    from grl_bench.envs import listed_external_ids, task_registry

    refs = references.load_references()
    for tid in sorted(task_registry()) + listed_external_ids():
        entry = refs[tid]
        assert entry["start_seed"] == EVAL_START_SEED and entry["starts"] >= 10, tid
        assert len(entry["random"]["per_start"]) == entry["starts"], tid
        assert entry["random"]["repeats"] >= 20, tid
        if tid.startswith("grl_bench/"):  # the own tasks' random scores are bimodal: the mean of the
            # first five starts has a standard error ≤ 0.03 of the random→oracle range
            sd, n = np.asarray(entry["random"]["per_start_sd"][:5]), entry["random"]["repeats"]
            se = float(np.sqrt(np.sum(sd**2 / n)) / 5)
            assert se <= 0.03 * (entry["top"] - entry["random"]["mean"]), (tid, se)
        if "oracle" in entry:
            assert entry["top_per_start"] == entry["oracle"]["per_start"], tid


def test_a_run_of_n_episodes_is_normalised_against_the_first_n_starts(monkeypatch: pytest.MonkeyPatch) -> None:
    table = {"t": {"random": {"mean": 2.0, "per_start": [0.0, 1.0, 5.0]}, "top": 12.0,
                   "top_per_start": [10.0, 11.0, 15.0]}}
    monkeypatch.setattr(references, "load_references", lambda: table)
    assert references.reference_pair("t", 2) == (0.5, 10.5)
    assert references.reference_pair("t") == (2.0, 12.0)  # no episode count: the overall means
    assert references.reference_pair("t", 4) == (2.0, 12.0)  # more episodes than measured starts
    assert references.normalise("t", 5.5, episodes=2) == pytest.approx(0.5)


def test_fresh_random_runs_normalise_to_zero_on_the_fixed_starts() -> None:
    """Three random runs (seeds the reference did not use) of 10 evaluation episodes: on the same
    starts as the reference, their mean normalised score is 0 up to their actions' noise (the
    reference's own spread of one 10-episode evaluation, divided by √3, is ≈ 0.03 on this task)."""
    ref = references.load_references()[TASK]
    lo, hi = references.reference_pair(TASK, 10)  # type: ignore[misc]
    sd = ref["random"]["sd_of_an_evaluation"] / (hi - lo)
    scores = [run(RunConfig(task=TASK, agent="random", seed=s, steps=200, eval_every=200,
                            eval_episodes=10)).final.normalised_score for s in (101, 102, 103)]
    assert abs(float(np.mean(scores))) < max(3 * sd / np.sqrt(3), 0.03), (scores, sd)
