"""The kernels of the reinforcement field (docs/design.md §3): the ARD RBF kernel and the additive-action kernel.

k(z, z') = σ_f² exp(-½ Σ_d (z_d − z'_d)² / ℓ_d²)

Hyperparameters live in log space, as in scikit-learn's kernel module:
``log_lengthscales`` (one per input dimension) and ``log_signal_variance``
(log σ_f²). Gram blocks are computed with matrix products on the scaled inputs
z/ℓ, never with a Python loop over points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def state_action_points(phi_s: Array, theta: Array) -> Array:
    """The augmented points z = (φ(s), θ) of a batch of actions θ (C, d_a) at one state φ(s)."""
    phi_s = np.asarray(phi_s, dtype=np.float64).reshape(-1)
    return np.hstack([np.broadcast_to(phi_s, (theta.shape[0], phi_s.shape[0])), theta])


def _as_2d(x: Array) -> Array:
    x = np.asarray(x, dtype=np.float64)
    return x[None, :] if x.ndim == 1 else x


def sq_dist_rows(A: Array, B: Array) -> Array:
    """‖a − b‖² between every row a of A and b of B, shape (n, m): one matrix product, clipped at 0."""
    return np.maximum((A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * (A @ B.T), 0.0)


def scaled_rbf(A: Array, sq_a: Array, B: Array, sq_b: Array) -> Array:
    """exp(−½ ‖a − b‖²) for every row a of A against every row b of B, shape (len(A), len(B)), for
    rows already divided by the lengthscales, given their squared norms ``sq_a``, ``sq_b``: one
    matrix product, then in place in its buffer (no (n, m, d) difference array)."""
    K = A @ B.T
    K *= -2.0
    K += sq_a[:, None]
    K += sq_b
    np.maximum(K, 0.0, out=K)
    K *= -0.5
    np.exp(K, out=K)
    return K


def rbf_weighted_gradient(W: Array, X: Array, Y: Array, inv_l2: Array) -> tuple[Array, Array]:
    """(W 1, Σ_j W_nj ∂k(x_n, y_j)/∂x_n) for an RBF block with W = K∘V, X and Y the rows' and the
    points' coordinates of the differentiated dims, ``inv_l2`` = 1/ℓ² of those dims.

    ∂k(x, y)/∂x_d = −k(x, y)(x_d − y_d)/ℓ_d², so the sum is −[(W 1)·x_d − W Y_d]/ℓ_d²: two matrix
    products, no (n, m, d) tensor.
    """
    w = W.sum(1)
    return w, -(w[:, None] * X - W @ Y) * inv_l2


def _log_hyperparameters(lengthscales: Array, signal_variance: float) -> tuple[Array, float]:
    """(log ℓ, log σ_f²) of positive lengthscales and signal variance; a clear error otherwise."""
    ls = np.asarray(lengthscales, dtype=np.float64)
    if np.any(ls <= 0) or signal_variance <= 0:
        raise ValueError(f"lengthscales and signal variance must be > 0, got {ls}, {signal_variance}")
    return np.log(ls), float(np.log(signal_variance))


@dataclass
class _LogHyperparameters:
    """The hyperparameters every field kernel has, in log space: one lengthscale per input dim
    and σ_f² = k(z, z)."""

    log_lengthscales: Array
    log_signal_variance: float = 0.0

    def __post_init__(self) -> None:
        self.log_lengthscales = np.array(self.log_lengthscales, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(self.log_lengthscales)) or not np.isfinite(self.log_signal_variance):
            raise ValueError(
                f"kernel hyperparameters must be finite, got log ℓ={self.log_lengthscales}, "
                f"log σ_f²={self.log_signal_variance}"
            )

    @property
    def dim(self) -> int:
        """Input dimension d."""
        return int(self.log_lengthscales.shape[0])

    @property
    def lengthscales(self) -> Array:
        """ℓ, shape (d,)."""
        return np.exp(self.log_lengthscales)

    @property
    def signal_variance(self) -> float:
        """σ_f² = k(z, z)."""
        return float(np.exp(self.log_signal_variance))

    def diag(self, X: Array) -> Array:
        """k(x, x) = σ_f² for every row of X."""
        return np.full(_as_2d(X).shape[0], self.signal_variance)


@dataclass
class ARDRBFKernel(_LogHyperparameters):
    """Squared-exponential kernel with one lengthscale per input dimension.

    Attributes:
        log_lengthscales: log ℓ_d, shape (d,).
        log_signal_variance: log σ_f².
    """

    @classmethod
    def from_lengthscales(cls, lengthscales: Array, signal_variance: float = 1.0) -> ARDRBFKernel:
        """Build from positive lengthscales ℓ and σ_f² (not logs)."""
        return cls(*_log_hyperparameters(lengthscales, signal_variance))

    @property
    def theta(self) -> Array:
        """All hyperparameters in log space: [log ℓ_1..log ℓ_d, log σ_f²]."""
        return np.concatenate([self.log_lengthscales, [self.log_signal_variance]])

    def with_theta(self, theta: Array) -> ARDRBFKernel:
        """A copy with hyperparameters ``theta`` (log space, layout of :attr:`theta`)."""
        theta = np.asarray(theta, dtype=np.float64)
        return ARDRBFKernel(theta[:-1].copy(), float(theta[-1]))

    def sq_dist(self, X: Array, Y: Array) -> Array:
        """Scaled squared distances Σ_d (x_d − y_d)²/ℓ_d², shape (n, m), via matrix products."""
        X, Y = _as_2d(X), _as_2d(Y)
        if X.shape[1] != self.dim or Y.shape[1] != self.dim:
            raise ValueError(f"points must have dim {self.dim}, got shapes {X.shape} and {Y.shape}")
        inv = np.exp(-self.log_lengthscales)
        return sq_dist_rows(X * inv, Y * inv)

    def __call__(self, X: Array, Y: Array | None = None) -> Array:
        """Gram block k(X, Y), shape (n, m)."""
        Y = X if Y is None else Y
        return self.signal_variance * np.exp(-0.5 * self.sq_dist(X, Y))

    def weighted_input_gradient(self, X: Array, Y: Array, weights: Array, dims: slice) -> Array:
        """Σ_j w_j ∂k(x, y_j)/∂x[dims] for every row x of X, shape (n, len(dims)).

        (:func:`rbf_weighted_gradient` on K ∘ w.)
        """
        X = _as_2d(X)
        Y = _as_2d(Y)
        Kw = self(X, Y) * np.asarray(weights)[None, :]
        return rbf_weighted_gradient(Kw, X[:, dims], Y[:, dims], np.exp(-2.0 * self.log_lengthscales[dims]))[1]

    def gradient_theta(self, X: Array) -> tuple[Array, Array]:
        """K = k(X, X) and ∂K/∂θ for θ in log space, shape (n, n, d+1).

        ∂K/∂log ℓ_d = K ∘ (x_d − x'_d)²/ℓ_d²;  ∂K/∂log σ_f² = K.
        Used only by the ARD fit on a bounded subset (n ≤ a few hundred).
        """
        X = _as_2d(X)
        K = self(X)
        scaled = X * np.exp(-self.log_lengthscales)
        diff2 = (scaled[:, None, :] - scaled[None, :, :]) ** 2
        grads = np.concatenate([K[:, :, None] * diff2, K[:, :, None]], axis=2)
        return K, grads


@dataclass
class _StateActionHyperparameters(_LogHyperparameters):
    """The hyperparameters of a kernel that treats the state block (the first ``state_dim`` dims
    of z) and the action block differently; it needs at least one action dim."""

    state_dim: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 <= self.state_dim < self.log_lengthscales.shape[0]:
            raise ValueError(f"state_dim={self.state_dim} must be in [0, {self.log_lengthscales.shape[0]}) "
                             f"(the kernel needs at least one action dim)")


@dataclass
class AdditiveActionKernel(_StateActionHyperparameters):
    """An RBF kernel in the state, additive over the action coordinates (issue 12):

        k(z, z') = σ_f² k_s(s, s') · (1/d_a) Σ_j exp(−½ (θ_j − θ'_j)²/ℓ_j²),
        k_s(s, s') = exp(−½ Σ_{d < state_dim} (s_d − s'_d)²/ℓ_d²)

    — the first-order additive kernel of Kandasamy et al. (ICML 2015, additive GP-UCB) on the
    action block, times the state RBF. A function in its RKHS is, at each state, a sum of
    one-dimensional functions of the action coordinates, so a particle informs every action
    that shares one coordinate with it: two random actions in [−1, 1]^d_a keep a kernel value
    of order 1/2 at any d_a, where the product RBF's decays as e^(−c·d_a). k(z, z) = σ_f², as
    for :class:`ARDRBFKernel`, so associations a = k/σ_f² stay in (0, 1].

    Attributes:
        log_lengthscales: log ℓ_d of every input dim, shape (state_dim + d_a,).
        log_signal_variance: log σ_f².
        state_dim: how many leading dims of z are the state.
    """

    @classmethod
    def from_lengthscales(cls, lengthscales: Array, signal_variance: float, state_dim: int) -> AdditiveActionKernel:
        """Build from positive lengthscales ℓ and σ_f² (not logs)."""
        return cls(*_log_hyperparameters(lengthscales, signal_variance), int(state_dim))

    def factors(self, X: Array, Y: Array) -> tuple[Array, list[Array]]:
        """(k_s(X, Y), [E_j(X, Y) for each action dim j]) with E_j = exp(−½ (x_j − y_j)²/ℓ_j²),
        each of shape (n, m); one (n, m) pass per action dim, no (n, m, d_a) tensor."""
        X, Y = _as_2d(X), _as_2d(Y)
        if X.shape[1] != self.dim or Y.shape[1] != self.dim:
            raise ValueError(f"points must have dim {self.dim}, got shapes {X.shape} and {Y.shape}")
        sd = self.state_dim
        inv = np.exp(-self.log_lengthscales)
        if sd:
            k_s = np.exp(-0.5 * sq_dist_rows(X[:, :sd] * inv[:sd], Y[:, :sd] * inv[:sd]))
        else:
            k_s = np.ones((X.shape[0], Y.shape[0]))
        E = [np.exp(-0.5 * ((X[:, j, None] - Y[None, :, j]) * inv[j]) ** 2) for j in range(sd, self.dim)]
        return k_s, E

    def __call__(self, X: Array, Y: Array | None = None) -> Array:
        """Gram block k(X, Y), shape (n, m)."""
        Y = X if Y is None else Y
        k_s, E = self.factors(X, Y)
        return (self.signal_variance / len(E)) * k_s * sum(E)


@dataclass
class StateBaselineKernel(_StateActionHyperparameters):
    """The product RBF plus a state-only term (issue 22):

        k(z, z') = σ_f² k_s(s, s') (c + k_a(θ, θ')) / (1 + c),

    k_s and k_a the RBFs of the state and the action block. It is the covariance of
    Q(s, θ) = V(s) + A(s, θ) with independent V ~ GP(0, σ_f² c/(1+c) k_s) and
    A ~ GP(0, σ_f²/(1+c) k_s k_a): a state's value level is carried by the state term, which is
    flat in θ, so ∇_θQ⁺ comes from the advantage part alone. Under the plain product kernel
    (c = 0) the level too must be built from bumps around the stored actions, and ∇_θQ⁺ then
    points to where particles are dense (the diagnosis of issue 22). k(z, z) = σ_f², so
    associations a = k/σ_f² stay in (0, 1].

    Attributes:
        log_lengthscales: log ℓ_d of every input dim, shape (state_dim + d_a,).
        log_signal_variance: log σ_f².
        state_dim: how many leading dims of z are the state.
        baseline: c ≥ 0, the weight of the state-only term.
    """

    baseline: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.baseline) and self.baseline >= 0):
            raise ValueError(f"baseline weight must be finite and >= 0, got {self.baseline}")

    @classmethod
    def from_lengthscales(cls, lengthscales: Array, signal_variance: float, state_dim: int,
                          baseline: float) -> StateBaselineKernel:
        """Build from positive lengthscales ℓ and σ_f² (not logs)."""
        return cls(*_log_hyperparameters(lengthscales, signal_variance), int(state_dim), float(baseline))

    def factors(self, X: Array, Y: Array) -> tuple[Array, Array]:
        """(k_s(X, Y), k_a(X, Y)), each of shape (n, m)."""
        X, Y = _as_2d(X), _as_2d(Y)
        if X.shape[1] != self.dim or Y.shape[1] != self.dim:
            raise ValueError(f"points must have dim {self.dim}, got shapes {X.shape} and {Y.shape}")
        sd = self.state_dim
        inv = np.exp(-self.log_lengthscales)
        Xs, Ys = X * inv, Y * inv
        k_s = np.exp(-0.5 * sq_dist_rows(Xs[:, :sd], Ys[:, :sd]))
        k_a = np.exp(-0.5 * sq_dist_rows(Xs[:, sd:], Ys[:, sd:]))
        return k_s, k_a

    def __call__(self, X: Array, Y: Array | None = None) -> Array:
        """Gram block k(X, Y), shape (n, m)."""
        Y = X if Y is None else Y
        k_s, k_a = self.factors(X, Y)
        return (self.signal_variance / (1.0 + self.baseline)) * k_s * (self.baseline + k_a)

    @property
    def theta(self) -> Array:
        """The fitted hyperparameters in log space: [log ℓ_1..log ℓ_d, log σ_f²] (c is held)."""
        return np.concatenate([self.log_lengthscales, [self.log_signal_variance]])

    def with_theta(self, theta: Array) -> StateBaselineKernel:
        """A copy with hyperparameters ``theta`` (log space, layout of :attr:`theta`)."""
        theta = np.asarray(theta, dtype=np.float64)
        return StateBaselineKernel(theta[:-1].copy(), float(theta[-1]), self.state_dim, self.baseline)

    def gradient_theta(self, X: Array) -> tuple[Array, Array]:
        """K = k(X, X) and ∂K/∂θ in log space, shape (n, n, d+1), for the ARD fit.

        ∂K/∂log ℓ_d = K ∘ Δ_d² on a state dim (k_s multiplies both terms) and
        σ_f² k_s k_a/(1+c) ∘ Δ_d² on an action dim (only the product term depends on it), with
        Δ_d² = (x_d − x'_d)²/ℓ_d²; ∂K/∂log σ_f² = K.
        """
        X = _as_2d(X)
        k_s, k_a = self.factors(X, X)
        scale = self.signal_variance / (1.0 + self.baseline)
        K = scale * k_s * (self.baseline + k_a)
        scaled = X * np.exp(-self.log_lengthscales)
        diff2 = (scaled[:, None, :] - scaled[None, :, :]) ** 2
        sd = self.state_dim
        grads = np.empty(X.shape[:1] * 2 + (self.dim + 1,))
        grads[:, :, :sd] = K[:, :, None] * diff2[:, :, :sd]
        grads[:, :, sd:-1] = (scale * k_s * k_a)[:, :, None] * diff2[:, :, sd:]
        grads[:, :, -1] = K
        return K, grads
