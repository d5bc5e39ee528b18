"""The field sets its own scale from the data (issue 22): grl_bench/field/scale.py and
FieldCritic.rescale in grl_bench/parts/critic.py."""

from __future__ import annotations

import numpy as np
import pytest

from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.scale import (
    EARLY_RESCALES,
    MIN_STD,
    RunningMoments,
    StateScale,
    block_lengthscales,
    data_lengthscales,
)
from grl_bench.parts.critic import FieldConfig, FieldCritic
from grl_bench.parts.langevin_policy import LangevinAgentConfig, LangevinPolicy


@pytest.mark.parametrize("splits", [[1] * 7, [3, 4], [7], [2, 1, 4]])
def test_running_moments_equal_numpy_for_any_batching(splits: list[int]) -> None:
    x = np.random.default_rng(0).normal(3.0, [0.5, 2.0, 7.0], size=(7, 3))
    m = RunningMoments(3)
    start = 0
    for k in splits:
        m.add(x[start: start + k] if k > 1 else x[start])
        start += k
    np.testing.assert_allclose(m.mean, x.mean(0), rtol=1e-12)
    np.testing.assert_allclose(m.var, x.var(0), rtol=1e-12)
    assert m.count == 7
    with pytest.raises(ValueError, match="dim 3"):
        m.add(np.zeros(2))


def test_data_lengthscales_are_scotts_bandwidth_of_the_floored_spread() -> None:
    ls = data_lengthscales(np.array([0.5, 0.0, 2.0, 1.0]), 0.8, n_points=1000, dim=6)
    np.testing.assert_allclose(ls, 0.8 * 1000 ** -0.1 * np.array([0.5, MIN_STD, 2.0, 1.0]), rtol=1e-12)
    # wider as the dimension grows, finer as the memory grows
    assert data_lengthscales(np.ones(1), 1.0, 1000, 24)[0] > data_lengthscales(np.ones(1), 1.0, 1000, 6)[0]
    assert data_lengthscales(np.ones(1), 1.0, 4000, 6)[0] < data_lengthscales(np.ones(1), 1.0, 1000, 6)[0]
    with pytest.raises(ValueError, match="base lengthscale"):
        data_lengthscales(np.ones(2), 0.0, 10, 2)


def test_block_lengthscales_are_c_sqrt_d_times_the_rms_spread() -> None:
    std = np.array([3.0, 4.0, 0.0, 0.0])
    np.testing.assert_allclose(block_lengthscales(std, 0.5), np.full(4, 0.5 * 2.0 * 2.5))


def test_state_scale_schedule_is_early_then_periodic() -> None:
    s = StateScale(2, every=1000)
    due = [n for n in range(1, 3001) if s.observe(np.zeros(2) + n)]
    assert due == [*EARLY_RESCALES, 1000, 2000, 3000]


def _critic(**options: object) -> FieldCritic:
    options = {"field_solver": "exact", **options}  # the dense GP solve is the oracle of these tests
    cfg = FieldConfig(replay_per_step=0, **options)  # type: ignore[arg-type]
    return FieldCritic(3, 2, cfg, np.random.default_rng(0))


def _feed(critic: FieldCritic, n: int, seed: int = 1) -> np.random.Generator:
    """n decisions of states with very different spreads per dim and values far from 0."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        phi = rng.normal(0.0, [0.1, 1.0, 5.0])
        phi2 = phi + rng.normal(0.0, 0.01, 3)
        critic.update(phi, rng.uniform(-1, 1, 2), float(rng.uniform(0.5, 1.0)), phi2, rng.uniform(-1, 1, 2),
                      False, False)
    return rng


def test_rescaled_field_equals_the_dense_gpr_solve_on_standardised_inputs() -> None:
    """After rescales, Q⁺ is the GPR mean m₀ + k(u, U)(K_u + σ_n² I)⁻¹(q − m₀) in standardised
    coordinates u (the state block divided by its RMS visited spread), the kernel there being
    c·√d_s on every state dim, with m₀ the mean particle value (the default 'data' rules)."""
    critic = _critic()
    rng = _feed(critic, 520)  # past the rescales at 100, 250 and 500
    f = critic.field
    assert critic.scale.rescales == 3 and f.size > 20
    critic.rescale()  # the scale of the 520 states seen, m₀ = mean particle value, one rebuild
    std = critic.scale.moments.std
    np.testing.assert_allclose(std, [0.1, 1.0, 5.0], rtol=0.15)
    rms = np.sqrt(np.mean(std**2))  # the block rule: one visited scale for the state block
    unit = np.concatenate([np.full(3, rms), np.ones(2)])
    ls_u = np.concatenate([np.full(3, 0.5 * np.sqrt(3)), np.full(2, 0.5 * np.sqrt(2))])
    np.testing.assert_allclose(f.kernel.lengthscales / unit, ls_u, rtol=1e-12)
    assert f.prior_mean == pytest.approx(float(f.memory.q.mean()), rel=1e-12)
    _feed(critic, 30, seed=2)  # incremental updates after the rebuild (no rescale is due at 550)
    U = f.memory.Z / unit
    k_u = ARDRBFKernel.from_lengthscales(ls_u, f.kernel.signal_variance)
    K = k_u(U) + f.noise_variance * np.eye(f.size)
    alpha = np.linalg.solve(K, f.memory.q - f.prior_mean)
    X = np.hstack([rng.normal(0.0, [0.1, 1.0, 5.0], (40, 3)), rng.uniform(-1, 1, (40, 2))])
    dense = f.prior_mean + k_u(X / unit, U) @ alpha
    np.testing.assert_allclose(f.value(X), dense, rtol=1e-8)


def test_per_dim_rule_is_scotts_bandwidth_of_each_spread() -> None:
    critic = _critic(lengthscale_rule="data_per_dim")
    _feed(critic, 500)
    std = critic.scale.moments.std
    n = critic.config.capacity  # the smoother of a full memory
    np.testing.assert_allclose(critic.field.kernel.lengthscales[:3], std * n ** (-1 / 9), rtol=1e-12)


def test_fixed_rules_never_rescale() -> None:
    critic = _critic(lengthscale_rule="fixed", prior_mean_rule="fixed")
    before = critic.field.kernel.lengthscales.copy()
    _feed(critic, 300)
    assert critic.scale.rescales == 0 and critic.field.prior_mean == 0.0
    np.testing.assert_array_equal(critic.field.kernel.lengthscales, before)


def _two_clusters(field: object, value_dense: float, value_single: float) -> None:
    """Twelve visits of θ ≈ −0.5 and one of θ = 0.5, at one state."""
    rng = np.random.default_rng(0)
    for t in rng.normal(-0.5, 0.05, 12):
        field.insert(np.array([0.0, t]), value_dense)  # type: ignore[attr-defined]
    field.insert(np.array([0.0, 0.5]), value_single)  # type: ignore[attr-defined]


def test_with_no_action_signal_only_a_zero_prior_mean_makes_an_action_gradient() -> None:
    """The cause of issue 22's 'gradient pulls the wrong way': every particle has the same value,
    so no action is better, yet with m₀ = 0 Q⁺ is large where particles are dense and ∇_θQ⁺ pulls
    toward the twelve visits; with m₀ = the mean value the field is flat. The state-baseline
    kernel carries the level in its state term and weakens the spurious pull at m₀ = 0."""
    from grl_bench.field import ReinforcementField, StateBaselineField, StateBaselineKernel

    mid = np.array([[0.0, -0.1]])
    product = ReinforcementField(ARDRBFKernel.from_lengthscales([1.0, 0.5], 4.0), 1, capacity=50)
    _two_clusters(product, 8.0, 8.0)
    g_product = product.action_gradient(mid)[0, 0]
    assert g_product < -1.0  # toward the dense cluster at θ ≈ −0.5
    baseline = StateBaselineField(StateBaselineKernel.from_lengthscales([1.0, 0.5], 4.0, 1, 3.0), capacity=50)
    _two_clusters(baseline, 8.0, 8.0)
    assert abs(baseline.action_gradient(mid)[0, 0]) < 0.6 * abs(g_product)
    product.prior_mean = float(product.memory.q.mean())
    product.refactor()
    assert abs(product.action_gradient(mid)[0, 0]) < 1e-9


def test_a_fit_on_a_known_gp_recovers_its_lengthscale_and_stays_in_bounds() -> None:
    """The standardised MAP fit (scale_fit_width) on particles whose values are a draw of a GP
    with known lengthscales recovers them within a factor 1.5, inside the fit's bounds."""
    rng = np.random.default_rng(3)
    n, spread = 300, np.array([4.0, 0.25])
    Z = np.hstack([rng.normal(0.0, spread, (n, 2)), rng.uniform(-1, 1, (n, 1))])
    true_ls = np.array([0.8 * 4.0, 1.5 * 0.25, 0.6])  # in raw units
    truth = ARDRBFKernel.from_lengthscales(true_ls, 1.0)
    q = 10.0 + 3.0 * (np.linalg.cholesky(truth(Z) + 1e-2 * np.eye(n)) @ rng.standard_normal(n))
    cfg = FieldConfig(capacity=n, noise_variance=0.09, ard_subset=n, scale_fit_width=1.0, replay_per_step=0)
    critic = FieldCritic(2, 1, cfg, np.random.default_rng(0))
    for z, y in zip(Z, q, strict=True):
        critic.field.insert(z, float(y))
    critic.scale.moments.add(Z[:, :2])
    critic.rescale()
    fitted = critic.field.kernel.lengthscales
    ratio = fitted / true_ls
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), f"fitted {fitted}, true {true_ls}"
    unit = np.concatenate([critic.scale.units(), [1.0]])
    assert np.all(fitted / unit >= cfg.ard_min_lengthscale)
    assert 1e-2 <= critic.field.kernel.signal_variance / q.var() <= cfg.ard_max_signal_variance


def test_checkpoint_round_trips_the_scale() -> None:
    a, b = _critic(), _critic()
    _feed(a, 260)
    b.load_state_dict(a.state_dict())
    assert b.scale.observed == 260 and b.scale.rescales == 2
    np.testing.assert_array_equal(b.scale.moments.m2, a.scale.moments.m2)
    np.testing.assert_array_equal(b.field.kernel.lengthscales, a.field.kernel.lengthscales)
    assert b.kernel_summary() == a.kernel_summary()


class _Slope:
    """A critic stub whose field is Q⁺(θ) = 10 θ_0: a strong pull toward θ_0 = +1."""

    def value_and_grad_fn(self, phi_s: np.ndarray, dtype: type = np.float64):  # noqa: ANN201
        return lambda th: (10.0 * th[:, 0], np.tile([10.0, 0.0], (th.shape[0], 1)))


@pytest.mark.parametrize(("scale", "sign"), [(1.0, 1), (0.0, 0), (-1.0, -1)])
def test_gradient_scale_scales_the_drift(scale: float, sign: int) -> None:
    cfg = LangevinAgentConfig.build(gradient_scale=scale, step_size=0.02, temperature=0.01, langevin_steps=10,
                               n_chains=256)
    policy = LangevinPolicy(_Slope(), cfg.langevin, 2, -1.0, 1.0)  # type: ignore[arg-type]
    _, chain = policy.sample(np.zeros(1), np.random.default_rng(0))
    drift = float((chain.final[:, 0] - chain.points[0, :, 0]).mean())
    if sign == 0:
        assert abs(drift) < 0.05
    else:
        assert sign * drift > 0.3


def _baseline_field(c: float = 0.8):  # noqa: ANN202
    from grl_bench.field import StateBaselineField, StateBaselineKernel

    rng = np.random.default_rng(0)
    kernel = StateBaselineKernel.from_lengthscales([0.7, 1.3, 0.4, 0.6], 2.0, 2, c)
    field = StateBaselineField(kernel, capacity=40, noise_variance=0.3)
    for _ in range(30):
        field.insert(rng.normal(size=4), float(rng.normal()))
    return field, kernel, rng.normal(size=(5, 4))


def test_state_baseline_field_is_the_dense_gpr_mean_and_its_gradients_are_exact() -> None:
    field, kernel, X = _baseline_field()
    K = kernel(field.memory.Z) + 0.3 * np.eye(field.size)
    np.testing.assert_allclose(field.value(X), kernel(X, field.memory.Z) @ np.linalg.solve(K, field.memory.q),
                               rtol=1e-10)
    _, g = field.value_and_action_gradient(X)
    _, gq, _, gs = field.value_gradient_and_std(X)
    np.testing.assert_allclose(gq, g, rtol=1e-12)
    h = 1e-6
    for d in range(2):
        e = np.zeros(4)
        e[2 + d] = h
        fd = (field.value(X + e) - field.value(X - e)) / (2 * h)
        np.testing.assert_allclose(g[:, d], fd, rtol=1e-6, atol=1e-8)
        fd_std = (np.sqrt(field.posterior_variance(X + e)) - np.sqrt(field.posterior_variance(X - e))) / (2 * h)
        np.testing.assert_allclose(gs[:, d], fd_std, rtol=1e-5, atol=1e-8)


def test_state_baseline_kernel_at_c0_is_the_product_kernel_and_its_lml_gradient_is_exact() -> None:
    from grl_bench.field import StateBaselineKernel
    from grl_bench.field.ard import log_marginal_likelihood

    field, kernel, X = _baseline_field()
    product = ARDRBFKernel(kernel.log_lengthscales, kernel.log_signal_variance)
    c0 = StateBaselineKernel(kernel.log_lengthscales, kernel.log_signal_variance, 2, 0.0)
    np.testing.assert_allclose(c0(X, field.memory.Z), product(X, field.memory.Z), rtol=1e-12)
    Z, y = field.memory.Z[:12], field.memory.q[:12]
    _, grad = log_marginal_likelihood(kernel, 0.3, Z, y)
    h = 1e-6
    for j, e in enumerate(np.eye(kernel.dim + 1)):
        up = log_marginal_likelihood(kernel.with_theta(kernel.theta + h * e), 0.3, Z, y)[0]
        down = log_marginal_likelihood(kernel.with_theta(kernel.theta - h * e), 0.3, Z, y)[0]
        assert grad[j] == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-7)


def test_train_gradient_off_drops_the_drift_in_training_only() -> None:
    cfg = LangevinAgentConfig.build(train_gradient=False, step_size=0.02, temperature=0.01, langevin_steps=10,
                               n_chains=256)
    policy = LangevinPolicy(_Slope(), cfg.langevin, 2, -1.0, 1.0)  # type: ignore[arg-type]
    _, train = policy.sample(np.zeros(1), np.random.default_rng(0))
    _, greedy = policy.sample(np.zeros(1), np.random.default_rng(0), greedy=True)
    assert abs(float((train.final[:, 0] - train.points[0, :, 0]).mean())) < 0.05
    assert float((greedy.final[:, 0] - greedy.points[0, :, 0]).mean()) > 0.3
