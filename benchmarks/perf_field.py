"""Field speed: the reinforcement field's operations against references measured in the same run.

At N ∈ {250, 1000, 4000} particles of dimension d = 24 (φ(s) 16, θ 8), one BLAS thread:

* value + ∇_θQ⁺ for 1 and for 8 queries, against the chapter's per-particle ``grad_q_plus`` loop
  (Ch. 7a §2.4; here generously fused with its ``q_plus`` loop so the kernel is evaluated once);
* one value query, against scikit-learn's ``GaussianProcessRegressor.predict`` with the same
  fixed kernel on the same particles;
* a value change (``add_to_values`` of one particle) and an evicting insert (remove + insert)
  at capacity, against ``scipy.linalg.cho_solve`` of one right-hand side with the same K;
* ARD (``grl_bench.field.ard.fit_ard`` on a 200-particle subset), against scikit-learn's fit on it.

Every number is a ratio to its reference, measured in the same process, because the machines are
shared and noisy (targets of issue 10: insert ≤ 1× cho_solve at N = 1000, value ≤ 0.2× predict,
value + ∇ ≥ 300× the loop).

    OPENBLAS_NUM_THREADS=1 python benchmarks/perf_field.py [--sizes 250 1000 4000] [--repeats 7]

scikit-learn is not a dependency of the suite: ``pip install -e '.[bench]'``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import grl_bench  # noqa: F401  (first, before numpy: it sets the one-BLAS-thread, SIMD and MUJOCO_GL defaults, docs/design.md §8)

# isort: split
import numpy as np
import scipy.linalg

from grl_bench.field import ReinforcementField
from grl_bench.field.ard import ARDBounds, fit_ard
from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import ARDRBFKernel

D_S, D_A = 16, 8
NOISE = 0.5


def timeit(fn: Callable[[], object], repeats: int, min_time: float = 0.05) -> float:
    """Median over ``repeats`` of the mean seconds per call (calls per repeat sized to ≥ min_time)."""
    fn()
    n, t = 1, 0.0
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        t = time.perf_counter() - t0
        if t >= min_time or n >= 1 << 16:
            break
        n *= 2
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - t0) / n)
    return float(np.median(runs))


def chapter_value_and_grad(particles: list[tuple[np.ndarray, float]], alpha: np.ndarray, z: np.ndarray,
                           ls: np.ndarray, sf2: float) -> tuple[float, np.ndarray]:
    """The chapter's per-particle loop (``q_plus`` and ``grad_q_plus`` fused)."""
    q = 0.0
    grad = np.zeros(D_A)
    for (z_i, _), a_i in zip(particles, alpha, strict=True):
        diff = z - z_i
        k = sf2 * np.exp(-0.5 * np.sum((diff / ls) ** 2))
        q += a_i * k
        grad += a_i * (-diff[D_S:] / ls[D_S:] ** 2 * k)
    return q, grad


def build_field(n: int, rng: np.random.Generator) -> ReinforcementField:
    kernel = ARDRBFKernel.from_lengthscales(np.full(D_S + D_A, 1.5), 4.0)
    f = ReinforcementField(kernel, D_S, capacity=n, noise_variance=NOISE)
    f.memory.points[:n] = rng.uniform(-1, 1, (n, D_S + D_A))
    f.memory.values[:n] = rng.normal(size=n)
    f.memory.size = n
    f.refactor()
    return f


def build_iterative(n: int, rng: np.random.Generator) -> IterativeField:
    """The iterative field on random particles (as :func:`build_field`), memory full, eviction 'redundant'."""
    kernel = ARDRBFKernel.from_lengthscales(np.full(D_S + D_A, 1.5), 4.0)
    f = IterativeField(kernel, D_S, capacity=n, noise_variance=NOISE, eviction="redundant")
    f.memory.points[:n] = rng.uniform(-1, 1, (n, D_S + D_A))
    f.memory.values[:n] = rng.normal(size=n)
    f.memory.size = n
    f.refactor()
    return f


def measure_solvers(n: int, repeats: int, rng: np.random.Generator, exact: bool) -> dict[str, float]:
    """{operation: seconds} of the exact field (when ``exact``) and the iterative field at N = n, memory
    full: a value change, an evicting insert (the exact field's LRU rank-2 update; the iterative field's
    'redundant' eviction, its candidates' rows included) and value + ∇θ of the 88 chain points of one
    default Langevin decision (8 chains × 11 points) through the fast path, in float64 and float32."""
    from grl_bench.field.maximise import field_value_and_grad

    out: dict[str, float] = {}
    new = rng.uniform(-1, 1, (64, D_S + D_A))
    phi = rng.uniform(-1, 1, (1, D_S))
    theta = rng.uniform(-1, 1, (88, D_A))
    for name, build in (("exact", build_field), ("iterative", build_iterative)):
        if name == "exact" and not exact:
            continue
        f: ReinforcementField = build(n, rng)
        j = np.array([n // 2])
        counter = iter(range(1 << 30))
        out[f"{name}: value change + settle"] = timeit(
            lambda: (f.add_to_values(j, np.array([1e-3])), f.settle()), repeats)  # noqa: B023
        out[f"{name}: evicting insert + settle"] = timeit(
            lambda: (f.insert(new[next(counter) % 64], 0.5), f.settle()), repeats)  # noqa: B023
        out[f"{name}: Langevin decision's 88 points"] = timeit(
            lambda: field_value_and_grad(f, phi)(theta), repeats)  # noqa: B023
        out[f"{name}: the same in float32 (the chains' default, docs/design.md §7)"] = timeit(
            lambda: field_value_and_grad(f, phi, np.float32)(theta), repeats)  # noqa: B023
        out[f"{name}: memory (MB)"] = (f._P.nbytes if name == "exact" else 0) / 1e6 + 3 * f.memory.points.nbytes / 1e6
    return out


def measure(n: int, repeats: int, rng: np.random.Generator) -> dict[str, tuple[float, float]]:
    """{operation: (ours s, reference s)} at N = n."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    warnings.filterwarnings("ignore", category=ConvergenceWarning)  # bounds hit on random targets

    f = build_field(n, rng)
    Z, q = f.memory.Z.copy(), f.memory.q.copy()
    ls, sf2 = f.kernel.lengthscales, f.kernel.signal_variance
    out: dict[str, tuple[float, float]] = {}

    # the chapter's loop is O(N) Python iterations: time it once per call, fewer repeats
    particles = list(zip(Z, q, strict=True))
    alpha = f.alpha.copy()
    z1 = rng.uniform(-1, 1, (1, D_S + D_A))
    z8 = rng.uniform(-1, 1, (8, D_S + D_A))
    loop1 = timeit(lambda: chapter_value_and_grad(particles, alpha, z1[0], ls, sf2), max(3, repeats // 2), 0.02)
    v, g = f.value_and_action_gradient(z1)
    v_ref, g_ref = chapter_value_and_grad(particles, alpha, z1[0], ls, sf2)
    assert np.allclose(v, v_ref, rtol=1e-9) and np.allclose(g, g_ref, rtol=1e-9, atol=1e-12), "field ≠ loop"
    out["value+∇θ, 1 query"] = (timeit(lambda: f.value_and_action_gradient(z1), repeats), loop1)
    out["value+∇θ, 8 queries (per query)"] = (timeit(lambda: f.value_and_action_gradient(z8), repeats) / 8, loop1)

    gpr = GaussianProcessRegressor(ConstantKernel(sf2, "fixed") * RBF(ls, "fixed"), alpha=NOISE, optimizer=None)
    gpr.fit(Z, q)
    assert np.allclose(gpr.predict(z1), f.value(z1), rtol=1e-8, atol=1e-10), "field ≠ scikit-learn"
    out["one value query"] = (timeit(lambda: f.value(z1), repeats), timeit(lambda: gpr.predict(z1), repeats))

    K = f.kernel(Z)
    K[np.diag_indices(n)] += NOISE
    cho = scipy.linalg.cho_factor(K, lower=True, check_finite=False)
    y = rng.normal(size=n)
    t_cho = timeit(lambda: scipy.linalg.cho_solve(cho, y, check_finite=False), repeats)
    j = np.array([n // 2])
    out["value change (1 particle)"] = (timeit(lambda: f.add_to_values(j, np.array([1e-6])), repeats), t_cho)
    new = rng.uniform(-1, 1, (64, D_S + D_A))
    counter = iter(range(1 << 30))
    out["evicting insert (remove + insert)"] = (
        timeit(lambda: f.insert(new[next(counter) % 64], 0.5), repeats), t_cho)

    m = min(n, 200)
    sub = rng.choice(n, m, replace=False)
    Zs, ys = f.memory.Z[sub].copy(), f.memory.q[sub].copy()
    start = ARDRBFKernel.from_lengthscales(np.full(D_S + D_A, 1.5), 4.0)
    bounds = ARDBounds()
    sk = ConstantKernel(4.0, bounds.signal_variance) * RBF(np.full(D_S + D_A, 1.5), bounds.lengthscale)
    t_ard = timeit(lambda: fit_ard(start, NOISE, Zs, ys, bounds), 3, 0.0)
    t_sk = timeit(lambda: GaussianProcessRegressor(sk, alpha=NOISE, n_restarts_optimizer=0).fit(Zs, ys), 3, 0.0)
    out[f"ARD fit ({m} particles)"] = (t_ard, t_sk)
    out["_cho_solve"] = (t_cho, t_cho)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[250, 1000, 4000], help="particle counts N")
    ap.add_argument("--repeats", type=int, default=7, help="timing repeats (the median is reported)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random particles")
    ap.add_argument("--solvers", type=int, nargs="*", default=None, metavar="N",
                    help="instead: the exact and the iterative field (issue 37) at these N, as ratios to one "
                         "cho_solve at N = 1000 measured in the same run (e.g. --solvers 1000 3000 10000)")
    ap.add_argument("--exact-max", type=int, default=10000, help="with --solvers: largest N for the exact field")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    if args.solvers is not None:
        ref = build_field(1000, rng)
        K = ref.kernel(ref.memory.Z)
        K[np.diag_indices(1000)] += NOISE
        cho = scipy.linalg.cho_factor(K, lower=True, check_finite=False)
        y = rng.normal(size=1000)
        t_cho = timeit(lambda: scipy.linalg.cho_solve(cho, y, check_finite=False), args.repeats)
        print(f"d = {D_S + D_A}; BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}; one cho_solve at N = 1000: "
              f"{t_cho * 1e6:.1f} µs (the unit of the ratios)\n")
        print("| N | operation | time | / cho_solve(1000) |")
        print("|---|---|---|---|")
        for n in args.solvers:
            for op, t in measure_solvers(n, args.repeats, rng, n <= args.exact_max).items():
                if op.endswith("(MB)"):
                    print(f"| {n} | {op} | {t:.0f} MB | |")
                else:
                    print(f"| {n} | {op} | {t * 1e3:.3f} ms | {t / t_cho:.1f}× |")
        return
    refs = {"value+∇θ, 1 query": "chapter loop", "value+∇θ, 8 queries (per query)": "chapter loop",
            "one value query": "sklearn predict", "value change (1 particle)": "cho_solve",
            "evicting insert (remove + insert)": "cho_solve"}
    print(f"d = {D_S + D_A} (φ(s) {D_S}, θ {D_A}); BLAS threads {os.environ['OPENBLAS_NUM_THREADS']}; "
          "ratio = ours / reference (speed-up = reference / ours)\n")
    print("| N | operation | ours | reference | ours / reference | speed-up |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes:
        res = measure(n, args.repeats, rng)
        t_cho = res.pop("_cho_solve")[0]
        for op, (ours, ref) in res.items():
            name = refs.get(op, "sklearn fit")
            print(f"| {n} | {op} | {ours * 1e6:.1f} µs | {ref * 1e6:.1f} µs ({name}) | {ours / ref:.3f} | "
                  f"{ref / ours:.1f}× |")
        print(f"| {n} | (cho_solve, one right-hand side) | {t_cho * 1e6:.1f} µs | | | |")


if __name__ == "__main__":
    main()
