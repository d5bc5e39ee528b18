"""The additive-action kernel and its field (grl_bench/field/kernel.py AdditiveActionKernel,
grl_bench/field/additive_field.py AdditiveActionField; issue 12): the Gram is the formula, the field
equals the dense GPR solve, its gradients match finite differences, and it is additive."""

from __future__ import annotations

import numpy as np
import pytest

from grl_bench.field import AdditiveActionField, AdditiveActionKernel, ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.parts.critic import FieldConfig, FieldCritic

D_S, D_A = 2, 3
D = D_S + D_A
LS = np.array([0.8, 0.6, 0.5, 0.7, 0.4])


def kernel() -> AdditiveActionKernel:
    return AdditiveActionKernel.from_lengthscales(LS, 1.7, D_S)


def filled_field(n_ops: int = 60, capacity: int = 12, seed: int = 0) -> AdditiveActionField:
    """Inserts past the capacity (evictions), removals and value changes."""
    rng = np.random.default_rng(seed)
    f = AdditiveActionField(kernel(), capacity=capacity, noise_variance=0.3, prior_mean=0.2, eviction="lru")
    for _ in range(n_ops):
        r = rng.random()
        if f.size < 2 or r < 0.6:
            f.insert(rng.uniform(-1, 1, D), float(rng.normal()))
        elif r < 0.75:
            f.remove(int(rng.integers(f.size)))
        else:
            idx = rng.choice(f.size, size=2, replace=False)
            f.add_to_values(idx, rng.normal(size=2))
    return f


def test_gram_is_the_formula_and_positive_definite() -> None:
    rng = np.random.default_rng(1)
    X, Y = rng.uniform(-1, 1, (7, D)), rng.uniform(-1, 1, (5, D))
    k = kernel()
    expected = np.empty((7, 5))
    for i in range(7):
        for j in range(5):
            ks = np.exp(-0.5 * np.sum(((X[i, :D_S] - Y[j, :D_S]) / LS[:D_S]) ** 2))
            ka = np.mean(np.exp(-0.5 * ((X[i, D_S:] - Y[j, D_S:]) / LS[D_S:]) ** 2))
            expected[i, j] = 1.7 * ks * ka
    np.testing.assert_allclose(k(X, Y), expected, rtol=1e-12)
    np.testing.assert_allclose(np.diag(k(X)), k.diag(X), rtol=1e-12)
    assert np.linalg.eigvalsh(k(rng.uniform(-1, 1, (40, D)))).min() > -1e-10


def test_two_random_actions_stay_correlated_as_d_a_grows() -> None:
    """The reason for the kernel: the product RBF's k between random actions falls as e^(−c·d_a)."""
    rng = np.random.default_rng(2)
    for d_a in (2, 8, 16):
        ls = np.full(d_a + 1, 0.5)
        a, b = rng.uniform(-1, 1, (500, d_a + 1)), rng.uniform(-1, 1, (500, d_a + 1))
        a[:, 0] = b[:, 0] = 0.0  # same state
        add = np.diag(AdditiveActionKernel.from_lengthscales(ls, 1.0, 1)(a, b)).mean()
        prod = np.diag(ARDRBFKernel.from_lengthscales(ls, 1.0)(a, b)).mean()
        assert 0.3 < add < 0.6, (d_a, add)
        if d_a == 16:
            assert prod < 1e-3, prod


def test_field_equals_the_dense_gpr_solve() -> None:
    f = filled_field()
    assert f.size == f.memory.capacity  # evictions happened
    Z, q = f.memory.Z, f.memory.q
    A = f.kernel(Z) + f.noise_variance * np.eye(len(Z))
    np.testing.assert_allclose(f.precision, np.linalg.inv(A), rtol=1e-8, atol=1e-10)
    Zq = np.random.default_rng(3).uniform(-1, 1, (9, D))
    Kx = f.kernel(Zq, Z)
    np.testing.assert_allclose(f.value(Zq), 0.2 + Kx @ np.linalg.solve(A, q - 0.2), rtol=1e-8)
    np.testing.assert_allclose(f.posterior_variance(Zq),
                               1.7 - np.einsum("ij,jk,ik->i", Kx, np.linalg.inv(A), Kx), rtol=1e-8)


def test_action_gradients_of_value_and_std_match_finite_differences() -> None:
    f = filled_field()
    Zq = np.random.default_rng(4).uniform(-1, 1, (6, D))
    q, gq, std, gstd = f.value_gradient_and_std(Zq)
    v, g = f.value_and_action_gradient(Zq)
    np.testing.assert_allclose(q, v, rtol=1e-12)
    np.testing.assert_allclose(gq, g, rtol=1e-12, atol=1e-14)
    h = 1e-6
    fd_q, fd_s = np.empty((6, D_A)), np.empty((6, D_A))
    for c in range(D_A):
        e = np.zeros(D)
        e[D_S + c] = h
        fd_q[:, c] = (f.value(Zq + e) - f.value(Zq - e)) / (2 * h)
        fd_s[:, c] = (np.sqrt(f.posterior_variance(Zq + e)) - np.sqrt(f.posterior_variance(Zq - e))) / (2 * h)
    np.testing.assert_allclose(g, fd_q, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(gstd, fd_s, rtol=1e-5, atol=1e-8)
    assert np.abs(g).max() > 1e-3 and np.abs(gstd).max() > 1e-3  # not vacuous


def test_the_field_is_additive_in_the_action_and_the_product_field_is_not() -> None:
    """At a fixed state Q⁺ is a sum of one-dimensional functions: every mixed second difference
    in two action coordinates vanishes."""
    rng = np.random.default_rng(5)
    add = filled_field()
    prod = ReinforcementField(ARDRBFKernel.from_lengthscales(LS, 1.7), D_S, 12, 0.3, 0.2)
    for z, qv in zip(add.memory.Z, add.memory.q, strict=True):
        prod.insert(z, qv)
    z0 = rng.uniform(-0.5, 0.5, (20, D))
    e1, e2 = np.zeros(D), np.zeros(D)
    e1[D_S], e2[D_S + 2] = 0.4, 0.3

    def mixed(f: ReinforcementField) -> np.ndarray:
        return f.value(z0 + e1 + e2) - f.value(z0 + e1) - f.value(z0 + e2) + f.value(z0)

    assert np.abs(mixed(add)).max() < 1e-12
    assert np.abs(mixed(prod)).max() > 1e-3


def test_state_dict_round_trips_and_keeps_the_kernel_class() -> None:
    f = filled_field()
    g = AdditiveActionField(kernel(), capacity=12, noise_variance=0.3, prior_mean=0.2)
    g.load_state_dict(f.state_dict())
    assert isinstance(g.kernel, AdditiveActionKernel) and g.kernel.state_dim == D_S
    Zq = np.random.default_rng(6).uniform(-1, 1, (5, D))
    np.testing.assert_array_equal(g.value(Zq), f.value(Zq))


def test_critic_option_builds_the_additive_field_and_refuses_ard_and_bad_names() -> None:
    additive = FieldConfig(action_kernel="additive", field_solver="exact")
    critic = FieldCritic(D_S, D_A, additive, np.random.default_rng(0))
    assert isinstance(critic.field, AdditiveActionField)
    assert isinstance(FieldCritic(D_S, D_A, FieldConfig(), np.random.default_rng(0)).field.kernel, ARDRBFKernel)
    with pytest.raises(ValueError, match="ard_every=500.*additive"):
        FieldConfig(action_kernel="additive", field_solver="exact", ard_every=500)
    with pytest.raises(ValueError, match="action_kernel='sum'.*'product', 'baseline', 'additive'"):
        FieldConfig(action_kernel="sum")
    with pytest.raises(ValueError, match="state_dim=3"):
        AdditiveActionKernel(np.zeros(3), 0.0, 3)


def test_an_agent_runs_and_checkpoints_on_the_additive_field() -> None:
    from grl_bench.agents.continuous_rf_sarsa import ContinuousRFSarsa

    from grl_bench.envs import make_env

    env = make_env("grl_bench/PointMass-d2-v0")
    cfg = ContinuousRFSarsa.Config.build(action_kernel="additive", field_solver="exact", replay_per_step=2)
    agent = ContinuousRFSarsa(env, cfg, seed=0)
    obs, _ = env.reset(seed=0)
    a = agent.act(obs)
    for _ in range(30):
        obs2, r, term, trunc, _ = env.step(a)
        a2 = agent.act(obs2)
        agent.update(obs, a, float(r), obs2, a2, term)
        obs, a = obs2, a2
    assert agent.particle_count > 0
    other = ContinuousRFSarsa(env, cfg, seed=1)
    other.load_state_dict(agent.state_dict())
    np.testing.assert_array_equal(other.act(obs, greedy=True), agent.act(obs, greedy=True))


def test_the_lengthscale_rules_leave_the_additive_kernels_one_dimensional_action_blocks_alone() -> None:
    from grl_bench.parts.critic import kernel_lengthscales

    add = kernel_lengthscales(FieldConfig(action_kernel="additive", field_solver="exact",
                                          lengthscale_rule="sqrt_dim"), 16, 8)
    prod = kernel_lengthscales(FieldConfig(lengthscale_rule="sqrt_dim"), 16, 8)
    np.testing.assert_allclose(add[:16], prod[:16])  # the state block widens as under the product kernel
    np.testing.assert_allclose(add[16:], 0.5)
    np.testing.assert_allclose(prod[16:], 0.5 * np.sqrt(8))
