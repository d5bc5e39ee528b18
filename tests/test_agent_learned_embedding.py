"""learned_embedding (Ch. 7a §4): InfoNCE maths, particle re-embedding, opaque primitives, smoke run."""

from __future__ import annotations

import numpy as np
import pytest
from grl_bench.agents.learned_embedding import LearnedEmbedding, LearnedEmbeddingConfig

import grl_bench
from grl_bench.parts.infonce import (
    Adam,
    infonce_loss_and_grad,
    outcome_positives,
    sphere_normalise,
    sphere_normalise_backward,
)

TASK = "grl_bench/PointMass-d2-v0"


def test_infonce_hand_computed_case() -> None:
    # Table e0 = (1, 0), e1 = (0, 1), e2 = (−1, 0); anchor a = 0, positive a⁺ = 1, τ = 1.
    # Inner products with e0: ⟨e0,e0⟩ = 1, ⟨e0,e1⟩ = 0, ⟨e0,e2⟩ = −1.
    # All three candidates: L = −0 + log(e¹ + e⁰ + e⁻¹) = log(1 + e + 1/e) ≈ 1.40761.
    # Anchor left out:      L = −0 + log(e⁰ + e⁻¹)      = log(1 + 1/e)     ≈ 0.31326.
    # Anchor-out gradient: π = (0, 1/(1+e⁻¹), e⁻¹/(1+e⁻¹)) = (0, 0.73106, 0.26894);
    #   as candidates ∂L/∂e_b = (π_b − 1[b=1]) e0 → ∂e1 = (−0.26894, 0), ∂e2 = (0.26894, 0);
    #   as anchor ∂L/∂e0 = π1 e1 + π2 e2 − e1 = (−0.26894, −0.26894).
    E = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    loss_all, _ = infonce_loss_and_grad(E[[0]], np.array([1]), E, 1.0)
    assert loss_all == pytest.approx(np.log(1 + np.e + np.exp(-1)), abs=1e-12)
    assert loss_all == pytest.approx(1.40761, abs=1e-5)
    loss, grad = infonce_loss_and_grad(E[[0]], np.array([1]), E, 1.0, anchor_idx=np.array([0]))
    assert loss == pytest.approx(0.31326, abs=1e-5)
    s = np.exp(-1) / (1 + np.exp(-1))
    np.testing.assert_allclose(grad, [[-s, -s], [-s, 0.0], [s, 0.0]], atol=1e-12)


@pytest.mark.parametrize("with_anchor_idx", [False, True])
def test_infonce_gradient_matches_finite_differences(with_anchor_idx: bool) -> None:
    rng = np.random.default_rng(0)
    E = rng.standard_normal((7, 3))
    anchors = np.array([0, 2, 2, 5, 6])
    positives = np.array([1, 3, 0, 4, 6 if not with_anchor_idx else 1])
    fixed_anchor = E[anchors].copy()
    a_idx = anchors if with_anchor_idx else None

    def loss_of(table: np.ndarray) -> float:
        anchor_emb = table[anchors] if with_anchor_idx else fixed_anchor
        return infonce_loss_and_grad(anchor_emb, positives, table, 0.3, a_idx)[0]

    _, grad = infonce_loss_and_grad(fixed_anchor, positives, E, 0.3, a_idx)
    fd = np.zeros_like(E)
    h = 1e-6
    for i in range(E.shape[0]):
        for j in range(E.shape[1]):
            e = np.zeros_like(E)
            e[i, j] = h
            fd[i, j] = (loss_of(E + e) - loss_of(E - e)) / (2 * h)
    np.testing.assert_allclose(grad, fd, atol=1e-7)


def test_sphere_normalisation_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(1)
    W = rng.standard_normal((5, 3))
    G = rng.standard_normal((5, 3))  # L(f) = Σ G ⊙ f

    def loss_of(w: np.ndarray) -> float:
        return float(np.sum(G * sphere_normalise(w)))

    fd = np.zeros_like(W)
    for i in range(5):
        for j in range(3):
            e = np.zeros_like(W)
            e[i, j] = 1e-6
            fd[i, j] = (loss_of(W + e) - loss_of(W - e)) / 2e-6
    np.testing.assert_allclose(sphere_normalise_backward(W, G), fd, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(sphere_normalise(W), axis=1), 1.0)


def test_adam_descends_a_quadratic() -> None:
    opt = Adam((2,), lr=0.1)
    x = np.array([3.0, -2.0])
    for _ in range(300):
        x = opt.step(x, 2 * x)
    assert np.linalg.norm(x) < 0.05


def test_outcome_positive_is_the_nearest_outcome_of_another_primitive_at_similar_states() -> None:
    # Two state clusters far apart. Near s = 0: primitive 0 → Δ = (1, 0), 1 → (0.9, 0.1), 2 → (−1, 0).
    # Near s = 100: primitive 0 → (−1, 0), 1 → (1, 0), 2 → (−0.95, 0). Anchors: transitions of primitive 0.
    states = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [100.0, 0.0], [100.1, 0.0], [100.0, 0.1]])
    prims = np.array([0, 1, 2, 0, 1, 2])
    outcomes = np.array([[1.0, 0.0], [0.9, 0.1], [-1.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [-0.95, 0.0]])
    pos, valid = outcome_positives(states, prims, outcomes, np.array([0, 3]), neighbours=2)
    np.testing.assert_array_equal(pos, [1, 2])
    assert valid.all()
    _, valid = outcome_positives(states[:1], prims[:1], outcomes[:1], np.array([0]), neighbours=2)
    assert not valid.any()


def _drive_synthetic(agent: LearnedEmbedding, decisions: int, rng: np.random.Generator,
                     check: bool) -> None:
    """Feed updates whose observation encodes the primitive: obs[0] = 10·a (ground truth of a label)."""
    n = agent.n_primitives
    scale = agent.info.obs_scale
    for _ in range(decisions):
        a, a2 = int(rng.integers(n)), int(rng.integers(n))
        obs = rng.normal(0.0, 1.0, agent.obs_dim) * scale
        obs[0] = 10.0 * a * scale[0]
        next_obs = obs + rng.normal(0.0, 0.5, agent.obs_dim) * scale
        next_obs[0] = 10.0 * a2 * scale[0]
        agent.update(obs, agent.info.primitives.execute(a), float(rng.random()), next_obs,
                     agent.info.primitives.execute(a2), False, bool(rng.random() < 0.05))
        if check:
            f = agent.field
            Z = f.memory.Z
            truth = np.rint(Z[:, 0] / 10.0).astype(int)  # φ(s)[0] = 10·a
            np.testing.assert_array_equal(agent.particle_primitives, truth)
            np.testing.assert_array_equal(Z[:, f.action_dims], agent.embedding[agent.particle_primitives])
            r = agent.critic.replay
            assert r is not None
            for z in (r.z[: r.size], r.z_next[: r.size]):
                np.testing.assert_array_equal(z[:, agent.obs_dim:], agent.embedding[np.rint(z[:, 0] / 10).astype(int)])


@pytest.mark.parametrize(("solver", "eviction"), [("exact", "lru"), ("exact", "loo"), ("iterative", "redundant"),
                                                  ("iterative", "project")])
def test_particles_stay_on_the_embedding_of_their_primitive(solver: str, eviction: str) -> None:
    """Every field and eviction rule moves a particle's primitive (its memory tag) with it."""
    env = grl_bench.make_env(TASK)
    cfg = LearnedEmbeddingConfig.build(capacity=40, tau=0.95, tau_rule="fixed", eviction=eviction,
                                       field_solver=solver, embed_every=7, embed_steps=3, embed_batch=16,
                                       outcome_capacity=64, replay_per_step=2, replay_capacity=50, n_step=3,
                                       ard_every=0)
    agent = LearnedEmbedding(env, cfg, seed=3)
    before = agent.embedding.copy()
    _drive_synthetic(agent, 300, np.random.default_rng(0), check=True)
    assert agent.particle_count == 40  # full: many evictions happened
    assert agent.critic.inserts > 100
    assert not np.allclose(agent.embedding, before)  # the embedding moved
    # the field's α (exact) or its residual (iterative) is that of the re-embedded points
    f = agent.field
    if solver == "exact":
        alpha = f.alpha.copy()
        f.refactor()
        np.testing.assert_allclose(f.alpha, alpha, atol=1e-8)
    else:
        dense = f.memory.q - f.prior_mean - (f.kernel(f.memory.Z) + f.noise_variance * np.eye(f.size)) @ f.alpha
        np.testing.assert_allclose(f.residual, dense, atol=1e-8)


def test_acts_only_with_primitive_vectors_and_embeds_on_the_sphere() -> None:
    env = grl_bench.make_env(TASK)
    agent = LearnedEmbedding(env, LearnedEmbeddingConfig.build(embed_every=20, embed_steps=5), seed=0)
    prims = np.array([agent.info.primitives.execute(i) for i in range(agent.n_primitives)])
    obs, _ = env.reset(seed=0)
    action = agent.act(obs)
    for t in range(200):
        next_obs, r, term, trunc, _ = env.step(action)
        next_action = agent.act(next_obs)
        agent.update(obs, action, float(r), next_obs, next_action, bool(term), bool(term or trunc))
        for a in (action, next_action, agent.act(next_obs, greedy=True)):
            assert np.any(np.all(prims == a, axis=1)), f"step {t}: {a} is not a primitive"
        obs, action = next_obs, next_action
    np.testing.assert_allclose(np.linalg.norm(agent.embedding, axis=1), 1.0)
    assert np.isfinite(agent.last_loss)
    with pytest.raises(ValueError, match="not one of the task's"):
        agent.update(obs, np.full(agent.action_dim, 0.123), 0.0, obs, action, False)


def test_config_validation_names_the_bad_value() -> None:
    with pytest.raises(ValueError, match="embedding_dim=0"):
        LearnedEmbeddingConfig.build(embedding_dim=0)
    with pytest.raises(ValueError, match="infonce_temperature"):
        LearnedEmbeddingConfig.build(infonce_temperature=0.0)


def test_save_load_continue_across_embedding_updates(tmp_path) -> None:  # noqa: ANN001
    cfg = LearnedEmbeddingConfig.build(embed_every=9, embed_steps=4, replay_per_step=2, ard_every=40)
    env_a, env_b = grl_bench.make_env(TASK), grl_bench.make_env(TASK)
    agent = LearnedEmbedding(env_a, cfg, seed=5)

    def drive(ag: LearnedEmbedding, env: object, obs: np.ndarray, action: np.ndarray, n: int) -> list[np.ndarray]:
        out = []
        for _ in range(n):
            next_obs, r, *_ = env.step(action)  # type: ignore[attr-defined]
            next_action = ag.act(next_obs)
            ag.update(obs, action, float(r), next_obs, next_action, False, False)
            out.append(next_action)
            obs, action = next_obs, next_action
        return out

    obs, _ = env_a.reset(seed=1)
    action = agent.act(obs)
    drive(agent, env_a, obs, action, 50)
    agent.save(tmp_path / "a.pkl")
    restored = LearnedEmbedding(env_b, cfg, seed=123)
    restored.load(tmp_path / "a.pkl")
    obs_a, _ = env_a.reset(seed=2)
    obs_b, _ = env_b.reset(seed=2)
    cont_a = drive(agent, env_a, obs_a, agent.act(obs_a), 40)
    cont_b = drive(restored, env_b, obs_b, restored.act(obs_b), 40)
    for x, y in zip(cont_a, cont_b, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(agent.embedding, restored.embedding)
