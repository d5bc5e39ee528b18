"""Tests of the energy policy's score function (grl_bench/parts/energy_policy.py) and ``field_policy_gradient``.

The score test builds a ReinforcementField with a 1-D state and a 1-D action, so that
π_Ω(θ|s) ∝ exp(Q⁺(s, θ)/λ) on [−1, 1] can be normalised by quadrature on a fine grid: the
exact ∇_q log π is checked against finite differences of that log π, and the Langevin (MALA)
estimate against the exact one, within a tolerance wrong estimators fail.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from agent_loop import check_save_load_continues_exactly, drive
from grl_bench.agents.field_policy_gradient import FieldPolicyGradient, FieldPolicyGradientConfig

from grl_bench.envs import make_env
from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.langevin import LangevinSampler
from grl_bench.harness.runner import RunConfig, run
from grl_bench.parts.energy_policy import (
    augment,
    exact_score_gradient_on_grid,
    log_prob_on_grid,
    q_sensitivity,
    sample_energy_policy,
    score_gradient,
    weighted_score_gradient,
)

S = 0.3
LAM = 0.25
THETA = 0.2
GRID = np.linspace(-1.0, 1.0, 4001)
TOL = 0.05  # MALA estimates land at 0.005-0.02; uniform samples 0.32, unmixed short chains > 0.1


def make_field() -> ReinforcementField:
    kernel = ARDRBFKernel.from_lengthscales([1.0, 0.35], 1.0)
    f = ReinforcementField(kernel, state_dim=1, capacity=8, noise_variance=0.1)
    for s, th, q in [(S, -0.55, 1.0), (S, 0.1, 0.2), (S, 0.6, 0.8), (1.0, 0.0, 0.5), (-0.5, 0.9, -0.3)]:
        f.insert([s, th], q)
    return f


FIELD = make_field()
EXACT = exact_score_gradient_on_grid(FIELD, [S], THETA, GRID, LAM)


def rel_err(est: np.ndarray) -> float:
    return float(np.linalg.norm(est - EXACT) / np.linalg.norm(EXACT))


def test_q_sensitivity_is_the_derivative_of_the_field_in_q() -> None:
    Z = np.array([[S, 0.2], [0.0, -0.4], [0.7, 0.9]])
    J = q_sensitivity(FIELD, Z)
    h = 1e-6
    for j in range(FIELD.size):
        up, down = copy.deepcopy(FIELD), copy.deepcopy(FIELD)
        up.add_to_values([j], [h])
        down.add_to_values([j], [-h])
        np.testing.assert_allclose(J[:, j], (up.value(Z) - down.value(Z)) / (2 * h), rtol=1e-6, atol=1e-9)


def fd_log_pi(change: str, h: float = 1e-5) -> np.ndarray:
    """Central differences of the grid's log π(θ|s) in each particle's value (``change='add_to_values'``)
    or weight (``'add_to_weights'``)."""
    fd = np.zeros(FIELD.size)
    for j in range(FIELD.size):
        up, down = copy.deepcopy(FIELD), copy.deepcopy(FIELD)
        getattr(up, change)([j], [h])
        getattr(down, change)([j], [-h])
        fd[j] = (log_prob_on_grid(up, [S], THETA, GRID, LAM) - log_prob_on_grid(down, [S], THETA, GRID, LAM)) / (2 * h)
    return fd


def test_exact_grid_score_matches_finite_differences_of_log_pi() -> None:
    fd = fd_log_pi("add_to_values")
    np.testing.assert_allclose(EXACT, fd, rtol=1e-6, atol=1e-8)
    assert np.abs(EXACT).max() > 1.0  # a non-trivial gradient


def test_langevin_score_estimate_matches_the_exact_gradient() -> None:
    rng = np.random.default_rng(0)
    sampler = LangevinSampler(step_size=0.2, temperature=LAM, n_steps=150, metropolis=True)
    thetas = sample_energy_policy(FIELD, np.array([[S]]), sampler, 2000, rng, keep=2)
    est = score_gradient(FIELD, [S, THETA], augment(np.array([[S]]), thetas)[0], LAM)
    assert rel_err(est) < TOL
    # wrong estimators fail the same tolerance
    uniform = rng.uniform(-1, 1, (1, 4000, 1))
    assert rel_err(score_gradient(FIELD, [S, THETA], augment(np.array([[S]]), uniform)[0], LAM)) > 3 * TOL
    assert rel_err(-est) > 3 * TOL
    no_precision = (FIELD.kernel(np.array([[S, THETA]]), FIELD.memory.Z)[0]
                    - FIELD.kernel(augment(np.array([[S]]), thetas)[0], FIELD.memory.Z).mean(0)) / LAM
    assert rel_err(no_precision) > 3 * TOL
    assert rel_err(score_gradient(FIELD, [S, THETA], augment(np.array([[S]]), thetas)[0], 2 * LAM)) > 3 * TOL


def test_weighted_score_is_the_weighted_sum_of_scores() -> None:
    rng = np.random.default_rng(1)
    states = rng.uniform(-1, 1, (4, 1))
    Z = np.hstack([states, rng.uniform(-1, 1, (4, 1))])
    samples = augment(states, rng.uniform(-1, 1, (4, 7, 1)))
    w = rng.normal(size=4)
    total = weighted_score_gradient(FIELD, Z, samples, w, LAM)
    parts = sum(w[b] * score_gradient(FIELD, Z[b], samples[b], LAM) for b in range(4))
    np.testing.assert_allclose(total, parts, rtol=1e-10, atol=1e-12)
    assert sample_energy_policy(FIELD, states, LangevinSampler(0.05, LAM, 5), 3, rng, keep=2).shape == (4, 6, 1)


def test_support_insertion_of_the_field_value_leaves_the_field_unchanged() -> None:
    f = copy.deepcopy(FIELD)
    probe = np.random.default_rng(2).uniform(-1, 1, (50, 2))
    before = f.value(probe)
    z = np.array([-0.8, -0.9])
    f.insert(z, float(f.value(z)[0]))
    np.testing.assert_allclose(f.value(probe), before, rtol=1e-9, atol=1e-10)
    assert f.size == FIELD.size + 1 and abs(f.alpha[-1]) < 1e-10


def test_policy_gradient_learns_a_contextual_bandit() -> None:
    env = make_env("grl_bench/PointMass-d2-v0")
    # the scale as the test was written for: its states have no velocity and 200 one-decision
    # episodes, not what the visited-state rule of issue 22 is measured on
    agent = FieldPolicyGradient(env, FieldPolicyGradientConfig.build(update_every=10, lengthscale_rule="fixed"), seed=0)
    rng = np.random.default_rng(1)

    def reward(obs: np.ndarray, a: np.ndarray) -> float:
        return float(np.exp(-np.sum((a - np.clip(2.0 * obs[:2], -1, 1)) ** 2) / 0.1))

    def greedy_score() -> float:
        obs = [np.concatenate([rng.uniform(-0.25, 0.25, 2), np.zeros(2)]) for _ in range(30)]
        return float(np.mean([reward(o, agent.act(o, greedy=True)) for o in obs]))

    start = greedy_score()
    for _ in range(400):  # one-decision episodes: R_t = r_t
        obs = np.concatenate([rng.uniform(-0.25, 0.25, 2), np.zeros(2)])
        a = agent.act(obs)
        agent.update(obs, a, reward(obs, a), obs, a, True, True)
        agent.end_episode()
    # uniform actions score ≈ 0.08. At the tuned defaults 0.23 after 400 decisions; the hand defaults
    # reached 0.45–0.7 after 200, with about twice the particles (their budget rule inserts more than
    # the tuned fixed τ = 0.35)
    assert greedy_score() > max(0.15, start + 0.1)


def test_config_validation_names_the_bad_value() -> None:
    with pytest.raises(ValueError, match="baseline='median'"):
        FieldPolicyGradientConfig.build(baseline="median")
    with pytest.raises(ValueError, match="score_keep=50"):
        FieldPolicyGradientConfig.build(score_keep=50)


# ------------------------------------------------------------ the agent


def test_save_load_continue_reproduces_the_actions() -> None:
    check_save_load_continues_exactly("field_policy_gradient", {"update_every": 7, "return_horizon": 10}, 60, 50)


def test_tiny_run_on_point_mass() -> None:
    res = run(RunConfig(task="grl_bench/PointMass-d2-v0", agent="field_policy_gradient", steps=1600,
                        eval_every=800, eval_episodes=1, max_eval_steps=200))
    assert res.env_steps == 1600 and res.particles > 0
    assert all(np.isfinite(c.mean_score) for c in res.curve)


def test_the_weights_score_is_the_derivative_of_log_pi_in_alpha() -> None:
    """∇_α log π = (k(z, Z) − E k(z′, Z))/λ (wrt='weights') against finite differences of the grid's
    log π through ``add_to_weights``, and ∇_q = P ∇_α."""
    fd = fd_log_pi("add_to_weights")
    np.testing.assert_allclose(FIELD.precision @ fd, EXACT, rtol=1e-6, atol=1e-8)
    rng = np.random.default_rng(0)
    samples = augment(np.array([[S]]), rng.uniform(-1, 1, (1, 64, 1)))
    z = np.array([[S, THETA]])
    g_alpha = weighted_score_gradient(FIELD, z, samples, np.ones(1), LAM, wrt="weights")
    g_q = weighted_score_gradient(FIELD, z, samples, np.ones(1), LAM, wrt="values")
    np.testing.assert_allclose(FIELD.precision @ g_alpha, g_q, rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="wrt='logits' is not one of"):
        weighted_score_gradient(FIELD, z, samples, np.ones(1), LAM, wrt="logits")


@pytest.mark.parametrize("solver", ["exact", "iterative"])
def test_a_step_in_the_weights_moves_the_field_by_its_kernel_terms(solver: str) -> None:
    """add_to_weights: Q⁺ moves by Σ_J Δα_j k(·, z_j) exactly, α stays the GP solve of the new values
    (exact) and the iterative field's residual is unchanged."""
    from grl_bench.field.iterative_field import IterativeField

    kernel = ARDRBFKernel.from_lengthscales([1.0, 0.35], 1.0)
    cls = ReinforcementField if solver == "exact" else IterativeField
    f = cls(kernel, state_dim=1, capacity=8, noise_variance=0.1)
    for s, th, q in [(S, -0.55, 1.0), (S, 0.1, 0.2), (S, 0.6, 0.8), (1.0, 0.0, 0.5), (-0.5, 0.9, -0.3)]:
        f.insert([s, th], q)
    if isinstance(f, IterativeField):
        f.solve()
    r0 = f.residual.copy() if isinstance(f, IterativeField) else None
    Zq = np.random.default_rng(2).uniform(-1, 1, (20, 2))
    before = f.value(Zq)
    J, d = np.array([1, 3, 1]), np.array([0.4, -0.7, 0.1])  # a repeated index accumulates
    f.add_to_weights(J, d)
    expected = before + kernel(Zq, f.memory.Z[[1, 3]]) @ np.array([0.5, -0.7])
    np.testing.assert_allclose(f.value(Zq), expected, rtol=1e-10, atol=1e-12)
    if r0 is None:
        A = kernel(f.memory.Z) + 0.1 * np.eye(f.size)
        np.testing.assert_allclose(f.alpha, np.linalg.solve(A, f.memory.q - f.prior_mean), rtol=1e-9, atol=1e-10)
    else:
        np.testing.assert_allclose(f.residual, r0, atol=1e-12)


def test_the_weights_step_runs_on_the_iterative_field_and_keeps_it_solved() -> None:
    """field_policy_gradient at the defaults (iterative field, pg_parameters='weights'): after a short
    run the stored residual equals the dense one, and the memory has grown."""
    env = make_env("grl_bench/PointMass-d2-v0")
    agent = FieldPolicyGradient(env, FieldPolicyGradientConfig.build(capacity=25, update_every=10), seed=0)
    assert agent.config.pg_parameters == "weights" and agent.config.critic.field_solver == "iterative"
    drive(agent, env, 300)
    f = agent.field
    assert f.size == 25 and agent.pg_updates > 5  # full, so evictions ran too (it held 34 particles at capacity 60)
    dense = f.memory.q - f.prior_mean - (f.kernel(f.memory.Z) + f.noise_variance * np.eye(f.size)) @ f.alpha
    np.testing.assert_allclose(f.residual, dense, atol=1e-8)
