"""Tests of grl_bench.harness.scoring: rliable's definitions on matrices worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from grl_bench.harness import scoring
from grl_bench.harness.scoring import (
    aggregate_table,
    interquartile_mean,
    mean,
    median,
    normalised_score,
    optimality_gap,
    probability_of_improvement,
    stratified_bootstrap_ci,
)

# rliable's own unit test (tests/rliable/metrics_test.py): runs × tasks.
RLIABLE_X = np.array([[1, 2], [2, 2], [1, 1], [2, 1]], dtype=float)
RLIABLE_Y = np.array([[1, 1], [2, 2], [3, 3]], dtype=float)


# ------------------------------------------------------------------------- normalisation
def test_normalised_score_maps_references_to_zero_and_one() -> None:
    # (R - R_random) / (R_top - R_random) with random = 10, top = 110:
    # 10 -> 0, 110 -> 1, 60 -> 50/100 = 0.5, 0 -> -10/100 = -0.1.
    got = normalised_score(np.array([10.0, 110.0, 60.0, 0.0]), 10.0, 110.0)
    np.testing.assert_allclose(got, [0.0, 1.0, 0.5, -0.1])


def test_normalised_score_per_task_references_broadcast_over_runs() -> None:
    raw = np.array([[5.0, 300.0], [15.0, 500.0]])  # runs × tasks
    # task 0: random 5, top 25 -> (5-5)/20 = 0, (15-5)/20 = 0.5
    # task 1: random 100, top 500 -> (300-100)/400 = 0.5, (500-100)/400 = 1
    got = normalised_score(raw, np.array([5.0, 100.0]), np.array([25.0, 500.0]))
    np.testing.assert_allclose(got, [[0.0, 0.5], [0.5, 1.0]])


def test_normalised_score_rejects_equal_references() -> None:
    with pytest.raises(ValueError, match=r"top_ref equals random_ref \(both 3.0\)"):
        normalised_score(1.0, 3.0, 3.0)
    with pytest.raises(ValueError, match=r"index \(1,\)"):
        normalised_score(np.array([1.0, 2.0]), np.array([0.0, 7.0]), np.array([1.0, 7.0]))


def test_normalised_score_rejects_nan() -> None:
    with pytest.raises(ValueError, match="raw holds a non-finite value nan"):
        normalised_score(np.array([1.0, np.nan]), 0.0, 1.0)


# ------------------------------------------------------------------------ point metrics
def test_iqm_of_one_to_eight_is_mean_of_middle_four() -> None:
    # Pooled sorted scores 1..8; cut int(0.25*8) = 2 from each end -> mean(3,4,5,6) = 4.5.
    # Shuffled over a 2 × 4 matrix to show the runs × tasks scores are pooled and sorted.
    scores = np.array([[8.0, 3.0, 1.0, 6.0], [2.0, 5.0, 7.0, 4.0]])
    assert interquartile_mean(scores) == 4.5


def test_iqm_follows_scipy_trim_mean_when_n_not_multiple_of_four() -> None:
    # N = 6: cut int(0.25*6) = 1 each end of [0, 1, 2, 3, 4, 100] -> mean(1, 2, 3, 4) = 2.5.
    scores = np.array([[100.0, 1.0, 3.0], [0.0, 4.0, 2.0]])
    assert interquartile_mean(scores) == 2.5


def test_median_and_mean_are_of_per_task_means() -> None:
    scores = np.array(
        [
            [0.0, 1.0, 10.0],
            [2.0, 3.0, 20.0],
        ]
    )
    # per-task means: (0+2)/2 = 1, (1+3)/2 = 2, (10+20)/2 = 15
    # median of [1, 2, 15] = 2 (the pooled median of [0,1,2,3,10,20] would be 2.5)
    # mean of [1, 2, 15] = 18/3 = 6
    assert median(scores) == 2.0
    assert mean(scores) == 6.0


def test_median_with_even_number_of_tasks() -> None:
    # per-task means 1, 3, 5, 100 -> median (3 + 5)/2 = 4
    assert median(np.array([[1.0, 3.0, 5.0, 100.0]])) == 4.0


def test_optimality_gap_clips_at_gamma() -> None:
    scores = np.array([[0.5, 1.5], [1.0, 0.0]])
    # min(scores, 1) = [[0.5, 1], [1, 0]] -> mean 2.5/4 = 0.625 -> gap 1 - 0.625 = 0.375
    # (the 1.5 must not compensate the 0.0)
    assert optimality_gap(scores) == pytest.approx(0.375)
    # gamma = 0.5: min = [[0.5, 0.5], [0.5, 0]] -> mean 1.5/4 = 0.375 -> gap 0.5 - 0.375 = 0.125
    assert optimality_gap(scores, gamma=0.5) == pytest.approx(0.125)


def test_rliable_unit_test_values() -> None:
    # x per-task means: (1+2+1+2)/4 = 1.5, (2+2+1+1)/4 = 1.5 -> median 1.5, mean 1.5;
    # pooled x sorted 1,1,1,1,2,2,2,2 -> middle four 1,1,2,2 -> IQM 1.5.
    assert median(RLIABLE_X) == 1.5
    assert mean(RLIABLE_X) == 1.5
    assert interquartile_mean(RLIABLE_X) == 1.5
    # y per-task means 2, 2; pooled 1,1,2,2,3,3 -> cut 1 each end -> mean(1,2,2,3) = 2.
    assert median(RLIABLE_Y) == 2.0
    assert mean(RLIABLE_Y) == 2.0
    assert interquartile_mean(RLIABLE_Y) == 2.0
    # P(X > Y), task 0: x = 1,2,1,2 against y = 1,2,3 (12 pairs):
    #   x=1: tie with 1 (1/2), loses to 2 and 3 -> 1/2; twice -> 1
    #   x=2: beats 1 (1), ties 2 (1/2), loses to 3 -> 3/2; twice -> 3
    #   -> 4/12 = 1/3. Task 1 holds the same values (2,2,1,1) -> 1/3. Mean 1/3.
    assert probability_of_improvement(RLIABLE_X, RLIABLE_Y) == pytest.approx(1 / 3)


def test_probability_of_improvement_two_by_two_by_hand() -> None:
    x = np.array([[3.0, 0.0], [1.0, 5.0]])
    y = np.array([[2.0, 5.0], [4.0, 5.0]])
    # task 0: x = {3, 1}, y = {2, 4}: pairs 3>2 yes, 3>4 no, 1>2 no, 1>4 no -> 1/4
    # task 1: x = {0, 5}, y = {5, 5}: 0 vs 5 no, no; 5 vs 5 tie, tie -> (0+0+½+½)/4 = 1/4
    # average (1/4 + 1/4)/2 = 1/4, and P(Y > X) = 3/4.
    assert probability_of_improvement(x, y) == pytest.approx(0.25)
    assert probability_of_improvement(y, x) == pytest.approx(0.75)


def test_probability_of_improvement_matches_mann_whitney_u() -> None:
    rng = np.random.default_rng(3)
    x = rng.integers(0, 5, size=(7, 4)).astype(float)  # small integers: many ties
    y = rng.integers(0, 5, size=(5, 4)).astype(float)
    u = [scipy.stats.mannwhitneyu(x[:, m], y[:, m], alternative="greater").statistic for m in range(4)]
    expected = np.mean(np.array(u) / (7 * 5))
    assert probability_of_improvement(x, y) == pytest.approx(expected)
    assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == pytest.approx(1.0)


def test_probability_of_improvement_identical_columns_is_one_half() -> None:
    x = np.array([[1.0, 7.0], [2.0, 7.0], [3.0, 7.0]])
    assert probability_of_improvement(x, x.copy()) == 0.5


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "fn", [interquartile_mean, median, mean, optimality_gap, lambda s: probability_of_improvement(s, s)]
)
def test_metrics_reject_nan_empty_and_wrong_rank(fn) -> None:
    with pytest.raises(ValueError, match=r"non-finite score nan at run 1, task 0"):
        fn(np.array([[1.0, 2.0], [np.nan, 3.0]]))
    with pytest.raises(ValueError, match=r"empty \(shape \(0, 3\)\)"):
        fn(np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"2-D \(runs × tasks\) array, got shape \(8,\)"):
        fn(np.arange(8.0))


def test_inf_is_rejected() -> None:
    with pytest.raises(ValueError, match="non-finite score inf at run 0, task 1"):
        interquartile_mean(np.array([[0.0, np.inf]]))


def test_mismatched_task_counts_are_rejected() -> None:
    with pytest.raises(ValueError, match="x has 2, y has 3"):
        probability_of_improvement(np.zeros((4, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"score_arrays\[0\] has 2, score_arrays\[1\] has 3"):
        stratified_bootstrap_ci(probability_of_improvement, np.zeros((4, 2)), np.zeros((4, 3)), random_state=0)


def test_bootstrap_rejects_bad_arguments() -> None:
    scores = np.ones((3, 2))
    with pytest.raises(ValueError, match="reps must be a positive int, got 0"):
        stratified_bootstrap_ci(mean, scores, reps=0, random_state=0)
    with pytest.raises(ValueError, match=r"confidence must lie in \(0, 1\), got 1.5"):
        stratified_bootstrap_ci(mean, scores, confidence=1.5, random_state=0)
    with pytest.raises(TypeError, match="RandomState"):
        stratified_bootstrap_ci(mean, scores, random_state=np.random.RandomState(0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"score_arrays\[0\] holds a non-finite score nan"):
        stratified_bootstrap_ci(mean, np.array([[np.nan]]), random_state=0)
    with pytest.raises(ValueError, match=r"returned shape \(\) for a stack"):
        stratified_bootstrap_ci(np.mean, scores, random_state=0, vectorised=True)


def test_aggregate_table_names_the_bad_agent() -> None:
    with pytest.raises(ValueError, match=r"score_dict\['bad'\] holds a non-finite score nan"):
        aggregate_table({"good": np.ones((2, 2)), "bad": np.array([[np.nan]])}, reps=10, seed=0)


# ------------------------------------------------------------------------------- bootstrap
def _typical_scores(seed: int, runs: int = 10, tasks: int = 5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(loc=np.linspace(0.2, 1.0, tasks), scale=0.3, size=(runs, tasks))


@pytest.mark.parametrize("metric", [interquartile_mean, median, mean, optimality_gap])
def test_interval_contains_point_estimate(metric) -> None:
    scores = _typical_scores(0)
    point, lo, hi = stratified_bootstrap_ci(metric, scores, reps=1000, random_state=1)
    assert point == metric(scores)
    assert lo < point < hi


def test_same_state_same_interval_different_state_different_interval() -> None:
    scores = _typical_scores(1)
    a = stratified_bootstrap_ci(interquartile_mean, scores, reps=500, random_state=7)
    b = stratified_bootstrap_ci(interquartile_mean, scores, reps=500, random_state=np.random.default_rng(7))
    c = stratified_bootstrap_ci(interquartile_mean, scores, reps=500, random_state=8)
    assert a == b
    assert a[0] == c[0]  # the point estimate does not depend on the random state
    assert (a[1], a[2]) != (c[1], c[2])


def test_generator_is_advanced_by_the_call() -> None:
    scores = _typical_scores(2)
    rng = np.random.default_rng(0)
    first = stratified_bootstrap_ci(mean, scores, reps=300, random_state=rng)
    second = stratified_bootstrap_ci(mean, scores, reps=300, random_state=rng)
    assert first[1:] != second[1:]


def test_degenerate_scores_give_zero_width_interval() -> None:
    scores = np.full((6, 3), 0.7)
    for metric in (interquartile_mean, median, mean, optimality_gap):
        point, lo, hi = stratified_bootstrap_ci(metric, scores, reps=200, random_state=0)
        assert lo == point == hi
    assert stratified_bootstrap_ci(interquartile_mean, scores, reps=200, random_state=0)[0] == pytest.approx(0.7)


def test_stratification_constant_columns_of_different_scales() -> None:
    # Each task column is constant, at wildly different scales. Resampling runs within
    # a task reproduces the matrix exactly, so EVERY replicate's IQM equals the
    # original; a resample that mixed runs across tasks would change it.
    scores = np.tile(np.array([0.0, 1e6, -3.0, 42.0]), (5, 1))
    replicates: list[float] = []

    def recording_iqm(s: np.ndarray) -> float:
        value = interquartile_mean(s)
        replicates.append(value)
        return value

    point, lo, hi = stratified_bootstrap_ci(recording_iqm, scores, reps=300, random_state=0)
    assert len(replicates) == 301  # the point estimate, then 300 replicates
    assert all(v == point for v in replicates)
    assert lo == point == hi


def test_stratification_runs_stay_in_their_task_and_are_resampled() -> None:
    # Task m's values live in [1000 m, 1000 m + runs): disjoint per task, distinct per run.
    runs, tasks = 6, 4
    scores = 1000.0 * np.arange(tasks)[None, :] + np.arange(runs)[:, None]
    seen: list[np.ndarray] = []

    def record(s: np.ndarray) -> float:
        seen.append(s.copy())
        return mean(s)

    stratified_bootstrap_ci(record, scores, reps=200, random_state=5)
    resamples = seen[1:]
    for s in resamples:
        assert s.shape == (runs, tasks)
        for m in range(tasks):
            assert set(s[:, m]) <= set(scores[:, m])  # never a run of another task
    # With replacement: some replicate repeats a run within a column (P(no repeat in
    # one column) = 6!/6^6 ≈ 1.5 %), and columns are drawn independently of each other.
    assert any(len(set(s[:, 0])) < runs for s in resamples)
    assert any(not np.array_equal(s[:, 0], s[:, 1] - 1000.0) for s in resamples)


def test_bootstrap_distribution_of_a_two_run_mean() -> None:
    # One task, runs {0, 1}: a resample is (0,0), (0,1), (1,0) or (1,1) with prob 1/4
    # each, so the replicate mean is 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4.
    values: list[float] = []

    def record(s: np.ndarray) -> float:
        values.append(mean(s))
        return values[-1]

    stratified_bootstrap_ci(record, np.array([[0.0], [1.0]]), reps=4000, random_state=0)
    reps = np.array(values[1:])
    for v, p in ((0.0, 0.25), (0.5, 0.5), (1.0, 0.25)):
        assert np.mean(reps == v) == pytest.approx(p, abs=0.03)  # ~4 standard errors


def test_vectorised_and_looped_bootstrap_agree() -> None:
    scores = _typical_scores(4, runs=7, tasks=3)
    for name, public in (
        ("iqm", interquartile_mean),
        ("median", median),
        ("mean", mean),
        ("optimality_gap", optimality_gap),
    ):
        looped = stratified_bootstrap_ci(public, scores, reps=400, random_state=11)
        vect = stratified_bootstrap_ci(scoring._KERNELS[name], scores, reps=400, random_state=11, vectorised=True)
        assert looped == pytest.approx(vect, rel=1e-12, abs=1e-12)


def test_two_sample_probability_of_improvement_bootstrap() -> None:
    # x dominates y on every run of every task: P(X > Y) = 1 on every resample.
    x = np.array([[5.0, 9.0], [6.0, 8.0], [7.0, 10.0]])
    y = np.array([[1.0, 2.0], [0.0, 3.0]])
    assert stratified_bootstrap_ci(probability_of_improvement, x, y, reps=300, random_state=0) == (1.0, 1.0, 1.0)

    # x and y the same matrix: point estimate 1/2. Resampling the two independently
    # moves the replicates off 1/2; resampling them with shared indices would not.
    z = _typical_scores(5, runs=8, tasks=3)
    point, lo, hi = stratified_bootstrap_ci(probability_of_improvement, z, z.copy(), reps=500, random_state=0)
    assert point == 0.5
    assert lo < 0.5 < hi


def test_vectorised_probability_of_improvement_matches_looped() -> None:
    x, y = _typical_scores(6, runs=5, tasks=3), _typical_scores(7, runs=4, tasks=3)
    looped = stratified_bootstrap_ci(probability_of_improvement, x, y, reps=300, random_state=2)
    vect = stratified_bootstrap_ci(scoring._probability_of_improvement, x, y, reps=300, random_state=2, vectorised=True)
    assert looped == pytest.approx(vect)


# ----------------------------------------------------------------------------- table
def test_aggregate_table_rows() -> None:
    scores = {"a": _typical_scores(8), "b": _typical_scores(9, runs=3, tasks=2) + 1.0}
    table = aggregate_table(scores, reps=300, seed=0)
    assert list(table) == ["a", "b"]
    for agent, row in table.items():
        assert tuple(row) == scoring.METRICS
        assert row["iqm"][0] == interquartile_mean(scores[agent])
        assert row["median"][0] == median(scores[agent])
        assert row["mean"][0] == mean(scores[agent])
        assert row["optimality_gap"][0] == optimality_gap(scores[agent])
        for _, lo, hi in row.values():
            assert lo <= hi


def test_aggregate_table_is_reproducible_and_independent_of_other_agents() -> None:
    a, b = _typical_scores(10), _typical_scores(11)
    both = aggregate_table({"a": a, "b": b}, reps=300, seed=3)
    alone = aggregate_table({"a": a}, reps=300, seed=3)
    assert both["a"] == alone["a"]
    assert aggregate_table({"b": b, "a": a}, reps=300, seed=3) == both
    other_seed = aggregate_table({"a": a}, reps=300, seed=4)
    assert other_seed["a"]["iqm"][1:] != alone["a"]["iqm"][1:]


def test_aggregate_table_metrics_share_resamples() -> None:
    # With the same resamples, the table's mean interval equals a direct bootstrap with
    # the generator the table derives for this agent.
    a = _typical_scores(12)
    table = aggregate_table({"agent": a}, reps=300, seed=2)
    rng = np.random.default_rng(np.random.SeedSequence([2, *b"agent"]))
    assert table["agent"]["mean"] == pytest.approx(stratified_bootstrap_ci(mean, a, reps=300, random_state=rng))
