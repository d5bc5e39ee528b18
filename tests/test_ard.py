"""Property tests of the ARD fit by GP log marginal likelihood (grl_bench/field/ard.py)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
import scipy.stats

from grl_bench.field.ard import ARDBounds, fit_ard, log_marginal_likelihood
from grl_bench.field.kernel import ARDRBFKernel


def _data(seed: int, n: int = 15, d: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, d)), rng.normal(size=n)


def _gp_sample(seed: int, n: int = 80) -> tuple[np.ndarray, np.ndarray]:
    """A draw of a GP with ℓ = (0.4, 50): dim 0 relevant, dim 1 irrelevant; noise 0.01."""
    rng = np.random.default_rng(seed)
    Z = rng.uniform(-1, 1, (n, 2))
    true = ARDRBFKernel.from_lengthscales([0.4, 50.0], 1.0)
    y = np.linalg.cholesky(true(Z) + 1e-2 * np.eye(n)) @ rng.standard_normal(n)
    return Z, y


@pytest.mark.parametrize("seed", [0, 1])
def test_lml_equals_multivariate_normal_logpdf(seed: int) -> None:
    Z, y = _data(seed)
    kernel = ARDRBFKernel.from_lengthscales([0.4, 0.9, 1.7], 1.8)
    for noise in (0.05, 0.7):
        lml, grad = log_marginal_likelihood(kernel, noise, Z, y)
        cov = kernel(Z) + noise * np.eye(len(Z))
        expected = scipy.stats.multivariate_normal(mean=np.zeros(len(Z)), cov=cov).logpdf(y)
        assert lml == pytest.approx(expected, rel=1e-10, abs=1e-10)
        assert grad.shape == (kernel.dim + 1,)
        lml_n, grad_n = log_marginal_likelihood(kernel, noise, Z, y, fit_noise=True)
        assert lml_n == lml
        assert grad_n.shape == (kernel.dim + 2,)
        np.testing.assert_array_equal(grad_n[:-1], grad)


@pytest.mark.parametrize("fit_noise", [False, True])
def test_lml_gradient_matches_finite_differences(fit_noise: bool) -> None:
    Z, y = _data(3)
    kernel = ARDRBFKernel.from_lengthscales([0.5, 1.2, 0.8], 0.9)
    noise = 0.2
    _, grad = log_marginal_likelihood(kernel, noise, Z, y, fit_noise)
    x0 = np.append(kernel.theta, np.log(noise)) if fit_noise else kernel.theta

    def f(x: np.ndarray) -> float:
        nv = float(np.exp(x[-1])) if fit_noise else noise
        k = kernel.with_theta(x[:-1] if fit_noise else x)
        return log_marginal_likelihood(k, nv, Z, y)[0]

    h = 1e-5
    fd = np.array([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(len(x0))])
    assert np.max(np.abs(fd)) > 0.1  # a non-trivial point
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("fit_noise", [False, True])
def test_fit_ard_finds_relevant_and_irrelevant_dims(fit_noise: bool) -> None:
    Z, y = _gp_sample(0)
    k0 = ARDRBFKernel.from_lengthscales([0.8, 0.8], 1.0)
    start, _ = log_marginal_likelihood(k0, 0.05, Z, y)
    k, nv, lml = fit_ard(k0, 0.05, Z, y, fit_noise=fit_noise)
    ls = k.lengthscales
    assert 0.2 < ls[0] < 0.7, ls  # short: the function varies along dim 0
    assert ls[1] > 5.0, ls  # long: dim 1 is irrelevant
    assert lml > start + 10
    assert lml == pytest.approx(log_marginal_likelihood(k, nv, Z, y)[0], rel=1e-10)
    if fit_noise:
        assert 0.01 <= nv < 0.03  # the true noise is 0.01 (the lower bound)
    else:
        assert nv == 0.05
    assert k0.lengthscales[0] == 0.8  # the input kernel is not mutated


@pytest.mark.parametrize("seed", range(4))
def test_fit_ard_never_lowers_the_lml(seed: int) -> None:
    rng = np.random.default_rng(seed)
    Z, y = _data(seed, n=20, d=2)
    k0 = ARDRBFKernel(rng.uniform(-2, 1.5, 2), float(rng.uniform(-1, 1)))
    noise = float(rng.uniform(0.05, 1.0))
    start, _ = log_marginal_likelihood(k0, noise, Z, y)
    for fit_noise in (False, True):
        k, nv, lml = fit_ard(k0, noise, Z, y, fit_noise=fit_noise, max_iter=5)
        assert lml >= start - 1e-12
        assert lml == pytest.approx(log_marginal_likelihood(k, nv, Z, y)[0], rel=1e-10)
        # refitting from the result cannot go down either
        _, _, lml2 = fit_ard(k, nv, Z, y, fit_noise=fit_noise, max_iter=5)
        assert lml2 >= lml - 1e-12


def test_fit_ard_respects_bounds() -> None:
    Z, y = _gp_sample(1, n=40)
    bounds = ARDBounds(lengthscale=(1.0, 2.0), signal_variance=(0.5, 0.6), noise_variance=(0.2, 0.3))
    # start outside every bound: the fit starts from the clipped point
    k0 = ARDRBFKernel.from_lengthscales([0.1, 30.0], 5.0)
    for fit_noise in (False, True):
        k, nv, lml = fit_ard(k0, 0.05, Z, y, bounds=bounds, fit_noise=fit_noise)
        assert np.all(k.lengthscales >= 1.0 * (1 - 1e-9)) and np.all(k.lengthscales <= 2.0 * (1 + 1e-9))
        assert 0.5 * (1 - 1e-9) <= k.signal_variance <= 0.6 * (1 + 1e-9)
        if fit_noise:
            assert 0.2 * (1 - 1e-9) <= nv <= 0.3 * (1 + 1e-9)
        else:
            assert nv == 0.05
        clipped = ARDRBFKernel.from_lengthscales([1.0, 2.0], 0.6)
        start = log_marginal_likelihood(clipped, 0.2 if fit_noise else 0.05, Z, y)[0]
        assert lml >= start - 1e-9
        # the data want a short dim-0 lengthscale: the fit sits on the lower bound
        assert k.lengthscales[0] == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("bad_x", ["worse", "nan"])
def test_fit_ard_falls_back_to_the_clipped_start_when_the_optimiser_fails(
    bad_x: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    Z, y = _data(5, n=12, d=2)
    bounds = ARDBounds(lengthscale=(0.1, 5.0))
    k0 = ARDRBFKernel.from_lengthscales([0.01, 1.0], 1.0)  # ℓ_0 below its bound

    def broken(fun, x0, **kw):  # type: ignore[no-untyped-def]
        x = np.full_like(x0, np.nan) if bad_x == "nan" else x0 + 3.0
        return scipy.optimize.OptimizeResult(x=x, fun=fun(x0)[0] + 5.0, success=False)

    monkeypatch.setattr(scipy.optimize, "minimize", broken)
    for fit_noise in (False, True):
        k, nv, lml = fit_ard(k0, 0.3, Z, y, bounds=bounds, fit_noise=fit_noise)
        np.testing.assert_allclose(k.lengthscales, [0.1, 1.0])
        assert k.signal_variance == pytest.approx(1.0) and nv == pytest.approx(0.3)
        assert lml == pytest.approx(log_marginal_likelihood(k, nv, Z, y)[0], rel=1e-12)


def test_a_lengthscale_prior_pulls_the_fit_toward_its_centre_and_its_gradient_is_exact() -> None:
    from grl_bench.field.ard import LengthscalePrior

    Z, y = _gp_sample(0)
    k0 = ARDRBFKernel.from_lengthscales([0.8, 0.8], 1.0)
    free = fit_ard(k0, 0.05, Z, y)[0].lengthscales
    tight = fit_ard(k0, 0.05, Z, y, prior=LengthscalePrior(np.array([0.8, 0.8]), 1e-3))[0].lengthscales
    loose = fit_ard(k0, 0.05, Z, y, prior=LengthscalePrior(np.array([0.8, 0.8]), 0.5))[0].lengthscales
    assert free[1] > 5.0  # without a prior the irrelevant dim runs far
    np.testing.assert_allclose(tight, [0.8, 0.8], rtol=1e-2)  # a very narrow prior holds the centre
    assert 0.8 < loose[1] < free[1]  # a moderate one lets the data move it, not as far
    # the prior's gradient is the derivative of its log density
    prior = LengthscalePrior(np.array([0.5, 2.0]), 0.7)
    x = np.log([0.9, 1.1])
    fd = scipy.optimize.approx_fprime(x, lambda v: prior.log_density(v)[0], 1e-7)
    np.testing.assert_allclose(prior.log_density(x)[1], fd, rtol=1e-5)
    with pytest.raises(ValueError, match="width must be > 0, got 0"):
        LengthscalePrior(np.array([1.0]), 0.0)
    with pytest.raises(ValueError, match="shape"):
        fit_ard(k0, 0.05, Z, y, prior=LengthscalePrior(np.array([1.0, 1.0, 1.0]), 0.5))


def test_the_critic_fits_ard_under_its_rule_centred_prior() -> None:
    from grl_bench.parts.critic import FieldConfig, FieldCritic

    rng = np.random.default_rng(0)
    cfg = FieldConfig(lengthscale_rule="sqrt_dim", ard_prior_width=1e-3, replay_per_step=0)
    critic = FieldCritic(2, 2, cfg, rng)
    for _ in range(60):
        critic.field.insert(rng.uniform(-1, 1, 4), float(rng.normal()))
    critic.fit_hyperparameters()
    np.testing.assert_allclose(critic.field.kernel.lengthscales, critic.initial_lengthscales, rtol=1e-2)
    with pytest.raises(ValueError, match="ard_prior_width"):
        FieldConfig(ard_prior_width=-1.0)
