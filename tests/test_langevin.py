"""Property tests of the batched Langevin / MALA action sampler (grl_bench/field/langevin.py).

The law test uses a ReinforcementField with three fixed particles, state_dim = 1 (a fixed
state s) and d_a = 1, so the Boltzmann law π(θ|s) ∝ exp(Q⁺(s, θ)/λ) on [−1, 1] is known
up to a constant and is integrated numerically on a fine grid. Samples are compared with
it by the Kolmogorov–Smirnov distance sup_θ |F̂(θ) − F(θ)|.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

import grl_bench.field.langevin as langevin
from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.langevin import LangevinSampler, reflect

STATE = 0.3
LAM = 0.25
N_CHAINS = 2000
GRID = np.linspace(-1.0, 1.0, 4001)
KS_OK = 0.04  # the correct samplers score 0.005-0.025 over seeds; every wrong variant below > 0.065


def _field() -> ReinforcementField:
    kernel = ARDRBFKernel.from_lengthscales([1.0, 0.35], 1.0)
    f = ReinforcementField(kernel, state_dim=1, capacity=4, noise_variance=0.1)
    for theta, q in [(-0.55, 1.0), (0.1, 0.2), (0.6, 0.8)]:  # two bumps and a dip
        f.insert([STATE, theta], q)
    return f


FIELD = _field()


def value_and_grad(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Z = np.column_stack([np.full(theta.shape[0], STATE), theta])
    return FIELD.value_and_action_gradient(Z)


def wrong_sign_gradient(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q, g = value_and_grad(theta)
    return q, -g


def _target_cdf() -> np.ndarray:
    q = value_and_grad(GRID[:, None])[0]
    dens = np.exp((q - q.max()) / LAM)
    cdf = cumulative_trapezoid(dens, GRID, initial=0.0)
    return cdf / cdf[-1]


CDF = _target_cdf()


def ks_distance(samples: np.ndarray) -> float:
    x = np.sort(samples.ravel())
    F = np.interp(x, GRID, CDF)
    n = x.size
    return float(max(np.max(np.arange(1, n + 1) / n - F), np.max(F - np.arange(n) / n)))


def test_target_is_bimodal_and_ks_is_sensitive() -> None:
    dens = np.gradient(CDF, GRID)
    left, right = dens[GRID < 0].argmax(), dens[GRID > 0].argmax() + (GRID <= 0).sum()
    assert GRID[left] < -0.3 and GRID[right] > 0.3
    assert dens[(GRID > -0.1) & (GRID < 0.3)].min() < 0.5 * min(dens[left], dens[right])
    # exact quantiles score ~0, uniform samples do not
    assert ks_distance(np.interp((np.arange(N_CHAINS) + 0.5) / N_CHAINS, CDF, GRID)) < 1e-3
    assert ks_distance(np.linspace(-1, 1, N_CHAINS)) > 0.1


# ------------------------------------------------------------ reflect
def test_reflect_maps_every_real_into_the_box_and_is_identity_inside() -> None:
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-50, 50, 10000), [-1.0, 1.0, 3.0, -3.0, 5.0, 1e-17, -1e-17]])
    for low, high in [(-1.0, 1.0), (0.0, 0.5), (-3.0, 2.0)]:
        y = reflect(x, low, high)
        assert np.all((y >= low) & (y <= high))
        inside = rng.uniform(low, high, 1000)
        np.testing.assert_array_equal(reflect(inside, low, high), inside)  # exactly
        w = high - low
        # a mirror: just outside a bound maps to just inside it, and period 2w
        d = rng.uniform(0, w, 1000)
        np.testing.assert_allclose(reflect(low - d, low, high), low + d, atol=1e-12)
        np.testing.assert_allclose(reflect(high + d, low, high), high - d, atol=1e-12)
        np.testing.assert_allclose(reflect(x + 2 * w, low, high), y, atol=1e-9)
    # random bounds, at the bounds themselves and their mirror images: low + (high − low)
    # is not always high in floating point, and the fold used to land an ulp outside
    for _ in range(300):
        low, high = np.sort(rng.uniform(-3, 3, 2))
        w = high - low
        x = np.concatenate([rng.uniform(-20, 20, 100), [low, high], low + 2 * w * np.arange(-5, 6) + w])
        y = reflect(x, low, high)
        assert np.all((y >= low) & (y <= high))
        assert reflect(np.array(high), low, high) == high and reflect(np.array(low), low, high) == low
        grid = np.linspace(low, high, 101)
        np.testing.assert_array_equal(reflect(grid, low, high), grid)
    # per-dimension bounds broadcast
    lo, hi = np.array([-1.0, 0.0]), np.array([1.0, 0.25])
    y = reflect(rng.uniform(-9, 9, (500, 2)), lo, hi)
    assert np.all((y >= lo) & (y <= hi))


@pytest.mark.parametrize("metropolis", [False, True])
def test_chains_stay_in_the_box(metropolis: bool) -> None:
    rng = np.random.default_rng(1)
    sampler = LangevinSampler(step_size=0.3, temperature=0.5, n_steps=50, metropolis=metropolis, low=-0.5, high=0.7)

    def steep(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pushes hard out of the box
        return 3.0 * theta.sum(1), np.full_like(theta, 3.0)

    chain = sampler.sample(steep, rng.uniform(-4, 4, (300, 3)), rng)  # starts outside too
    assert chain.points.shape == (51, 300, 3) and chain.values.shape == (51, 300)
    assert np.all((chain.points >= -0.5) & (chain.points <= 0.7))
    np.testing.assert_array_equal(chain.final, chain.points[-1])
    np.testing.assert_allclose(chain.values, 3.0 * chain.points.sum(-1))


# ------------------------------------------------------------ the stationary law
def _mala_ks(
    sampler: LangevinSampler, vg: langevin.ValueAndGrad = value_and_grad, seed: int = 0
) -> tuple[float, float]:
    """KS distance of thinned MALA samples (from uniform starts, after burn-in) and acceptance."""
    rng = np.random.default_rng(seed)
    chain = sampler.sample(vg, rng.uniform(-1, 1, (N_CHAINS, 1)), rng)
    return ks_distance(chain.points[100::20, :, 0]), chain.acceptance


def test_mala_samples_the_boltzmann_law_of_the_field(monkeypatch: pytest.MonkeyPatch) -> None:
    good = LangevinSampler(step_size=0.2, temperature=LAM, n_steps=200, metropolis=True)
    ks, acc = _mala_ks(good)
    assert ks < KS_OK
    assert 0.5 < acc < 1.0
    # A gradient of the wrong sign only spoils the proposal: MALA still targets π (and passes),
    ks_neg, acc_neg = _mala_ks(good, wrong_sign_gradient)
    assert ks_neg < KS_OK and acc_neg < acc
    # but the same check fails a deliberately wrong sampler:
    # (1) noise scale √(ελ) instead of √(2ελ), i.e. the law at temperature λ/2 (KS ≈ 0.12);
    half_noise = LangevinSampler(step_size=0.2, temperature=LAM / 2, n_steps=200, metropolis=True)
    assert _mala_ks(half_noise)[0] > 0.08
    # (2) a Hastings correction of the wrong sign, log q(θ'|θ) − log q(θ|θ') (KS ≈ 0.075).
    right = langevin._log_reflected_normal
    monkeypatch.setattr(langevin, "_log_reflected_normal", lambda *a: -right(*a))
    assert _mala_ks(good)[0] > 0.06


def _ula_ks(sampler: LangevinSampler, vg: langevin.ValueAndGrad = value_and_grad, seed: int = 0) -> float:
    """Start the chains at the exact quantiles of π: a correct small-step sampler stays close."""
    rng = np.random.default_rng(seed)
    theta0 = np.interp((np.arange(N_CHAINS) + 0.5) / N_CHAINS, CDF, GRID)[:, None]
    chain = sampler.sample(vg, theta0, rng)
    assert chain.acceptance == 1.0
    k = sampler.n_steps
    return ks_distance(chain.points[k // 2 :: k // 10, :, 0])


def test_unadjusted_sampler_is_close_for_a_small_step() -> None:
    good = LangevinSampler(step_size=0.01, temperature=LAM, n_steps=400)
    assert _ula_ks(good) < KS_OK
    # the same check fails the wrong noise scale √(ελ) (KS ≈ 0.08) and the wrong
    # gradient sign (the chains pile up in the valley and at the box edges, KS ≈ 0.4)
    assert _ula_ks(LangevinSampler(step_size=0.01, temperature=LAM / 2, n_steps=400)) > 0.06
    assert _ula_ks(good, wrong_sign_gradient) > 0.3
    # and the large step has visible O(ε) bias that MALA removes
    big = LangevinSampler(step_size=0.2, temperature=LAM, n_steps=200)
    assert _ula_ks(big) > 0.1


def test_proposal_density_is_a_normalised_reflected_gaussian() -> None:
    # ∫ q(θ'|θ) dθ' over the box = 1 for a mean near a bound (its mirror images matter)
    x = np.linspace(-1, 1, 20001)[:, None, None]
    for mean, std in [(0.95, 0.1), (-0.98, 0.2), (0.0, 0.3)]:
        dens = np.exp(langevin._log_reflected_normal(x, np.array([[mean]]), std, -1.0, 1.0))[:, 0]
        assert np.trapezoid(dens, x[:, 0, 0]) == pytest.approx(1.0, abs=1e-4)
        # and it is the law of reflect(N(mean, std²))
        rng = np.random.default_rng(2)
        y = reflect(mean + std * rng.standard_normal(200000), -1.0, 1.0)
        h, edges = np.histogram(y, bins=40, range=(-1, 1), density=True)
        c = 0.5 * (edges[1:] + edges[:-1])
        ref = np.exp(langevin._log_reflected_normal(c[:, None, None], np.array([[mean]]), std, -1.0, 1.0))[:, 0]
        np.testing.assert_allclose(h, ref, atol=0.05 * ref.max() + 0.02)


# ------------------------------------------------------------ bookkeeping
def test_acceptance_rate_in_unit_interval() -> None:
    rng = np.random.default_rng(3)
    for step in (0.01, 0.3, 3.0):
        chain = LangevinSampler(step_size=step, temperature=LAM, n_steps=20, metropolis=True).sample(
            value_and_grad, rng.uniform(-1, 1, (200, 1)), rng)
        assert 0.0 < chain.acceptance <= 1.0
        # rejected moves repeat the previous point; the rate is the fraction that moved
        moved = np.any(chain.points[1:] != chain.points[:-1], axis=-1).mean()
        assert moved == pytest.approx(chain.acceptance)
    assert LangevinSampler(n_steps=0).sample(value_and_grad, np.zeros((4, 1)), rng).acceptance == 1.0


@pytest.mark.parametrize("metropolis", [False, True])
def test_same_seed_gives_identical_chain(metropolis: bool) -> None:
    sampler = LangevinSampler(step_size=0.05, temperature=LAM, n_steps=30, metropolis=metropolis)
    theta0 = np.linspace(-0.9, 0.9, 64)[:, None]
    a = sampler.sample(value_and_grad, theta0, np.random.default_rng(42))
    b = sampler.sample(value_and_grad, theta0, np.random.default_rng(42))
    c = sampler.sample(value_and_grad, theta0, np.random.default_rng(43))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.acceptance == b.acceptance
    assert not np.array_equal(a.points, c.points)
    np.testing.assert_array_equal(a.points[0], theta0)
    np.testing.assert_allclose(a.values, value_and_grad(a.points.reshape(-1, 1))[0].reshape(31, 64), rtol=1e-12)


def test_bad_parameters_raise() -> None:
    with pytest.raises(ValueError, match="-0.1"):
        LangevinSampler(step_size=-0.1)
    with pytest.raises(ValueError, match="temperature"):
        LangevinSampler(temperature=0.0)
    with pytest.raises(ValueError, match="n_steps"):
        LangevinSampler(n_steps=-1)
    with pytest.raises(ValueError, match="low < high"):
        LangevinSampler(low=1.0, high=1.0)


def test_proposal_density_equals_the_sum_over_stacked_images() -> None:
    """The broadcast images are the same numbers as the five images stacked one by one."""
    rng = np.random.default_rng(4)
    x, mean = rng.uniform(-1, 1, (8, 6)), rng.uniform(-1.2, 1.2, (8, 6))
    low, high, std = -1.0, 1.0, 0.1
    w = high - low
    images = np.stack([x, 2 * low - x, 2 * high - x, x + 2 * w, x - 2 * w])
    dens = np.exp(-0.5 * ((images - mean[None]) / std) ** 2).sum(0)
    expected = (np.log(np.maximum(dens, 1e-300)) - np.log(std * np.sqrt(2 * np.pi))).sum(-1)
    np.testing.assert_array_equal(langevin._log_reflected_normal(x, mean, std, low, high), expected)
