"""ARD: kernel hyperparameters by maximising the GP log marginal likelihood (docs/design.md §3).

    log p(y | Z, θ) = −½ yᵀα − Σ_i log L_ii − (n/2) log 2π          (GPML Alg. 2.1, line 8)
    ∂/∂θ_j log p   = ½ tr((ααᵀ − (K+σ²I)⁻¹) ∂K/∂θ_j)                 (GPML eq. 5.9)

θ = [log ℓ_1..log ℓ_d, log σ_f²] (and log σ_n² when ``fit_noise``), optimised with
L-BFGS-B inside log-space bounds on a bounded subset of the memory (the caller picks
the subset; the fit is O(n³) in its size).

With a :class:`LengthscalePrior` the fit is MAP instead of type-II maximum likelihood: a
log-normal hyperprior log ℓ_d ~ N(log ℓ⁰_d, s²) adds −½ Σ_d ((log ℓ_d − log ℓ⁰_d)/s)² to the
objective (GPML §5.2 on hyperpriors), which keeps the lengthscales near a rule's values unless
the data say otherwise — the issue-12 remedy for ARD fits that ran to their bounds on TD targets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from grl_bench.field.kernel import ARDRBFKernel, Array


@dataclass(frozen=True)
class ARDBounds:
    """Bounds (not logs) for the ARD fit.

    Attributes:
        lengthscale: (min, max) of every ℓ_d.
        signal_variance: (min, max) of σ_f².
        noise_variance: (min, max) of σ_n² (used only with ``fit_noise``).
    """

    lengthscale: tuple[float, float] = (0.05, 20.0)
    signal_variance: tuple[float, float] = (1e-2, 1e3)
    noise_variance: tuple[float, float] = (1e-2, 10.0)


@dataclass(frozen=True)
class LengthscalePrior:
    """log ℓ_d ~ N(log ℓ⁰_d, width²) for every lengthscale (a log-normal hyperprior).

    Attributes:
        centre: ℓ⁰, shape (d,) (not logs).
        width: s > 0, in log units (0.5: a factor e^0.5 ≈ 1.6 is one standard deviation).
    """

    centre: Array
    width: float

    def __post_init__(self) -> None:
        if not self.width > 0:
            raise ValueError(f"prior width must be > 0, got {self.width}")
        if np.any(np.asarray(self.centre) <= 0):
            raise ValueError(f"prior centre must be positive lengthscales, got {self.centre}")

    def log_density(self, log_ls: Array) -> tuple[float, Array]:
        """(log prior up to a constant, its gradient) at the log lengthscales."""
        r = (log_ls - np.log(self.centre)) / self.width
        return float(-0.5 * r @ r), -r / self.width


def log_marginal_likelihood(
    kernel: ARDRBFKernel, noise_variance: float, Z: Array, y: Array, fit_noise: bool = False
) -> tuple[float, Array]:
    """(log p(y|Z), its gradient w.r.t. the log hyperparameters [kernel.theta, log σ_n²?])."""
    n = Z.shape[0]
    K, dK = kernel.gradient_theta(Z)
    K[np.diag_indices(n)] += noise_variance
    L = scipy.linalg.cholesky(K, lower=True, check_finite=False)
    alpha = scipy.linalg.cho_solve((L, True), y, check_finite=False)
    lml = -0.5 * y @ alpha - np.log(np.diag(L)).sum() - 0.5 * n * np.log(2 * np.pi)
    W = np.outer(alpha, alpha) - scipy.linalg.cho_solve((L, True), np.eye(n), check_finite=False)
    grad = 0.5 * np.einsum("ij,jik->k", W, dK)
    if fit_noise:
        grad = np.append(grad, 0.5 * noise_variance * np.trace(W))
    return float(lml), grad


def fit_ard(
    kernel: ARDRBFKernel,
    noise_variance: float,
    Z: Array,
    y: Array,
    bounds: ARDBounds = ARDBounds(),
    fit_noise: bool = False,
    max_iter: int = 50,
    prior: LengthscalePrior | None = None,
) -> tuple[ARDRBFKernel, float, float]:
    """Maximise the LML (plus the log hyperprior, with ``prior``) from the current hyperparameters;
    returns (kernel, σ_n², the maximised objective).

    Falls back to the starting point when the optimiser fails or does not improve.
    """
    Z = np.asarray(Z, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    d = kernel.dim
    lb = [np.log(bounds.lengthscale[0])] * d + [np.log(bounds.signal_variance[0])]
    ub = [np.log(bounds.lengthscale[1])] * d + [np.log(bounds.signal_variance[1])]
    x0 = kernel.theta
    if fit_noise:
        lb.append(np.log(bounds.noise_variance[0]))
        ub.append(np.log(bounds.noise_variance[1]))
        x0 = np.append(x0, np.log(noise_variance))
    x0 = np.clip(x0, lb, ub)
    if prior is not None and np.shape(prior.centre) != (d,):
        raise ValueError(f"prior centre has shape {np.shape(prior.centre)}, the kernel has {d} lengthscales")

    def split(x: Array) -> tuple[ARDRBFKernel, float]:
        if fit_noise:
            return kernel.with_theta(x[:-1]), float(np.exp(x[-1]))
        return kernel.with_theta(x), noise_variance

    def neg(x: Array) -> tuple[float, Array]:
        k, nv = split(x)
        try:
            lml, g = log_marginal_likelihood(k, nv, Z, y, fit_noise)
        except np.linalg.LinAlgError:
            return 1e25, np.zeros_like(x)
        if prior is not None:
            lp, gp = prior.log_density(x[:d])
            lml += lp
            g = g.copy()
            g[:d] += gp
        return -lml, -g

    start, _ = neg(x0)
    res = scipy.optimize.minimize(
        neg, x0, jac=True, method="L-BFGS-B", bounds=list(zip(lb, ub, strict=True)),
        options={"maxiter": max_iter},
    )
    if not np.all(np.isfinite(res.x)) or res.fun > start:
        k, nv = split(x0)
        return k, nv, -start
    k, nv = split(res.x)
    return k, nv, -float(res.fun)
