"""The iterative field against the dense GP solve, the projection eviction's bound, and the memory
budget rule (grl_bench/field/iterative_field.py, reinforcement_field.project_out, parts/critic.py; issue 37)."""

from __future__ import annotations

import numpy as np
import pytest

from grl_bench.field import ReinforcementField
from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.maximise import field_value_and_grad
from grl_bench.parts.critic import FieldConfig

D_S, D_A = 3, 2
D = D_S + D_A
NOISE, M0 = 0.5, 0.3


def kernel(ls: float = 0.6) -> ARDRBFKernel:
    return ARDRBFKernel.from_lengthscales(np.full(D, ls), 2.0)


def smooth_value(Z: np.ndarray) -> np.ndarray:
    return 2.0 * np.sin(Z @ np.linspace(0.5, 1.5, D)) + 1.0


def fill(fields: list[ReinforcementField], rng: np.random.Generator, n: int) -> None:
    """The same inserts and value changes into every field."""
    for t in range(n):
        z = rng.uniform(-1, 1, D)
        q = float(smooth_value(z[None])[0] + 0.2 * rng.normal())
        for f in fields:
            f.insert(z, q)
        if t % 4 == 3:
            J = rng.choice(fields[0].size, 3, replace=False)
            dq = 0.3 * rng.normal(size=3)
            for f in fields:
                f.add_to_values(J, dq)
        for f in fields:
            f.settle()


def dense_alpha(f: ReinforcementField) -> np.ndarray:
    A = f.kernel(f.memory.Z) + f.noise_variance * np.eye(f.size)
    return np.linalg.solve(A, f.memory.q - f.prior_mean)


def test_the_residual_is_the_dense_residual_and_bounds_the_error() -> None:
    rng = np.random.default_rng(0)
    exact = ReinforcementField(kernel(), D_S, 400, NOISE, M0)
    it = IterativeField(kernel(), D_S, 400, NOISE, M0, block_size=8, relax_blocks=1)
    fill([exact, it], rng, 300)
    assert it.size == exact.size == 300
    A = it.kernel(it.memory.Z) + NOISE * np.eye(it.size)
    np.testing.assert_allclose(it.residual, (it.memory.q - M0) - A @ it.alpha, atol=1e-10)
    assert np.linalg.norm(it.residual) > 1e-6  # one small block per change leaves a residual: the bound is tested
    Zq = rng.uniform(-1, 1, (40, D))
    v_ex, g_ex = exact.value_and_action_gradient(Zq)
    v_it, g_it = it.value_and_action_gradient(Zq)
    bound_v, bound_g = it.error_bounds(Zq)
    assert np.all(np.abs(v_it - v_ex) <= bound_v + 1e-12)
    assert np.all(np.abs(g_it - g_ex) <= bound_g + 1e-12)


def test_solve_reaches_the_exact_field() -> None:
    rng = np.random.default_rng(1)
    exact = ReinforcementField(kernel(), D_S, 200, NOISE, M0)
    it = IterativeField(kernel(), D_S, 200, NOISE, M0)
    fill([exact, it], rng, 150)
    it.solve()
    np.testing.assert_allclose(it.alpha, dense_alpha(it), atol=1e-8)
    Zq = rng.uniform(-1, 1, (20, D))
    for a, b in zip(exact.value_and_action_gradient(Zq), it.value_and_action_gradient(Zq), strict=True):
        np.testing.assert_allclose(b, a, atol=1e-7)
    x = rng.normal(size=it.size)
    np.testing.assert_allclose(it.precision_matvec(x), exact.precision_matvec(x), atol=1e-7)
    np.testing.assert_allclose(it.posterior_variance(Zq), exact.posterior_variance(Zq), atol=1e-7)


def test_the_langevin_fast_path_reads_the_iterative_field() -> None:
    rng = np.random.default_rng(2)
    it = IterativeField(kernel(), D_S, 100, NOISE, M0)
    fill([it], rng, 80)
    phi = rng.uniform(-1, 1, (2, D_S))
    theta = rng.uniform(-1, 1, (6, D_A))
    q, g = field_value_and_grad(it, phi)(theta)
    Z = np.hstack([np.repeat(phi, 3, axis=0), theta])
    q_ref, g_ref = it.value_and_action_gradient(Z)
    np.testing.assert_allclose(q, q_ref, atol=1e-10)
    np.testing.assert_allclose(g, g_ref, atol=1e-10)


@pytest.mark.parametrize("cls", [ReinforcementField, IterativeField])
def test_projection_moves_the_field_by_at_most_its_bound(cls: type[ReinforcementField]) -> None:
    rng = np.random.default_rng(3)
    f = cls(kernel(0.9), D_S, 60, NOISE, M0)
    fill([f], rng, 60)
    if isinstance(f, IterativeField):
        f.solve()
    Zq = np.vstack([f.memory.Z, rng.uniform(-1, 1, (30, D))])
    for _ in range(10):
        j = int(rng.integers(f.size))
        before = f.value(Zq)
        bound = f.project_out(j)
        assert np.max(np.abs(f.value(Zq) - before)) <= bound + 1e-9
        # the particles' values were moved so that α is the GP solve of the memory that is left
        np.testing.assert_allclose(f.alpha, dense_alpha(f), atol=1e-7)
    assert f.size == 50


def test_the_redundant_particle_is_cheaper_to_forget_than_a_random_one() -> None:
    rng = np.random.default_rng(4)
    f = ReinforcementField(kernel(0.9), D_S, 80, NOISE, M0)
    fill([f], rng, 80)
    g = ReinforcementField(kernel(0.9), D_S, 80, NOISE, M0)
    g.load_state_dict(f.state_dict())
    Zq = rng.uniform(-1, 1, (200, D))
    before = f.value(Zq)
    for _ in range(20):
        f.remove(f._projection_candidate())
        g.remove(int(rng.integers(g.size)))
    assert np.abs(f.value(Zq) - before).mean() < 0.5 * np.abs(g.value(Zq) - before).mean()


def test_a_full_memory_evicts_by_projection_and_stays_solved() -> None:
    rng = np.random.default_rng(5)
    for f in (ReinforcementField(kernel(), D_S, 50, NOISE, M0, "project"),
              ReinforcementField(kernel(), D_S, 50, NOISE, M0, "redundant"),
              IterativeField(kernel(), D_S, 50, NOISE, M0, "project"),
              IterativeField(kernel(), D_S, 50, NOISE, M0, "redundant")):
        fill([f], rng, 120)
        assert f.size == 50
        if isinstance(f, IterativeField):
            A = f.kernel(f.memory.Z) + NOISE * np.eye(f.size)
            np.testing.assert_allclose(f.residual, (f.memory.q - M0) - A @ f.alpha, atol=1e-9)
        else:
            np.testing.assert_allclose(f.alpha, dense_alpha(f), atol=1e-7)


def test_the_iterative_field_round_trips_a_checkpoint() -> None:
    rng = np.random.default_rng(6)
    f = IterativeField(kernel(), D_S, 40, NOISE, M0, "project")
    fill([f], rng, 50)
    g = IterativeField(kernel(), D_S, 40, NOISE, M0, "project")
    g.load_state_dict(f.state_dict())
    ops = np.random.default_rng(7)
    fill([f], ops, 20)
    fill([g], np.random.default_rng(7), 20)
    Zq = rng.uniform(-1, 1, (10, D))
    np.testing.assert_array_equal(f.value(Zq), g.value(Zq))
    np.testing.assert_array_equal(f.residual, g.residual)


def test_bad_solver_settings_are_refused_with_the_valid_choices() -> None:
    with pytest.raises(ValueError, match="'loo'.*valid: 'lru', 'project', 'redundant'"):
        FieldConfig.build(field_solver="iterative", eviction="loo")
    with pytest.raises(ValueError, match="action_kernel='additive'"):
        FieldConfig.build(field_solver="iterative", action_kernel="additive")
    with pytest.raises(ValueError, match="'loo'"):
        IterativeField(kernel(), D_S, 10, NOISE, M0, "loo")  # type: ignore[arg-type]


@pytest.mark.parametrize("solver", ["exact", "iterative"])
def test_the_budget_rule_fills_the_memory(solver: str) -> None:
    """tau_rule='budget' on a short run of an own task: the memory ends ≥ 90 % full (the default τ = 0.6
    leaves it far from full on the same run, so the test can fail)."""
    from agent_loop import drive

    from grl_bench.agent import make_agent
    from grl_bench.envs import make_env

    counts = {}
    for rule in ("fixed", "budget"):
        env = make_env("grl_bench/PointMass-d2-v0")
        agent = make_agent("continuous_rf_sarsa", env, seed=0,
                           overrides=[f"tau_rule={rule}", f"field_solver={solver}", "capacity=150",
                                      "eviction=redundant", "replay_per_step=1"])
        drive(agent, env, 300)
        counts[rule] = agent.particle_count
    assert counts["budget"] >= 0.9 * 150
    assert counts["fixed"] < 0.9 * 150


def test_the_episode_discount_follows_the_runs_episode_length() -> None:
    """gamma_rule='episode': the runner's action repeat sets T = control steps / repeat and γ = clip(1 − 5/T)."""
    from grl_bench.agent import make_agent
    from grl_bench.envs import make_env

    env = make_env("grl_bench/PointMass-d2-v0")  # 1000 control steps an episode
    fixed = make_agent("continuous_rf_sarsa", env, overrides=["gamma=0.95", "gamma_rule=fixed"])
    rule = make_agent("continuous_rf_sarsa", env, overrides=["gamma_rule=episode"])
    sf = make_agent("successor_field", env, overrides=["gamma_rule=episode"])
    for agent in (fixed, rule, sf):
        agent.set_action_repeat(8)
    assert fixed.critic.gamma == 0.95
    assert rule.critic.gamma == pytest.approx(1 - 5 / 125) and sf.critic.gamma == pytest.approx(1 - 5 / 125)
    rule.set_action_repeat(2)
    assert rule.critic.gamma == pytest.approx(0.99)  # T = 500: clipped at 0.99
    # a dm_control env of the external adapter carries no spec: its TimeLimit gives the episode length
    ext = make_agent("continuous_rf_sarsa", make_env("dm_control/reacher-easy-v0"),
                     overrides=["gamma_rule=episode", "gamma=0.5"])
    ext.set_action_repeat(4)  # T = 250 decisions
    assert ext.critic.gamma == pytest.approx(0.98)
