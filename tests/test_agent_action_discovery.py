"""action_discovery (Ch. 7a §5): k-means discovery, the choice of k, the schedule, smoke run."""

from __future__ import annotations

import numpy as np
import pytest
from grl_bench.agents.action_discovery import ActionDiscovery, ActionDiscoveryConfig
from grl_bench.agents.rf_sarsa import RFSarsa

import grl_bench
from grl_bench.parts.discovery import choose_k, discover_actions, kmeans, pham_alphas
from grl_bench.parts.policies import boltzmann_choice, boltzmann_probabilities

TASK = "grl_bench/PointMass-d2-v0"


def _clusters(rng: np.random.Generator, k: int, d: int, std: float = 0.03, per: int = 40) -> np.ndarray:
    """k tight clusters whose centres are at least 0.4 apart, inside [−0.8, 0.8]^d."""
    while True:
        c = rng.uniform(-0.8, 0.8, (k, d))
        gaps = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(k) * 10
        if gaps.min() > 0.4:
            break
    return np.concatenate([ci + std * rng.standard_normal((per, d)) for ci in c])


@pytest.mark.parametrize("d", [2, 4, 8])
@pytest.mark.parametrize("k", [2, 3, 5, 8])
def test_choose_k_recovers_well_separated_clusters(k: int, d: int) -> None:
    rng = np.random.default_rng(10 * k + d)
    assert choose_k(_clusters(rng, k, d), 12, rng) == k


def test_choose_k_without_structure_covers_with_k_max() -> None:
    rng = np.random.default_rng(0)
    assert choose_k(rng.uniform(-1, 1, (500, 2)), 9, rng) == 9
    assert choose_k(rng.uniform(-1, 1, (3, 2)), 9, rng) <= 3  # never more than the points


def test_pham_alphas() -> None:
    # α_2 = 1 − 3/(4·2) = 0.625; α_3 = 0.625 + 0.375/6 = 0.6875.
    np.testing.assert_allclose(pham_alphas(3, 2), [1.0, 0.625, 0.6875])


def test_discovered_centres_lie_in_the_box_and_match_the_clusters() -> None:
    rng = np.random.default_rng(0)
    X = _clusters(rng, 4, 3)
    centres = discover_actions(X, 4, rng, -1.0, 1.0)
    assert centres.shape == (4, 3)
    for c in centres:  # each centre is the mean of one cluster
        assert np.min(np.linalg.norm(X - c, axis=1)) < 0.1
    # points beyond the box and more clusters than distinct points: clipped, empty ones dropped
    Y = np.array([[1.5, -2.0], [1.5, -2.0], [0.0, 0.0], [0.0, 0.0]])
    c = discover_actions(Y, 4, np.random.default_rng(1), -1.0, 1.0)
    assert 1 <= len(c) <= 4 and np.all((c >= -1.0) & (c <= 1.0))
    assert {tuple(x) for x in np.round(c, 9)} == {(1.0, -1.0), (0.0, 0.0)}


def test_kmeans_is_reproducible_from_the_generator() -> None:
    X = np.random.default_rng(0).uniform(-1, 1, (200, 2))
    a, sa = kmeans(X, 5, np.random.default_rng(3))
    b, sb = kmeans(X, 5, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert sa == sb


def test_boltzmann_choice_rules() -> None:
    q = np.array([0.0, 1.0, 0.5])
    assert boltzmann_choice(q, 0.1, 0.0, np.random.default_rng(0), greedy=True) == 1
    np.testing.assert_allclose(boltzmann_probabilities(q, 1.0), np.exp(q) / np.exp(q).sum())
    rng = np.random.default_rng(0)
    draws = np.bincount([boltzmann_choice(q, 1.0, 0.0, rng) for _ in range(4000)], minlength=3) / 4000
    np.testing.assert_allclose(draws, boltzmann_probabilities(q, 1.0), atol=0.03)
    rng = np.random.default_rng(0)
    draws = np.bincount([boltzmann_choice(q, 1e-3, 1.0, rng) for _ in range(3000)], minlength=3) / 3000
    np.testing.assert_allclose(draws, 1 / 3, atol=0.04)  # ε = 1: uniform


def test_rf_sarsa_still_acts_as_before_through_the_shared_helper() -> None:
    env = grl_bench.make_env(TASK)
    agent = RFSarsa(env, seed=4)
    obs, _ = env.reset(seed=0)
    agent.critic.field.insert(np.concatenate([agent.features(obs), agent.actions[2]]), 3.0)
    q = agent.action_values(obs)
    old = np.random.default_rng()
    old.bit_generator.state = agent.rng.bit_generator.state
    cfg = agent.config
    for _ in range(200):  # the inline rule rf_sarsa had before the helper, on a twin generator
        if old.random() < cfg.epsilon:
            expected = agent.actions[old.integers(len(agent.actions))]
        else:
            p = np.exp((q - q.max()) / cfg.temperature)
            expected = agent.actions[old.choice(len(agent.actions), p=p / p.sum())]
        np.testing.assert_array_equal(agent.act(obs), expected)
    np.testing.assert_array_equal(agent.act(obs, greedy=True), agent.actions[int(np.argmax(q))])


def _drive(agent: ActionDiscovery, env: object, episodes: int, steps_per_episode: int) -> list[np.ndarray]:
    """Short episodes (``steps_per_episode`` decisions each) in the runner's SARSA order."""
    actions = []
    for _ in range(episodes):
        obs, _ = env.reset(seed=len(actions))  # type: ignore[attr-defined]
        action = agent.act(obs)
        for t in range(steps_per_episode):
            next_obs, r, term, trunc, _ = env.step(action)  # type: ignore[attr-defined]
            next_action = agent.act(next_obs)
            end = t == steps_per_episode - 1
            agent.update(obs, action, float(r), next_obs, next_action, bool(term), end)
            actions.append(np.array(next_action))
            obs, action = next_obs, next_action
        agent.end_episode()
    return actions


def test_reclustering_happens_exactly_on_schedule() -> None:
    env = grl_bench.make_env(TASK)
    cfg = ActionDiscoveryConfig.build(explore_episodes=3, recluster_every=4, k_max=6, replay_per_step=1, ard_every=0)
    agent = ActionDiscovery(env, cfg, seed=0)
    sets = {}
    for e in range(1, 17):
        _drive(agent, env, 1, 12)
        assert agent.episodes == e
        assert (agent.actions is None) == (e < 3)
        if agent.cluster_episodes and agent.cluster_episodes[-1] == e:
            sets[e] = agent.actions.copy()
    assert agent.cluster_episodes == [3, 7, 11, 15]
    assert sorted(sets) == [3, 7, 11, 15]
    assert [agent.is_cluster_episode(e) for e in range(1, 9)] == [False, False, True, False, False, False, True,
                                                                    False]


def test_discrete_phase_acts_only_with_discovered_centres_in_the_box() -> None:
    env = grl_bench.make_env(TASK)
    cfg = ActionDiscoveryConfig.build(explore_episodes=1, recluster_every=100, discrete_hold_prob=0.0, ard_every=0)
    agent = ActionDiscovery(env, cfg, seed=1)
    _drive(agent, env, 1, 40)
    assert agent.actions is not None
    A = agent.actions
    assert np.all((A >= agent.info.action_low) & (A <= agent.info.action_high))
    assert 1 <= len(A) <= cfg.k_max
    for a in _drive(agent, env, 1, 30):
        assert np.any(np.all(A == a, axis=1))
    obs, _ = env.reset(seed=0)
    assert np.any(np.all(A == agent.act(obs, greedy=True), axis=1))


def test_fixed_number_of_actions() -> None:
    env = grl_bench.make_env(TASK)
    agent = ActionDiscovery(env, ActionDiscoveryConfig.build(explore_episodes=1, n_actions=3, ard_every=0), seed=2)
    _drive(agent, env, 1, 40)
    assert agent.actions is not None and 1 <= len(agent.actions) <= 3


def test_config_validation_names_the_bad_value() -> None:
    with pytest.raises(ValueError, match="explore_episodes=0"):
        ActionDiscoveryConfig.build(explore_episodes=0)
    with pytest.raises(ValueError, match="set_epsilon"):
        ActionDiscoveryConfig.build(set_epsilon=1.5)


def test_save_load_continue_in_the_discrete_phase(tmp_path) -> None:  # noqa: ANN001
    cfg = ActionDiscoveryConfig.build(explore_episodes=1, recluster_every=1, replay_per_step=2, ard_every=25)
    env_a, env_b = grl_bench.make_env(TASK), grl_bench.make_env(TASK)
    agent = ActionDiscovery(env_a, cfg, seed=5)
    _drive(agent, env_a, 2, 30)
    assert agent.actions is not None
    agent.save(tmp_path / "a.pkl")
    restored = ActionDiscovery(env_b, cfg, seed=99)
    restored.load(tmp_path / "a.pkl")
    cont_a = _drive(agent, env_a, 3, 30)
    cont_b = _drive(restored, env_b, 3, 30)
    for x, y in zip(cont_a, cont_b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert agent.cluster_episodes == restored.cluster_episodes == [1, 2, 3, 4, 5]
