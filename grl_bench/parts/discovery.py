"""Hierarchical action discovery: k-means over the action parameters in Ω (Ch. 7a §5, Solution 4).

§5.1–5.2: cluster the action parameters {θ_i} of the particle memory; the cluster
centres are the "discovered actions", a discrete set for RF-SARSA, re-clustered
periodically. Rules the chapter leaves open, fixed here:

* **Clustering.** k-means (Lloyd) by :func:`scipy.cluster.vq.kmeans2` with k-means++
  seeding, the generator passed in, ``iterations`` Lloyd steps, and the best of
  ``restarts`` runs (lowest distortion). Clusters left empty by Lloyd's algorithm are
  dropped, so fewer than k centres may come back; centres are clipped into the action
  box [low, high]^d (a mean of points in the box is in the box; the clip only guards
  rounding and points given outside it).
* **Choosing k** (the chapter's "K selection" limitation, §5.4) — the rule of Pham, Dimov &
  Nguyen (2005, "Selection of K in K-means clustering", Proc. IMechE C 219):
  with S_K the k-means distortion (sum of squared distances to the nearest centre) and
  d the dimension,

      f(1) = 1,  f(K) = S_K / (α_K S_{K−1})  (K ≥ 2),
      α_2 = 1 − 3/(4d),  α_K = α_{K−1} + (1 − α_{K−1})/6  (K > 2),

  α_K S_{K−1} being the distortion that uniformly spread data would keep. The chosen k is
  argmin_K f(K) over 1..k_max if that minimum is below ``structure_threshold``; otherwise
  the data have no cluster structure and k_max centres are used, as a vector quantisation
  covering the explored θ. The paper calls f < 0.85 structure; we require 0.5, because
  uniformly spread θ in a square already give f(4) ≈ 0.85 (the four quadrants) and a
  four-action set is too coarse to control with, while well-separated clusters give
  f(k) ≲ 0.25 (measured: docs/agent_notes.md#discovery).
  Ties in f go to the smaller K. S_{K−1} = 0 (all points on K−1 centres) ends the search.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.cluster.vq import kmeans2, vq

from grl_bench.field.kernel import Array


def _check_thetas(thetas: Array) -> Array:
    thetas = np.asarray(thetas, dtype=np.float64)
    if thetas.ndim == 1:
        thetas = thetas[:, None]
    if thetas.ndim != 2 or thetas.shape[0] == 0:
        raise ValueError(f"thetas must be a non-empty (n, d) array, got shape {thetas.shape}")
    if not np.all(np.isfinite(thetas)):
        raise ValueError("thetas must be finite")
    return thetas


def kmeans(thetas: Array, k: int, rng: np.random.Generator, iterations: int = 20,
           restarts: int = 3) -> tuple[Array, float]:
    """Best-of-``restarts`` k-means: (non-empty centres (k′ ≤ k, d), distortion S_k).

    S_k = Σ_i min_j ‖θ_i − c_j‖² over the returned centres.
    """
    thetas = _check_thetas(thetas)
    if k < 1:
        raise ValueError(f"invalid k={k!r}; must be >= 1")
    if iterations < 1 or restarts < 1:
        raise ValueError(f"invalid iterations={iterations!r} / restarts={restarts!r}; both must be >= 1")
    k = min(k, thetas.shape[0])
    best: Array | None = None
    best_distortion = np.inf
    for _ in range(restarts):
        with warnings.catch_warnings():
            # Empty clusters are dropped below; scipy's warning about them is noise here.
            warnings.simplefilter("ignore")
            try:
                centres, _ = kmeans2(thetas, k, iter=iterations, minit="++", rng=rng)
            except TypeError:  # scipy < 1.15 calls the generator ``seed``
                centres, _ = kmeans2(thetas, k, iter=iterations, minit="++", seed=rng)
        labels, dist = vq(thetas, centres)
        centres = centres[np.unique(labels)]
        distortion = float(np.sum(dist**2))
        if distortion < best_distortion:
            best, best_distortion = centres, distortion
    assert best is not None
    return best, best_distortion


def discover_actions(thetas: Array, k: int, rng: np.random.Generator, low: float, high: float) -> Array:
    """The discovered actions: k′ ≤ k k-means centres of ``thetas``, all inside [low, high]^d.

    Args:
        thetas: action parameters θ_i of the particles, shape (n, d).
        k: number of clusters asked for (capped at n; empty clusters are dropped).
        rng: the generator (k-means++ seeding).
        low, high: the action box.
    """
    if not low < high:
        raise ValueError(f"invalid action box low={low!r}, high={high!r}; need low < high")
    centres, _ = kmeans(thetas, k, rng)
    return np.clip(centres, low, high)


def pham_alphas(k_max: int, dim: int) -> Array:
    """α_K for K = 1..k_max (α_1 is unused and set to 1); Pham et al. (2005), eq. (3)."""
    alphas = np.ones(k_max)
    if k_max >= 2:
        alphas[1] = 1.0 - 3.0 / (4.0 * dim)
    for K in range(3, k_max + 1):
        alphas[K - 1] = alphas[K - 2] + (1.0 - alphas[K - 2]) / 6.0
    return alphas


def choose_k(thetas: Array, k_max: int, rng: np.random.Generator, structure_threshold: float = 0.5) -> int:
    """k by the rule of Pham et al. (2005) (module docstring); k_max if there is no structure.

    Returns an integer in [1, min(k_max, n)].
    """
    thetas = _check_thetas(thetas)
    if k_max < 1:
        raise ValueError(f"invalid k_max={k_max!r}; must be >= 1")
    if not 0.0 < structure_threshold <= 1.0:
        raise ValueError(f"invalid structure_threshold={structure_threshold!r}; must be in (0, 1]")
    k_max = min(k_max, thetas.shape[0])
    alphas = pham_alphas(k_max, thetas.shape[1])
    f = np.full(k_max, np.inf)
    f[0] = 1.0
    previous = kmeans(thetas, 1, rng)[1]
    for K in range(2, k_max + 1):
        if previous <= 0.0:
            break
        distortion = kmeans(thetas, K, rng)[1]
        f[K - 1] = distortion / (alphas[K - 1] * previous)
        previous = distortion
    best = int(np.argmin(f))
    return best + 1 if f[best] < structure_threshold else k_max
