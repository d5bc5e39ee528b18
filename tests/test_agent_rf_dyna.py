"""RF-Dyna (agents/rf_dyna.py), its transition model and the multi-output particle GP
(grl_bench/parts/dynamics_model.py).

The multi-output field must keep A = P (Y − m₀) exactly (a fresh solve) through random
inserts, evictions, removals and value changes, agree with m scalar ReinforcementFields fed
the same particles, and give the analytic weighted gradient; the model must learn a known
linear transition s′ = A s + B θ well enough to predict held-out transitions.
"""

from __future__ import annotations

import numpy as np
import pytest
from field_changes import random_changes
from grl_bench.agents.rf_dyna import RFDyna, RFDynaConfig

import grl_bench
from grl_bench.field import ReinforcementField
from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.parts.dynamics_model import DynamicsModel, MultiOutputField

D_S, D_A, M = 1, 2, 3
PRIOR = np.array([0.1, -0.2, 0.3])


def make_mo(capacity: int = 12, eviction: str = "lru", refresh_every: int = 10**6) -> MultiOutputField:
    kernel = ARDRBFKernel.from_lengthscales(np.array([0.7, 0.5, 0.6]), 1.3)
    return MultiOutputField(kernel, D_S, capacity, M, 0.3, PRIOR, eviction, refresh_every)  # type: ignore[arg-type]


def assert_fresh(f: MultiOutputField, tol: float = 1e-9) -> None:
    Z = f.points
    K = f.kernel(Z) + f.noise_variance * np.eye(len(Z))
    np.testing.assert_allclose(f.precision, np.linalg.inv(K), atol=tol, rtol=0)
    np.testing.assert_allclose(f.coefficients, np.linalg.solve(K, f.values - PRIOR), atol=tol, rtol=0)


@pytest.mark.parametrize("eviction", ["lru", "loo", "redundant"])
def test_incremental_coefficients_equal_a_fresh_solve(eviction: str) -> None:
    rng = np.random.default_rng(0)
    f = make_mo(eviction=eviction)
    evictions = random_changes(f, rng, 400, D_S + D_A, M)
    assert evictions > 20
    assert_fresh(f)


def test_lru_evicts_the_stalest_particle() -> None:
    f = make_mo(capacity=3)
    pts = np.eye(3)
    for i in range(3):
        f.insert(pts[i], np.full(M, float(i)))
    f.add_to_values(np.array([0]), np.zeros((1, M)))  # touch particle 0: particle 1 is now stalest
    f.insert(np.array([-1.0, -1.0, -1.0]), np.zeros(M))
    kept = {tuple(p) for p in f.points}
    assert tuple(pts[1]) not in kept and tuple(pts[0]) in kept
    assert_fresh(f)


def test_outputs_equal_independent_scalar_fields() -> None:
    rng = np.random.default_rng(1)
    f = make_mo(capacity=30)
    scalars = [ReinforcementField(f.kernel, D_S, 30, 0.3, float(PRIOR[o])) for o in range(M)]
    for _ in range(25):
        z, y = rng.uniform(-1, 1, D_S + D_A), rng.normal(size=M)
        f.insert(z, y)
        for o in range(M):
            scalars[o].insert(z, float(y[o]))
    idx, dY = np.array([3, 7, 3]), rng.normal(size=(3, M))
    f.add_to_values(idx, dY)
    for o in range(M):
        scalars[o].add_to_values(idx, dY[:, o])
    Zq = rng.uniform(-1, 1, (10, D_S + D_A))
    want = np.column_stack([s.value(Zq) for s in scalars])
    np.testing.assert_allclose(f.predict(Zq), want, atol=1e-10)
    np.testing.assert_allclose(f.posterior_variance(Zq), scalars[0].posterior_variance(Zq), atol=1e-10)


def test_weighted_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(2)
    f = make_mo(capacity=20)
    for _ in range(15):
        f.insert(rng.uniform(-1, 1, D_S + D_A), rng.normal(size=M))
    w = np.array([0.5, -1.0, 2.0])
    Z = rng.uniform(-1, 1, (4, D_S + D_A))
    v, g = f.weighted_value_and_action_gradient(Z, w)
    np.testing.assert_allclose(v, f.predict(Z) @ w, atol=1e-12)
    h = 1e-6
    for d in range(D_A):
        E = np.zeros_like(Z)
        E[:, D_S + d] = h
        fd = (f.predict(Z + E) @ w - f.predict(Z - E) @ w) / (2 * h)
        np.testing.assert_allclose(g[:, d], fd, atol=1e-6)


def test_refresh_set_kernel_and_state_roundtrip() -> None:
    rng = np.random.default_rng(3)
    f = make_mo(capacity=15, refresh_every=7)
    for _ in range(40):
        f.insert(rng.uniform(-1, 1, D_S + D_A), rng.normal(size=M))
    assert_fresh(f)
    f.set_kernel(ARDRBFKernel.from_lengthscales(np.array([0.4, 0.9, 0.3]), 0.8))
    assert_fresh(f)
    g = make_mo(capacity=15, refresh_every=7)
    g.load_state_dict(f.state_dict())
    Zq = rng.uniform(-1, 1, (5, D_S + D_A))
    np.testing.assert_array_equal(g.predict(Zq), f.predict(Zq))


def test_vector_memory_update_associates_or_inserts() -> None:
    f = make_mo()
    z = np.array([0.1, 0.2, 0.3])
    assert f.memory_update(z, np.ones(M), tau=0.6, eta=0.5).kind == "insert"
    before = f.predict(z)[0]
    rep = f.memory_update(z + 0.01, np.full(M, 4.0), tau=0.6, eta=0.5)
    assert rep.kind == "associate" and f.size == 1
    after = f.predict(z)[0]
    assert np.all(after > before)  # every output moved toward the larger target
    assert f.memory_update(z + 3.0, np.zeros(M), tau=0.6, eta=0.5).kind == "insert"


def test_model_learns_a_known_linear_transition() -> None:
    """s′ = A s + B θ, r = c·s (d_s = 2, d_a = 1): held-out predictions within a few % of the spread."""
    rng = np.random.default_rng(4)
    A = np.array([[0.9, 0.2], [-0.1, 0.8]])
    B = np.array([[0.5], [-0.3]])
    c = np.array([0.3, -0.2])
    kernel = ARDRBFKernel.from_lengthscales(np.array([1.5, 1.5, 1.5]), 1.0)
    model = DynamicsModel(kernel, state_dim=2, capacity=400, noise_variance=1e-4, tau=0.99, eta=0.5)
    for _ in range(400):
        s, th = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 1)
        assert model.observe(s, th, float(c @ s), A @ s + B @ th, False) in ("insert", "associate")
    S, TH = rng.uniform(-0.9, 0.9, (200, 2)), rng.uniform(-0.9, 0.9, (200, 1))
    r_hat, term, S2_hat, var = model.predict(S, TH)
    S2 = S @ A.T + TH @ B.T
    rel = np.sqrt(np.mean((S2_hat - S2) ** 2)) / S2.std()
    assert rel < 0.02, rel
    assert np.max(np.abs(r_hat - S @ c)) < 0.02
    assert np.max(np.abs(term)) < 0.02
    assert np.all(var < 0.05)
    far = model.predict(np.array([[6.0, 6.0]]), np.array([[0.0]]))[3]
    assert far[0] > 0.9  # no data there: the trust gate of the planner rejects it


@pytest.mark.parametrize("noise", [0.01, 0.3])
@pytest.mark.parametrize(("d_a", "field_type"), [(1, ReinforcementField), (8, ReinforcementField),
                                                (8, IterativeField)])
def test_variance_bounds_hold_and_the_gate_equals_the_exact_variance(d_a: int, field_type: type,
                                                                     noise: float) -> None:
    """lower ≤ posterior variance ≤ upper on every row; posterior_variance_below is the exact variance
    < bound at every quantile of it; near the data and far from it the bounds settle the rows without
    the O(N²) product (the exact field)."""
    rng = np.random.default_rng(5)
    kernel = ARDRBFKernel.from_lengthscales(np.full(2 + d_a, 0.7), 1.0)
    f = field_type(kernel, 2, 300, noise, 0.0)
    for _ in range(300):
        f.insert(rng.uniform(-1, 1, 2 + d_a), 0.0)
    near = f.memory.Z[rng.integers(300, size=100)] + 0.01 * rng.standard_normal((100, 2 + d_a))
    far = rng.uniform(-1, 1, (100, 2 + d_a)) + 3.0  # ≥ 2.8 lengthscales off the data in every coordinate
    Z = np.vstack([near, far, rng.uniform(-1, 1, (100, 2 + d_a))])
    exact = f.posterior_variance(Z)
    _, _, lower, upper = f.posterior_variance_bounds(Z)
    assert np.all(lower <= exact + 1e-9) and np.all(exact <= upper + 1e-9)
    assert np.all(upper[:100] < 2.0 * noise + 0.05) and np.all(lower[100:200] > 0.9)  # tight where they settle
    for bound in np.quantile(exact, [0.1, 0.3, 0.5, 0.7, 0.9]):
        np.testing.assert_array_equal(f.posterior_variance_below(Z, bound), exact < bound)
    if field_type is ReinforcementField:  # a bound between the two groups: only the middle rows need the product
        rows = []
        real = f.precision_matvec
        f.precision_matvec = lambda x: (rows.append(x.shape[1]), real(x))[1]  # type: ignore[method-assign]
        bound = 0.5 * (upper[:100].max() + lower[100:200].min())
        np.testing.assert_array_equal(f.posterior_variance_below(Z, bound), exact < bound)
        assert sum(rows) <= 100, rows  # at most the middle rows


def test_variance_bounds_hold_on_clustered_particles_with_a_tiny_noise() -> None:
    """Four tight clusters of 30 particles, σ_n² = 1e-4: more near particles than |S|, so the lower
    bound's ‖k_R‖/σ_n term carries weight (without its 1/σ_n the bound fails on this seed)."""
    rng = np.random.default_rng(5)
    f = ReinforcementField(ARDRBFKernel.from_lengthscales(np.full(3, 0.5), 1.0), 1, 200, 1e-4, 0.0)
    centres = rng.uniform(-1, 1, (4, 3))
    for i in range(120):
        f.insert(centres[i % 4] + 0.05 * rng.standard_normal(3), 0.0)
    Z = rng.uniform(-1.2, 1.2, (400, 3))
    exact = f.posterior_variance(Z)
    _, _, lower, upper = f.posterior_variance_bounds(Z)
    assert np.all(lower <= exact + 1e-9) and np.all(exact <= upper + 1e-9)


def test_planning_with_the_gate_is_planning_with_the_exact_variance(monkeypatch: pytest.MonkeyPatch) -> None:
    runs = []
    for exact in (False, True):
        if exact:
            monkeypatch.setattr(DynamicsModel, "trusted", lambda self, s, th, v: self.predict(s, th)[3] < v)
        agent = RFDyna(grl_bench.make_env("grl_bench/PointMass-d2-v0"),
                       RFDynaConfig.build(plan_min_particles=5, model_capacity=60), seed=0)
        runs.append((_drive(agent, 120), agent.critic.field.alpha.copy()))
    assert sum(s["simulated"] for s in runs[0][0]) > 0
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def _drive(agent: RFDyna, steps: int) -> list[dict[str, float]]:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    obs, _ = env.reset(seed=0)
    a = agent.act(obs)
    out = []
    for _ in range(steps):
        obs2, r, term, trunc, _ = env.step(a)
        a2 = agent.act(obs2)
        out.append(agent.update(obs, a, float(r), obs2, a2, term, term or trunc))
        obs, a = obs2, a2
    return out


@pytest.mark.parametrize("plan_actions", ["uniform", "policy"])
def test_agent_plans_with_the_model(plan_actions: str) -> None:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    agent = RFDyna(env, RFDynaConfig.build(plan_actions=plan_actions, plan_min_particles=20, plan_steps=4,
                                     replay_per_step=0, explore_hold_prob=0.0), seed=1)
    stats = _drive(agent, 80)
    assert agent.model.size >= 20
    assert sum(s["simulated"] for s in stats) > 0
    assert agent.simulated == sum(s["simulated"] for s in stats)
    assert all(s["simulated"] <= 4 for s in stats)


@pytest.mark.parametrize("plan_inserts", [False, True])
def test_simulated_transitions_insert_only_when_allowed(plan_inserts: bool) -> None:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    # at the fixed scale, where simulated points fall outside the particles' association radius
    agent = RFDyna(env, RFDynaConfig.build(plan_inserts=plan_inserts, plan_min_particles=20, plan_steps=0,
                                     replay_per_step=0, plan_max_variance=1.0, lengthscale_rule="fixed"), seed=2)
    _drive(agent, 60)
    agent.config = RFDynaConfig.build(plan_inserts=plan_inserts, plan_min_particles=20, plan_steps=64,
                                replay_per_step=0, plan_max_variance=1.0, lengthscale_rule="fixed")
    before = agent.particle_count
    agent.plan()
    assert (agent.particle_count > before) == plan_inserts


def test_planning_off_is_continuous_rf_sarsa_plus_an_idle_model() -> None:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    agent = RFDyna(env, RFDynaConfig.build(plan_steps=0), seed=1)
    stats = _drive(agent, 30)
    assert all(s["simulated"] == 0 for s in stats) and agent.model.size > 0


def test_bad_config_is_named() -> None:
    with pytest.raises(ValueError, match="plan_actions"):
        RFDynaConfig.build(plan_actions="greedy")
    with pytest.raises(ValueError, match="model_tau"):
        RFDynaConfig.build(model_tau=0.0)




def test_redundant_evicts_a_particle_of_small_coefficients_that_its_neighbours_cover() -> None:
    """'redundant' on a multi-output field: of two particles, the duplicate of another goes first."""
    f = make_mo(capacity=4, eviction="redundant")
    rng = np.random.default_rng(0)
    pts = [rng.uniform(-1, 1, f.kernel.dim) for _ in range(3)]
    for z in pts:
        f.insert(z, rng.normal(size=M))
    twin = pts[0] + 1e-3
    f.insert(twin, f.predict(twin)[0])  # a near copy that the field already predicts: tiny ‖A_j‖
    assert f.eviction_index() == 3
