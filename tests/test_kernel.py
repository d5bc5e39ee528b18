"""Property tests of the ARD RBF kernel (grl_bench/field/kernel.py, docs/design.md §3)."""

from __future__ import annotations

import numpy as np
import pytest

from grl_bench.field.kernel import ARDRBFKernel


def _random_kernel(rng: np.random.Generator, d: int) -> ARDRBFKernel:
    return ARDRBFKernel.from_lengthscales(rng.uniform(0.3, 2.0, d), float(rng.uniform(0.5, 3.0)))


def _loop_gram(kernel: ARDRBFKernel, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    ell = kernel.lengthscales
    out = np.empty((X.shape[0], Y.shape[0]))
    for i, x in enumerate(X):
        for j, y in enumerate(Y):
            r2 = sum(((x[d] - y[d]) / ell[d]) ** 2 for d in range(len(x)))
            out[i, j] = kernel.signal_variance * np.exp(-0.5 * r2)
    return out


@pytest.mark.parametrize("d", [1, 2, 5])
def test_gram_block_equals_loop_formula(d: int) -> None:
    rng = np.random.default_rng(10 + d)
    kernel = _random_kernel(rng, d)
    X = rng.normal(size=(7, d))
    Y = rng.normal(size=(4, d)) * 1.5
    K = kernel(X, Y)
    assert K.shape == (7, 4)
    np.testing.assert_allclose(K, _loop_gram(kernel, X, Y), rtol=1e-11, atol=1e-14)
    # a single 1-D point is one row
    np.testing.assert_allclose(kernel(X[0], Y), K[:1], rtol=1e-12)


def test_gram_is_symmetric_psd_with_signal_variance_diagonal() -> None:
    rng = np.random.default_rng(1)
    kernel = _random_kernel(rng, 3)
    X = rng.uniform(-1, 1, size=(40, 3))
    K = kernel(X)
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.diag(K), kernel.signal_variance, rtol=1e-12)
    np.testing.assert_allclose(kernel.diag(X), kernel.signal_variance)
    assert np.linalg.eigvalsh(0.5 * (K + K.T)).min() > -1e-10 * kernel.signal_variance * len(X)
    assert np.all(K > 0) and np.all(K <= kernel.signal_variance * (1 + 1e-12))


def test_hyperparameters_live_in_log_space() -> None:
    kernel = ARDRBFKernel.from_lengthscales([0.5, 2.0], 3.0)
    np.testing.assert_allclose(kernel.theta, np.log([0.5, 2.0, 3.0]))
    np.testing.assert_allclose(kernel.lengthscales, [0.5, 2.0])
    assert kernel.signal_variance == pytest.approx(3.0)
    again = kernel.with_theta(kernel.theta)
    np.testing.assert_array_equal(again.theta, kernel.theta)
    assert again.log_lengthscales is not kernel.log_lengthscales


@pytest.mark.parametrize(
    "d, dims",
    [(1, slice(0, 1)), (3, slice(1, 3)), (4, slice(0, 4)), (5, slice(2, 4)), (6, slice(5, 6))],
)
def test_weighted_input_gradient_matches_central_differences(d: int, dims: slice) -> None:
    rng = np.random.default_rng(100 + d)
    kernel = _random_kernel(rng, d)
    X = rng.uniform(-1, 1, size=(5, d))
    Y = rng.uniform(-1, 1, size=(8, d))
    w = rng.normal(size=8)
    G = kernel.weighted_input_gradient(X, Y, w, dims)
    idx = range(d)[dims]
    assert G.shape == (5, len(idx))
    h = 1e-6
    fd = np.empty_like(G)
    for c, dd in enumerate(idx):
        e = np.zeros(d)
        e[dd] = h
        fd[:, c] = (kernel(X + e, Y) @ w - kernel(X - e, Y) @ w) / (2 * h)
    np.testing.assert_allclose(G, fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("which", range(4))
def test_gradient_theta_matches_log_space_finite_differences(which: int) -> None:
    rng = np.random.default_rng(7)
    kernel = _random_kernel(rng, 3)
    X = rng.uniform(-1, 1, size=(9, 3))
    K, dK = kernel.gradient_theta(X)
    assert dK.shape == (9, 9, 4)
    np.testing.assert_allclose(K, kernel(X), rtol=1e-14)
    h = 1e-6
    e = np.zeros(4)
    e[which] = h
    fd = (kernel.with_theta(kernel.theta + e)(X) - kernel.with_theta(kernel.theta - e)(X)) / (2 * h)
    np.testing.assert_allclose(dK[:, :, which], fd, rtol=1e-6, atol=1e-9)


def test_bad_hyperparameters_and_wrong_dimension_raise() -> None:
    with pytest.raises(ValueError, match="nan"):
        ARDRBFKernel(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="-1"):
        ARDRBFKernel.from_lengthscales([1.0, -1.0])
    kernel = ARDRBFKernel.from_lengthscales([1.0, 1.0, 1.0])
    # a (n, 1) array must not broadcast silently against 3 lengthscales
    with pytest.raises(ValueError, match="dim"):
        kernel(np.zeros((4, 1)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="dim"):
        kernel(np.zeros((4, 3)), np.zeros((2, 2)))
