"""Aggregate scores over seeds and tasks, as defined by rliable (docs/design.md §6).

Plain numpy functions on score matrices of shape (runs × tasks): ``scores[n, m]`` is
the (normalised) score of run ``n`` on task ``m``. The definitions are those of
Agarwal et al., 2021, "Deep Reinforcement Learning at the Edge of the Statistical
Precipice" (NeurIPS), as implemented in ``rliable/metrics.py`` and
``rliable/library.py``:

===========================  =====================================================
:func:`normalised_score`     (R − R_random) / (R_top − R_random)
:func:`interquartile_mean`   25 %-trimmed mean of the pooled runs × tasks scores
                             (``aggregate_iqm``)
:func:`median`               median over tasks of the per-task mean (``aggregate_median``)
:func:`mean`                 mean over tasks of the per-task mean (``aggregate_mean``)
:func:`optimality_gap`       γ − mean(min(scores, γ)) over pooled scores
                             (``aggregate_optimality_gap``)
:func:`probability_of_improvement`  P(X_m > Y_m) per task by the Mann–Whitney U
                             statistic / (n·m), averaged over tasks
:func:`stratified_bootstrap_ci`     percentile interval of any of the above under
                             the stratified bootstrap (runs resampled within each task)
:func:`aggregate_table`      IQM, median, mean and optimality gap with intervals for
                             every agent of a leaderboard
===========================  =====================================================

The ``rliable`` package itself is deliberately *not* a dependency: it pulls in
``arch`` (and with it pandas and statsmodels), ``absl-py`` and seaborn for what is,
here, some forty lines of numpy. The definitions are re-implemented and the tests
check them against matrices whose answers are worked out by hand (including the
case of rliable's own unit test).

Choices, stated so that a reader can compare numbers with rliable's:

* **IQM of a sample whose size is not a multiple of 4.** Like rliable we call
  ``scipy.stats.trim_mean(x, 0.25)``, which cuts ``int(0.25·N)`` values from each
  end of the sorted pooled scores and averages the rest. For N = 6 that is the
  mean of the middle four, not a fractionally weighted "middle 50 %".
* **Probability of improvement** is computed directly as
  (#{x > y} + ½ #{x = y}) / (n·m) over all pairs, which is exactly scipy's
  Mann–Whitney U statistic of ``x`` divided by n·m. rliable special-cases
  identical columns as 0.5 (an old scipy raised on them); the pair count gives
  exactly 0.5 there too, so no special case is needed.
* **Stratified bootstrap.** Each replicate draws, independently for every task
  column and with replacement, ``runs`` run indices of that task (rliable's
  ``StratifiedBootstrap`` with ``task_bootstrap=False``: the tasks are fixed, the
  seeds are the random sample). Several score arrays (as for the probability of
  improvement) are resampled independently of each other
  (rliable's ``StratifiedIndependentBootstrap``). All index arrays are drawn at
  once with shape (reps, runs, tasks) from the generator passed in — never from
  numpy's global state.
* **Percentile interval**: the (1 − c)/2 and (1 + c)/2 quantiles of the replicates,
  with numpy's default linear interpolation. A percentile interval need not
  contain the point estimate in general (skewed or very discrete statistics); on
  the matrices of this suite it does, and the tests check that on typical data.
* **aggregate_table** seeds each agent's generator from (seed, agent name), so an
  agent's row does not change when another agent is added to or removed from the
  leaderboard, and its four metrics are computed on the same resamples (as
  rliable does when one function returns all metrics at once).
* Input is validated: an array that is not 2-D, is empty, holds NaN or ±inf, or
  disagrees with its partner on the number of tasks raises ``ValueError`` naming
  the offending value.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import scipy.stats
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
Interval = tuple[float, float, float]
"""(point estimate, lower bound, upper bound)."""

METRICS: tuple[str, ...] = ("iqm", "median", "mean", "optimality_gap")
"""The aggregate metrics of :func:`aggregate_table`, in the order of a leaderboard row."""

# Upper bound on the number of elements of one vectorised chunk of bootstrap work.
_CHUNK_ELEMENTS = 1 << 22


# --------------------------------------------------------------------------- validation
def _as_scores(name: str, scores: ArrayLike) -> Array:
    """Return ``scores`` as a finite, non-empty float64 (runs × tasks) matrix or raise."""
    try:
        arr = np.asarray(scores, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric (runs × tasks) array: {exc}") from None
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D (runs × tasks) array, got shape {arr.shape}; "
            "reshape a single task's runs to (runs, 1)"
        )
    if arr.size == 0:
        raise ValueError(f"{name} is empty (shape {arr.shape}); need at least one run and one task")
    bad = ~np.isfinite(arr)
    if bad.any():
        run, task = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name} holds a non-finite score {arr[run, task]} at run {run}, task {task} "
            f"({int(bad.sum())} non-finite in all)"
        )
    return arr


def _check_same_tasks(names: list[str], arrays: list[Array]) -> None:
    """Raise if the score arrays disagree on the number of tasks (columns)."""
    counts = {name: arr.shape[1] for name, arr in zip(names, arrays, strict=True)}
    if len(set(counts.values())) > 1:
        detail = ", ".join(f"{n} has {c}" for n, c in counts.items())
        raise ValueError(f"score arrays must have the same number of tasks (columns): {detail}")


def _finite_float(name: str, value: float) -> float:
    """Return ``value`` as a finite float or raise ``ValueError`` naming it."""
    out = float(value)
    if not np.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def _as_generator(random_state: np.random.Generator | int) -> np.random.Generator:
    """A ``numpy.random.Generator`` from a generator (used as is) or an integer seed."""
    if isinstance(random_state, np.random.Generator):
        return random_state
    if isinstance(random_state, bool) or not isinstance(random_state, int | np.integer):
        raise TypeError(
            "random_state must be a numpy.random.Generator or an int seed, "
            f"got {type(random_state).__name__} {random_state!r}"
        )
    if random_state < 0:
        raise ValueError(f"random_state seed must be >= 0, got {random_state}")
    return np.random.default_rng(int(random_state))


# ---------------------------------------------------- metric kernels on (..., runs, tasks)
# The kernels take stacks of score matrices (the bootstrap's (reps, runs, tasks) array)
# and return one value per matrix. The public functions validate and call them.
def _iqm(scores: Array) -> Array:
    pooled = scores.reshape(*scores.shape[:-2], -1)
    return np.asarray(scipy.stats.trim_mean(pooled, proportiontocut=0.25, axis=-1))


def _median(scores: Array) -> Array:
    return np.median(np.mean(scores, axis=-2), axis=-1)


def _mean(scores: Array) -> Array:
    return np.mean(np.mean(scores, axis=-2), axis=-1)


def _optimality_gap(scores: Array, gamma: float = 1.0) -> Array:
    return gamma - np.mean(np.minimum(scores, gamma), axis=(-2, -1))


def _probability_of_improvement(x: Array, y: Array) -> Array:
    # Pairs (i, j) of runs of the same task: x[..., i, None, m] against y[..., None, j, m].
    xi, yj = x[..., :, None, :], y[..., None, :, :]
    greater = np.count_nonzero(xi > yj, axis=(-3, -2))
    ties = np.count_nonzero(xi == yj, axis=(-3, -2))
    pairs = x.shape[-2] * y.shape[-2]
    # (greater + ties/2) / pairs in integers first, so identical columns give exactly 0.5.
    per_task = (2 * greater + ties) / (2 * pairs)
    return np.mean(per_task, axis=-1)


_KERNELS: dict[str, Callable[[Array], Array]] = {
    "iqm": _iqm,
    "median": _median,
    "mean": _mean,
    "optimality_gap": _optimality_gap,
}


# ------------------------------------------------------------------------ public metrics
def normalised_score(raw: ArrayLike, random_ref: ArrayLike, top_ref: ArrayLike) -> Array:
    """Normalised score (R − R_random) / (R_top − R_random) (Agarwal et al., 2021, §2).

    0 is the random policy's return, 1 the reference policy's (the task's oracle,
    docs/design.md §6). Broadcasts: ``raw`` may be a (runs × tasks) matrix with
    per-task references of shape (tasks,), or scalars throughout (a numpy float64 is
    returned). A top reference below the random one is allowed —
    the formula still maps random to 0 and top to 1.

    Raises:
        ValueError: if any input is non-finite, if the shapes do not broadcast, or
            if top_ref equals random_ref for some task (the score is undefined).
    """
    arrays = {}
    for name, value in (("raw", raw), ("random_ref", random_ref), ("top_ref", top_ref)):
        arr = np.asarray(value, dtype=np.float64)
        bad = ~np.isfinite(arr)
        if bad.any():
            where = tuple(int(i) for i in np.argwhere(bad)[0]) if arr.ndim else ()
            at = f" at index {where}" if where else ""
            raise ValueError(f"{name} holds a non-finite value {arr[where] if where else arr}{at}")
        arrays[name] = arr
    r, lo, hi = arrays["raw"], arrays["random_ref"], arrays["top_ref"]
    try:
        span = np.broadcast_to(hi - lo, np.broadcast_shapes(r.shape, lo.shape, hi.shape))
    except ValueError:
        raise ValueError(f"shapes do not broadcast: raw {r.shape}, random_ref {lo.shape}, top_ref {hi.shape}") from None
    same = (hi - lo) == 0
    if np.any(same):
        where = tuple(int(i) for i in np.argwhere(same)[0]) if same.ndim else ()
        at = f" at index {where}" if where else ""
        value = float(np.broadcast_to(hi, same.shape)[where])
        raise ValueError(
            f"top_ref equals random_ref (both {value}){at}: the normalised score "
            "(R - R_random) / (R_top - R_random) is undefined"
        )
    return (r - lo) / span


def interquartile_mean(scores: ArrayLike) -> float:
    """Interquartile mean (IQM) over all runs × tasks pooled (rliable ``aggregate_iqm``).

    The mean of the middle 50 % of the sorted pooled scores:
    ``scipy.stats.trim_mean(scores.ravel(), proportiontocut=0.25)``, which cuts
    ``int(0.25·N)`` scores from each end (Agarwal et al., 2021, §4.1).

    Args:
        scores: (runs × tasks) matrix.
    """
    return float(_iqm(_as_scores("scores", scores)))


def median(scores: ArrayLike) -> float:
    """Median over tasks of the per-task mean score (rliable ``aggregate_median``).

    Each task's runs are averaged first, then the median is taken across tasks
    (Agarwal et al., 2021, §4.1, "median of mean scores").

    Args:
        scores: (runs × tasks) matrix.
    """
    return float(_median(_as_scores("scores", scores)))


def mean(scores: ArrayLike) -> float:
    """Mean over tasks of the per-task mean score (rliable ``aggregate_mean``).

    With the same number of runs on every task this equals the mean of the pooled
    scores.

    Args:
        scores: (runs × tasks) matrix.
    """
    return float(_mean(_as_scores("scores", scores)))


def optimality_gap(scores: ArrayLike, gamma: float = 1.0) -> float:
    """Optimality gap γ − mean(min(scores, γ)) over pooled runs × tasks
    (rliable ``aggregate_optimality_gap``; Agarwal et al., 2021, §4.1).

    How far the scores fall short of the target γ, with scores above γ clipped to
    it so that surplus on one task cannot hide a shortfall on another. Lower is
    better.

    Args:
        scores: (runs × tasks) matrix.
        gamma: the target score (1 = the reference policy of the normalisation).
    """
    gamma = _finite_float("gamma", gamma)
    return float(_optimality_gap(_as_scores("scores", scores), gamma))


def probability_of_improvement(x: ArrayLike, y: ArrayLike) -> float:
    """Average probability of improvement P(X > Y) (rliable ``probability_of_improvement``).

    For each task m, P(X_m > Y_m) is the Mann–Whitney U statistic of X's runs
    against Y's divided by n·m: the fraction of the n·m run pairs in which X
    scores higher, a tie counting ½. The result is the mean over tasks
    (Agarwal et al., 2021, §4.2). P(X > Y) + P(Y > X) = 1.

    Args:
        x: (runs_x × tasks) scores of algorithm X.
        y: (runs_y × tasks) scores of algorithm Y; same tasks, any number of runs.
    """
    xs, ys = _as_scores("x", x), _as_scores("y", y)
    _check_same_tasks(["x", "y"], [xs, ys])
    return float(_probability_of_improvement(xs, ys))


# --------------------------------------------------------------------------- bootstrap
def stratified_bootstrap_ci(
    metric_fn: Callable[..., float | Array],
    *score_arrays: ArrayLike,
    reps: int = 2000,
    confidence: float = 0.95,
    random_state: np.random.Generator | int,
    vectorised: bool = False,
) -> Interval:
    """Point estimate and stratified-bootstrap percentile interval of a metric.

    The stratified bootstrap of Agarwal et al., 2021 (§4, App. A; rliable
    ``StratifiedBootstrap`` / ``StratifiedIndependentBootstrap`` with the
    ``percentile`` method): each replicate resamples, with replacement and
    independently for every task, the runs of that task; several score arrays
    are resampled independently of each other. Tasks are never resampled and runs
    are never moved between tasks.

    Args:
        metric_fn: the statistic, called as ``metric_fn(*score_arrays)`` on
            (runs × tasks) matrices — e.g. :func:`interquartile_mean`, or
            :func:`probability_of_improvement` with two arrays.
        *score_arrays: one or more (runs × tasks) matrices with the same number
            of tasks (their numbers of runs may differ).
        reps: number of bootstrap replicates.
        confidence: coverage of the two-sided interval, in (0, 1).
        random_state: a ``numpy.random.Generator`` (advanced by the call) or an
            int seed. The same state gives the same interval.
        vectorised: if True, ``metric_fn`` is called on stacks of shape
            (chunk, runs, tasks) and must return one value per stacked matrix;
            otherwise it is called once per replicate.

    Returns:
        (point estimate on the original data, lower bound, upper bound).

    Raises:
        ValueError: on bad score arrays, bad ``reps``/``confidence``, a metric that
            returns non-finite values, or (vectorised) a result of the wrong shape.
    """
    if not score_arrays:
        raise ValueError("stratified_bootstrap_ci needs at least one score array")
    names = [f"score_arrays[{i}]" for i in range(len(score_arrays))]
    arrays = [_as_scores(n, a) for n, a in zip(names, score_arrays, strict=True)]
    _check_same_tasks(names, arrays)
    if isinstance(reps, bool) or not isinstance(reps, int | np.integer) or reps < 1:
        raise ValueError(f"reps must be a positive int, got {reps!r}")
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    rng = _as_generator(random_state)
    reps = int(reps)

    point = float(metric_fn(*arrays))
    if not np.isfinite(point):
        raise ValueError(f"metric_fn returned a non-finite point estimate {point}")

    # Stratified resampling: indices[r, i, m] is the run of task m that fills row i of
    # replicate r; the task index is the column itself, so runs never cross tasks.
    indices = [rng.integers(0, a.shape[0], size=(reps, *a.shape)) for a in arrays]
    task_of_column = [np.arange(a.shape[1])[None, None, :] for a in arrays]

    replicates = np.empty(reps)
    if vectorised:
        per_rep = max(a.size for a in arrays) * max(a.shape[0] for a in arrays)
        chunk = max(1, _CHUNK_ELEMENTS // per_rep)
        for start in range(0, reps, chunk):
            stop = min(start + chunk, reps)
            resampled = [a[idx[start:stop], col] for a, idx, col in zip(arrays, indices, task_of_column, strict=True)]
            values = np.asarray(metric_fn(*resampled), dtype=np.float64)
            if values.shape != (stop - start,):
                raise ValueError(
                    f"vectorised metric_fn returned shape {values.shape} for a stack of "
                    f"{stop - start} score matrices; expected ({stop - start},)"
                )
            replicates[start:stop] = values
    else:
        for r in range(reps):
            resampled = [a[idx[r], col[0]] for a, idx, col in zip(arrays, indices, task_of_column, strict=True)]
            replicates[r] = float(metric_fn(*resampled))
    bad = ~np.isfinite(replicates)
    if bad.any():
        first = int(np.argmax(bad))
        raise ValueError(f"metric_fn returned a non-finite value {replicates[first]} on replicate {first}")

    tail = (1.0 - confidence) / 2.0
    lower, upper = np.quantile(replicates, [tail, 1.0 - tail])
    return point, float(lower), float(upper)


def aggregate_table(
    score_dict: Mapping[str, ArrayLike],
    reps: int = 2000,
    seed: int = 0,
    confidence: float = 0.95,
) -> dict[str, dict[str, Interval]]:
    """IQM, median, mean and optimality gap (γ = 1) with stratified-bootstrap intervals.

    The leaderboard summary of Agarwal et al., 2021 (Fig. 1 / rliable
    ``get_interval_estimates``) for every agent.

    Args:
        score_dict: agent name → its (runs × tasks) normalised scores. Agents may
            have different numbers of runs and tasks.
        reps: bootstrap replicates per agent.
        seed: non-negative int; agent ``a`` resamples with the generator seeded by
            (seed, a), shared by its four metrics.
        confidence: coverage of the intervals.

    Returns:
        ``{agent: {"iqm": (pt, lo, hi), "median": ..., "mean": ..., "optimality_gap": ...}}``.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if not score_dict:
        raise ValueError("score_dict is empty: no agents to score")
    table: dict[str, dict[str, Interval]] = {}
    for agent, scores in score_dict.items():
        if not isinstance(agent, str):
            raise ValueError(f"agent names must be str, got {type(agent).__name__} {agent!r}")
        arr = _as_scores(f"score_dict[{agent!r}]", scores)
        entropy = [int(seed), *agent.encode("utf-8")]
        table[agent] = {
            metric: stratified_bootstrap_ci(
                _KERNELS[metric],
                arr,
                reps=reps,
                confidence=confidence,
                # A fresh generator from the same entropy: every metric sees the same resamples.
                random_state=np.random.default_rng(np.random.SeedSequence(entropy)),
                vectorised=True,
            )
            for metric in METRICS
        }
    return table
