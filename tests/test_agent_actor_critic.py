"""Tests of the Gaussian actor (grl_bench/parts/actor.py) and the ``rkhs_actor_critic`` agent."""

from __future__ import annotations

import numpy as np
import pytest
from agent_loop import check_save_load_continues_exactly
from grl_bench.agents.rkhs_actor_critic import RKHSActorCritic, RKHSActorCriticConfig

from grl_bench.envs import make_env
from grl_bench.harness.runner import RunConfig, run
from grl_bench.parts.actor import GaussianActor, SampleLedger, actor_gradient

OBS, ACT = 3, 2


def random_actor(seed: int = 0, n_fourier: int = 5) -> GaussianActor:
    rng = np.random.default_rng(seed)
    a = GaussianActor(OBS, ACT, rng, n_fourier=n_fourier, fourier_lengthscale=1.5, init_std=0.4, std_min=0.05,
                      std_max=1.5, low=-1.0, high=1.0)
    a.set_params(0.4 * rng.standard_normal(a.n_params))  # tanh and sigmoid away from 0, every parameter live
    return a


def test_grad_log_prob_matches_finite_differences_for_every_parameter() -> None:
    rng = np.random.default_rng(1)
    actor = random_actor()
    p0 = actor.params
    for _ in range(3):
        phi = rng.normal(0.0, 1.5, OBS)
        u = actor.sample(phi, rng)[1] + np.array([0.9, -0.7])  # also outside the box: log-prob of unclipped u
        g = actor.grad_log_prob(phi, u)
        fd = np.zeros(actor.n_params)
        h = 1e-6
        for i in range(actor.n_params):
            for sgn in (1, -1):
                p = p0.copy()
                p[i] += sgn * h
                actor.set_params(p)
                fd[i] += sgn * actor.log_prob(phi, u) / (2 * h)
            actor.set_params(p0)
        linear_sigma_rows = np.zeros(actor.n_params, dtype=bool)  # W_σ rows on the linear block: zero gradient
        F = actor.n_features
        sig = np.arange(actor.n_params) >= F * ACT
        row = (np.arange(actor.n_params) % (F * ACT)) // ACT
        linear_sigma_rows[sig & (row >= 1) & (row <= OBS)] = True
        np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7)
        assert np.all(g[linear_sigma_rows] == 0.0)
        assert np.count_nonzero(np.abs(g) > 1e-6) > 0.5 * actor.n_params


def test_batched_gradient_and_log_prob_equal_the_single_ones() -> None:
    rng = np.random.default_rng(2)
    actor = random_actor(3)
    phis = rng.normal(size=(6, OBS))
    U = rng.normal(size=(6, ACT))
    G = actor.grad_log_prob(phis, U)
    lp = actor.log_prob(phis, U)
    for i in range(6):
        np.testing.assert_allclose(G[i], actor.grad_log_prob(phis[i], U[i]), rtol=1e-12, atol=1e-14)
        assert lp[i] == pytest.approx(actor.log_prob(phis[i], U[i]), rel=1e-12)


def test_log_prob_is_the_unclipped_gaussian_and_samples_are_clipped_into_the_box() -> None:
    rng = np.random.default_rng(3)
    actor = random_actor(4)
    phi = rng.normal(size=OBS)
    mu, sd = actor.mean(phi), np.exp(actor.log_std(phi))
    draws = [actor.sample(phi, rng) for _ in range(4000)]
    thetas = np.array([t for t, _ in draws])
    us = np.array([u for _, u in draws])
    assert np.all(np.abs(mu) < 1.0)
    assert np.all((thetas >= -1.0) & (thetas <= 1.0))
    np.testing.assert_array_equal(thetas, np.clip(us, -1.0, 1.0))
    np.testing.assert_allclose(us.mean(0), mu, atol=4 * sd.max() / np.sqrt(4000))
    np.testing.assert_allclose(us.std(0), sd, rtol=0.06)
    u = us[0]
    expected = np.sum(-0.5 * ((u - mu) / sd) ** 2 - np.log(sd) - 0.5 * np.log(2 * np.pi))
    assert actor.log_prob(phi, u) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
def test_entropy_floor_holds_after_many_updates_that_push_sigma_down(optimizer: str) -> None:
    rng = np.random.default_rng(4)
    actor = GaussianActor(OBS, ACT, rng, n_fourier=8, init_std=0.5, std_min=0.1, std_max=1.0, optimizer=optimizer)
    phis = rng.normal(0.0, 3.0, (64, OBS))
    start = actor.log_std(phis).mean()
    for i in range(3000):
        phi = phis[i % 64]
        # the score at u = μ is −∂log σ: ascending it always shrinks σ
        actor.step(actor.grad_log_prob(phi, actor.mean(phi)), 0.5 if optimizer == "sgd" else 0.05)
    test = rng.normal(0.0, 10.0, (500, OBS))
    ls = actor.log_std(np.vstack([phis, test]))
    assert np.all(ls >= np.log(0.1))
    assert actor.log_std(phis).mean() < start - 1.0  # the updates did push σ toward the floor
    assert np.all(np.exp(actor.log_std(phis)) < 0.12)


def test_fit_mean_regresses_onto_targets() -> None:
    rng = np.random.default_rng(5)
    actor = GaussianActor(OBS, ACT, rng, n_fourier=16)
    phis = rng.normal(size=(300, OBS))
    targets = np.tanh(phis[:, :ACT] @ np.array([[0.8, -0.3], [0.2, 0.5]]))
    actor.fit_mean(phis, targets, ridge=1e-6)
    assert np.sqrt(np.mean((actor.mean(phis) - targets) ** 2)) < 0.05


def test_expected_advantage_moves_the_mean_toward_the_critics_maximum() -> None:
    rng = np.random.default_rng(6)
    actor = GaussianActor(OBS, ACT, rng, n_fourier=0, init_std=0.4, std_min=0.1)
    best = np.array([0.6, -0.5])

    def q_fn(phi: np.ndarray, thetas: np.ndarray) -> np.ndarray:
        return -np.sum((thetas - best) ** 2, axis=1)

    phi = np.zeros(OBS)
    for mode in ("expected", "q_minus_v"):
        a = GaussianActor(OBS, ACT, np.random.default_rng(6), n_fourier=0, init_std=0.4, std_min=0.1)
        for _ in range(400):
            theta, u = a.sample(phi, rng)
            a.step(actor_gradient(a, phi, u, 0.0, mode, q_fn, rng, 16), 0.02)
        assert np.linalg.norm(a.mean(phi) - best) < 0.15, mode
    with pytest.raises(ValueError, match="advantage='bad'"):
        actor_gradient(actor, phi, np.zeros(ACT), 0.0, "bad", q_fn, rng, 16)


def test_actions_the_actor_did_not_draw_get_the_expected_gradient() -> None:
    actor = random_actor(7)
    phi = np.random.default_rng(7).normal(size=OBS)

    def q_fn(phi: np.ndarray, thetas: np.ndarray) -> np.ndarray:
        return -np.sum((thetas - 0.3) ** 2, axis=1)

    for mode in ("td", "q_minus_v", "expected"):
        g = actor_gradient(actor, phi, None, 5.0, mode, q_fn, np.random.default_rng(8), 12)
        ref = actor_gradient(actor, phi, np.zeros(ACT), 5.0, "expected", q_fn, np.random.default_rng(8), 12)
        np.testing.assert_array_equal(g, ref)


def test_sample_ledger_finds_the_unclipped_sample() -> None:
    led = SampleLedger(size=2)
    led.push(np.array([1.0, 0.2]), np.array([1.7, 0.2]))
    led.push(np.array([-1.0, 0.0]), np.array([-1.3, 0.0]))
    np.testing.assert_array_equal(led.lookup(np.array([1.0, 0.2])), [1.7, 0.2])
    assert led.lookup(np.array([0.5, 0.5])) is None  # not drawn by the actor
    led.push(np.array([0.0, 0.0]), np.array([0.0, 0.0]))
    assert led.lookup(np.array([1.0, 0.2])) is None  # forgotten (size 2)


def test_config_validation_names_the_bad_value() -> None:
    with pytest.raises(ValueError, match="advantage='q'"):
        RKHSActorCriticConfig.build(advantage="q")
    with pytest.raises(ValueError, match="init_std=0.01"):
        RKHSActorCriticConfig.build(init_std=0.01)
    with pytest.raises(ValueError, match="gamma"):
        RKHSActorCriticConfig.build(gamma=1.5)


# ------------------------------------------------------------ the agent


def test_save_load_continue_reproduces_the_actions() -> None:
    check_save_load_continues_exactly("rkhs_actor_critic", {"ard_every": 50, "explore_hold_prob": 0.3}, 70, 60)


def test_tiny_run_on_point_mass() -> None:
    res = run(RunConfig(task="grl_bench/PointMass-d2-v0", agent="rkhs_actor_critic", steps=1600, eval_every=800,
                        eval_episodes=1, max_eval_steps=200))
    assert res.env_steps == 1600 and res.particles > 0
    assert all(np.isfinite(c.mean_score) for c in res.curve)
    env = make_env("grl_bench/PointMass-d2-v0")
    agent = RKHSActorCritic(env, RKHSActorCriticConfig.build(), seed=0)
    assert agent.particle_count == 0
    assert np.all(np.abs(agent.act(env.reset(seed=0)[0])) <= 1.0)


def test_the_trust_region_bounds_how_far_one_update_moves_the_mean() -> None:
    """GaussianActor.step with max_mean_step = ε: μ(s) at the update's state moves by at most ε (issue 37),
    whatever the gradient's size; without it the same step moves μ much further."""
    from grl_bench.parts.actor import GaussianActor

    rng = np.random.default_rng(0)
    for eps in (0.002, 0.01):
        a = GaussianActor(4, 3, np.random.default_rng(1), 16, optimizer="sgd")
        free = GaussianActor(4, 3, np.random.default_rng(1), 16, optimizer="sgd")
        for t in range(20):
            phi = rng.normal(size=4)
            g = 50.0 * rng.normal(size=a.n_params)
            before = a.mean(phi)
            a.step(g, 0.01, phi, eps)
            assert np.abs(a.mean(phi) - before).max() <= eps * (1 + 1e-9)
            if t == 0:  # the same first step without the trust region
                free.step(g, 0.01)
                assert np.abs(free.mean(phi) - before).max() > 10 * eps
