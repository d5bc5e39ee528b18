"""Successor field (agents/successor_field.py): Bellman identity, closed form, transfer, gradient.

The chain: 5 states s ∈ {0, …, 4} (observation = s), a fixed policy θ = 0.5, deterministic
moves s → min(s + 1, 4) (state 4 loops on itself, never terminal), so P is known. With RBF
state features of lengthscale 0.1 the features are one-hot (plus the constant), and after
enough TD sweeps ψ over the particles must satisfy ψ(s) = f(s) + γ ψ(s′) and equal the
closed forms Ψ = (I − γP)⁻¹Φ (``feature_of="current"``) or (I − γP)⁻¹PΦ (``"next"``).

Transfer: the goal moves (reward at state 4 → reward at state 2). ``reset_reward`` and a
refit of w on rewards of the new goal — no TD step on ψ — must give ψᵀw_new equal to the
closed-form value of the same policy under the new reward, (I − γP)⁻¹ P r_new, with ψ
untouched bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from grl_bench.agents.successor_field import (
    RBFStateFeatures,
    SuccessorFeatureCritic,
    SuccessorField,
    SuccessorFieldConfig,
)

import grl_bench

N_STATES = 5
GAMMA = 0.8
THETA = np.array([0.5])
NEXT = np.minimum(np.arange(N_STATES) + 1, N_STATES - 1)
P = np.eye(N_STATES)[NEXT]


def chain_critic(feature_of: str, solver: str = "iterative") -> SuccessorFeatureCritic:
    cfg = SuccessorFieldConfig.build(gamma=GAMMA, n_features=N_STATES, feature_scale="fixed", feature_lengthscale=0.1,
                               feature_threshold=0.5,
                               feature_of=feature_of, state_lengthscale=0.3, replay_per_step=0, ard_every=0,
                               reward_refit_every=1, field_solver=solver)
    return SuccessorFeatureCritic(1, 1, cfg, np.random.default_rng(0))


def sweep(critic: SuccessorFeatureCritic, reward: np.ndarray, sweeps: int) -> None:
    """TD on every transition of the chain, ``sweeps`` times; reward r(s, s′) = reward[feature state]."""
    for _ in range(sweeps):
        for s in range(N_STATES):
            s2 = int(NEXT[s])
            fs = s2 if critic.config.feature_of == "next" else s
            critic.update(np.array([float(s)]), THETA, float(reward[fs]), np.array([float(s2)]), THETA, False, False)


def psi_on_chain(critic: SuccessorFeatureCritic) -> np.ndarray:
    Z = np.column_stack([np.arange(N_STATES, dtype=float), np.full(N_STATES, THETA[0])])
    return critic.successor_features(Z)


@pytest.mark.parametrize("solver", ["exact", "iterative"])
@pytest.mark.parametrize("feature_of", ["current", "next"])
def test_bellman_identity_and_closed_form_on_a_chain(feature_of: str, solver: str) -> None:
    """The TD fixed point; the iterative ψ to its solver's tolerance (1e-4 per particle's residual)."""
    critic = chain_critic(feature_of, solver)
    atol = 1e-6 if solver == "exact" else 2e-4
    sweep(critic, np.zeros(N_STATES), 400)
    Phi = critic.features(np.arange(N_STATES, dtype=float)[:, None])
    assert critic.features.count == (N_STATES if feature_of == "current" else N_STATES - 1)
    Psi = psi_on_chain(critic)
    F = Phi if feature_of == "current" else P @ Phi  # f_t as a function of s_t
    np.testing.assert_allclose(Psi, F + GAMMA * Psi[NEXT], atol=atol)  # ψ(s) = f(s) + γ ψ(s′)
    closed = np.linalg.solve(np.eye(N_STATES) - GAMMA * P, F)
    np.testing.assert_allclose(Psi, closed, atol=atol)
    np.testing.assert_allclose(Psi[:, 0], 1 / (1 - GAMMA), atol=atol)  # the constant feature


def test_transfer_refits_w_and_keeps_psi() -> None:
    critic = chain_critic("next")
    goal_a, goal_b = np.eye(N_STATES)[4], np.eye(N_STATES)[2]
    sweep(critic, goal_a, 400)
    q_a = psi_on_chain(critic) @ critic.w
    want_a = np.linalg.solve(np.eye(N_STATES) - GAMMA * P, P @ goal_a)
    np.testing.assert_allclose(q_a, want_a, atol=1e-3)
    psi_before = critic.psi.state_dict()
    critic.reset_reward()
    assert not np.any(critic.w)
    for s in range(N_STATES):  # rewards of the new goal only: no TD on ψ
        critic.observe_reward(np.array([float(NEXT[s])]), float(goal_b[NEXT[s]]))
    critic.refit_reward()
    psi_after = critic.psi.state_dict()
    for key in ("Y", "A"):
        np.testing.assert_array_equal(psi_before[key], psi_after[key])
    q_b = psi_on_chain(critic) @ critic.w
    want_b = np.linalg.solve(np.eye(N_STATES) - GAMMA * P, P @ goal_b)
    np.testing.assert_allclose(q_b, want_b, atol=1e-3)
    assert np.argmax(q_b) != np.argmax(q_a)  # the new goal is valued where it is, at once


@pytest.mark.parametrize("replay", [0, 2])
def test_reward_feature_learns_the_value_in_psis_last_column(replay: int) -> None:
    """``reward_feature``: f_t = [φ_sf(s′), r_t], so ψ's last column is the chain's value
    (I − γP)⁻¹ P r (``feature_of="next"``), through the TD step and the replay alike (one-step returns:
    the sweep's consecutive updates are not one trajectory, so an n-step return would cross its wrap)."""
    cfg = SuccessorFieldConfig.build(gamma=GAMMA, n_features=N_STATES, feature_scale="fixed", feature_lengthscale=0.1,
                                     feature_threshold=0.5, state_lengthscale=0.3, replay_per_step=replay, n_step=1,
                                     ard_every=0, reward_refit_every=1, field_solver="exact", reward_feature=True)
    critic = SuccessorFeatureCritic(1, 1, cfg, np.random.default_rng(0))
    goal = -0.5 * np.eye(N_STATES)[4] + 0.25 * np.eye(N_STATES)[1]  # values < 0: clipping this column fails
    sweep(critic, goal, 400)
    psi = psi_on_chain(critic)
    assert psi.shape[1] == critic.features.dim + 1 == critic.dim
    want = np.linalg.solve(np.eye(N_STATES) - GAMMA * P, P @ goal)
    np.testing.assert_allclose(psi[:, -1], want, atol=1e-3)
    np.testing.assert_allclose(psi @ critic.w, want, atol=1e-3)


def test_set_reward_weights_freezes_w() -> None:
    critic = chain_critic("next")
    w = np.arange(critic.features.dim, dtype=float)
    critic.set_reward_weights(w)
    sweep(critic, np.ones(N_STATES), 3)
    np.testing.assert_array_equal(critic.w, w)
    with pytest.raises(ValueError, match="reward weights"):
        critic.set_reward_weights(np.zeros(3))


def test_value_gradient_is_the_field_gradient_with_alpha_a_w() -> None:
    rng = np.random.default_rng(0)
    cfg = SuccessorFieldConfig.build(n_features=8, feature_scale="fixed", feature_lengthscale=0.8, replay_per_step=0,
                                     ard_every=0)
    critic = SuccessorFeatureCritic(2, 2, cfg, rng)
    for _ in range(60):
        s, s2 = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        critic.update(s, rng.uniform(-1, 1, 2), float(rng.random()), s2, rng.uniform(-1, 1, 2), False, False)
    critic.refit_reward()
    assert np.any(critic.w) and critic.psi.size > 5
    phi = np.array([0.3, -0.4])
    th = rng.uniform(-1, 1, (5, 2))
    q, g = critic.value_and_grad_fn(phi)(th)
    np.testing.assert_allclose(q, critic.value(phi, th), atol=1e-12)
    h = 1e-6
    for d in range(2):
        e = np.zeros(2)
        e[d] = h
        fd = (critic.value(phi, th + e) - critic.value(phi, th - e)) / (2 * h)
        np.testing.assert_allclose(g[:, d], fd, atol=1e-5)


def test_feature_dictionary_grows_on_novel_states_then_freezes() -> None:
    feats = RBFStateFeatures(state_dim=1, max_centres=3, lengthscale=1.0, threshold=0.5)
    assert feats.grow(np.array([0.0]))
    assert not feats.grow(np.array([0.5]))  # activation exp(−1/8) ≥ 0.5: not novel
    assert feats.grow(np.array([3.0])) and feats.grow(np.array([-3.0]))
    assert not feats.grow(np.array([10.0]))  # full
    f = feats(np.array([[0.0], [10.0]]))
    assert f.shape == (2, 4) and np.all(f[:, 0] == 1.0) and f[0, 1] == 1.0 and f[1, 1:].max() < 1e-9


@pytest.mark.parametrize("d", [2, 16])
def test_data_width_gives_the_same_typical_activation_at_every_dimension(d: int) -> None:
    """ℓ_j = width·σ_j·√d: E‖(x − y)/ℓ‖² = 2/width² for independent states of spread σ, whatever d and σ."""
    rng = np.random.default_rng(d)
    sigma = rng.uniform(1.0, 3.0, d)  # every σ_j above the floor (a quarter of the RMS spread)
    X = rng.normal(0.0, sigma, (4000, d))
    feats = RBFStateFeatures(state_dim=d, max_centres=4, lengthscale=None, threshold=0.5)
    assert not feats.grow(X[0])  # the 'data' rule: no centre before the scale is set
    for width in (0.5, 1.0):
        feats.set_scale(X, width)
        ls = np.exp(feats.kernel.log_lengthscales)
        np.testing.assert_allclose(ls, width * np.sqrt(d) * X.std(axis=0))
        sq = (((X[:2000] - X[2000:]) / ls) ** 2).sum(1)
        assert abs(sq.mean() - 2.0 / width**2) < 0.06 * 2.0 / width**2
    assert feats.grow(X[0])


def test_data_rule_sets_the_width_at_the_first_episode_end_and_it_survives_a_reload() -> None:
    rng = np.random.default_rng(0)
    cfg = SuccessorFieldConfig.build(n_features=8, replay_per_step=0, ard_every=0)
    critic = SuccessorFeatureCritic(3, 1, cfg, rng)
    S = rng.normal(0.0, [0.5, 1.0, 2.0], (21, 3))
    for t in range(20):
        critic.update(S[t], rng.uniform(-1, 1, 1), 0.1, S[t + 1], rng.uniform(-1, 1, 1), False, False)
    assert critic.features.count == 0 and not critic.features.scaled
    critic.update(S[0], rng.uniform(-1, 1, 1), 0.1, S[1], rng.uniform(-1, 1, 1), False, True)  # the episode ends
    assert critic.features.scaled
    fs = np.vstack([S[1:21], S[1]])  # feature_of='next': the 21 arrival states the window holds
    np.testing.assert_allclose(np.exp(critic.features.kernel.log_lengthscales), np.sqrt(3) * fs.std(axis=0))
    critic.update(S[2], rng.uniform(-1, 1, 1), 0.1, S[3], rng.uniform(-1, 1, 1), False, False)
    assert critic.features.count == 1
    other = SuccessorFeatureCritic(3, 1, cfg, np.random.default_rng(1))
    other.load_state_dict(critic.state_dict())
    assert other.features.scaled
    np.testing.assert_array_equal(other.features.kernel.log_lengthscales, critic.features.kernel.log_lengthscales)
    fixed = SuccessorFeatureCritic(3, 1, SuccessorFieldConfig.build(feature_scale="fixed", feature_lengthscale=0.7),
                                   np.random.default_rng(0))
    assert fixed.features.scaled and np.allclose(np.exp(fixed.features.kernel.log_lengthscales), 0.7)
    old = critic.state_dict()  # a state saved before the rule: its centres were made at the fixed width
    del old["feature_log_lengthscales"], old["features_scaled"]
    other.load_state_dict(old)
    assert other.features.scaled and np.allclose(np.exp(other.features.kernel.log_lengthscales), 1.5)
    with pytest.raises(ValueError, match="reward weights"):
        SuccessorFeatureCritic(3, 1, SuccessorFieldConfig.build(n_features=8, reward_feature=True),
                               np.random.default_rng(0)).load_state_dict(critic.state_dict())


def test_data_rule_floors_a_coordinate_that_did_not_move() -> None:
    """A coordinate constant over the first episode gets a quarter of the RMS spread, not a width near 0."""
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.normal(0.0, 2.0, 500), np.zeros(500)])
    feats = RBFStateFeatures(state_dim=2, max_centres=4, lengthscale=None, threshold=0.5)
    feats.set_scale(X, 1.0)
    ls = np.exp(feats.kernel.log_lengthscales)
    rms = np.sqrt(np.mean(X.std(axis=0) ** 2))
    np.testing.assert_allclose(ls, np.sqrt(2) * np.array([X[:, 0].std(), 0.25 * rms]))
    feats.grow(np.zeros(2))
    assert feats(np.array([[0.0, 0.1]]))[0, 1] > 0.95  # a small later move of it stays on the same centre
    feats.set_scale(np.zeros((3, 2)), 2.0)  # nothing moved at all: ℓ = width · √d
    np.testing.assert_allclose(np.exp(feats.kernel.log_lengthscales), 2.0 * np.sqrt(2))


def test_bad_config_is_named() -> None:
    with pytest.raises(ValueError, match="feature_of"):
        SuccessorFieldConfig.build(feature_of="previous")
    with pytest.raises(ValueError, match="n_features"):
        SuccessorFieldConfig.build(n_features=0)
    with pytest.raises(ValueError, match="feature_scale"):
        SuccessorFieldConfig.build(feature_scale="median")


def test_agent_reset_reward_keeps_psi_and_acts() -> None:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    agent = SuccessorField(env, SuccessorFieldConfig.build(replay_per_step=2, n_step=3), seed=0)
    obs, _ = env.reset(seed=0)
    a = agent.act(obs)
    for t in range(60):
        obs2, r, term, trunc, _ = env.step(a)
        a2 = agent.act(obs2)
        stats = agent.update(obs, a, float(r), obs2, a2, term, term or trunc or t == 29)  # an episode ends at 30
        obs, a = obs2, a2
    assert stats["features"] > 0 and agent.particle_count > 0
    Y = agent.critic.psi.values.copy()
    agent.reset_reward()
    np.testing.assert_array_equal(agent.critic.psi.values, Y)
    assert np.all(np.abs(agent.act(obs, greedy=True)) <= 1.0)


@pytest.mark.parametrize("solver", ["exact", "iterative"])
def test_ard_on_q_values_refits_the_shared_kernel_consistently(solver: str) -> None:
    rng = np.random.default_rng(1)
    cfg = SuccessorFieldConfig.build(n_features=8, feature_scale="fixed", feature_lengthscale=0.8, replay_per_step=0,
                                     ard_every=0,
                                     ard_subset=30, field_solver=solver)
    critic = SuccessorFeatureCritic(2, 1, cfg, rng)
    for _ in range(80):
        s = rng.uniform(-2, 2, 2)
        critic.update(s, rng.uniform(-1, 1, 1), float(np.exp(-s @ s)), s + 0.1, rng.uniform(-1, 1, 1), False, False)
    critic.refit_reward()
    before = critic.psi.kernel.theta.copy()
    lml = critic.fit_hyperparameters()
    assert lml is not None and np.isfinite(lml)
    assert not np.array_equal(before, critic.psi.kernel.theta)
    Z = critic.psi.points
    K = critic.psi.kernel(Z) + critic.psi.noise_variance * np.eye(len(Z))
    exact = np.linalg.solve(K, critic.psi.values)
    if solver == "exact":
        np.testing.assert_allclose(critic.psi.coefficients, exact, atol=1e-8)
    else:  # the residual is recomputed with the new kernel, and bounds the coefficients' error
        R = critic.psi.residual  # type: ignore[attr-defined]
        np.testing.assert_allclose(R, critic.psi.values - K @ critic.psi.coefficients, atol=1e-10)
        error = np.linalg.norm(critic.psi.coefficients - exact, axis=0)
        assert np.all(error <= np.linalg.norm(R, axis=0) / critic.psi.noise_variance + 1e-12)


def test_psi_solvers_and_the_refused_evictions() -> None:
    """ψ is one multi-output field: iterative by default, exact on request; no projection ('project'),
    and no 'loo' for the iterative one (diag P is not kept)."""
    from grl_bench.parts.dynamics_model import MultiOutputField
    from grl_bench.parts.iterative_multi_output import IterativeMultiOutputField

    rng = np.random.default_rng(0)
    assert isinstance(SuccessorFeatureCritic(2, 1, SuccessorFieldConfig.build(), rng).psi, IterativeMultiOutputField)
    exact = SuccessorFeatureCritic(2, 1, SuccessorFieldConfig.build(field_solver="exact", eviction="loo"), rng).psi
    assert type(exact) is MultiOutputField
    with pytest.raises(ValueError, match="critic.eviction='project'"):
        SuccessorFieldConfig.build(eviction="project")
    with pytest.raises(ValueError, match="eviction='loo'.*field_solver='iterative'"):
        SuccessorFieldConfig.build(eviction="loo")
