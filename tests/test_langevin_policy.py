"""LangevinPolicy's issue-12 options (grl_bench/parts/langevin_policy.py): the directed-exploration
bonus and the amortised (elite) chain starts."""

from __future__ import annotations

import numpy as np
import pytest

from agents.continuous_rf_sarsa import ContinuousRFSarsa
from grl_bench.parts.critic import FieldCritic
from grl_bench.parts.langevin_policy import LangevinPolicy, LangevinPolicyConfig

D_S, D_A = 2, 2


def critic_with_a_seen_corner(config: LangevinPolicyConfig) -> tuple[FieldCritic, np.ndarray]:
    """A critic whose particles all sit near θ = (0.6, 0.6) at one state, every value 0, so
    Q⁺ ≡ 0 and only the posterior std tells seen actions from unseen ones."""
    rng = np.random.default_rng(0)
    critic = FieldCritic(D_S, D_A, config, rng)
    phi = np.zeros(D_S)
    for _ in range(30):
        critic.field.insert(np.concatenate([phi, 0.6 + 0.1 * rng.standard_normal(D_A)]), 0.0)
    return critic, phi


def mean_distance_to_the_corner(config: LangevinPolicyConfig, greedy: bool = False) -> float:
    critic, phi = critic_with_a_seen_corner(config)
    policy = LangevinPolicy(critic, config, D_A, -1.0, 1.0)
    rng = np.random.default_rng(1)
    ends = np.concatenate([policy.sample(phi, rng, greedy)[1].final for _ in range(20)])
    return float(np.linalg.norm(ends - 0.6, axis=1).mean())


def test_ucb_bonus_drives_the_training_chains_away_from_seen_actions_and_greedy_ignores_it() -> None:
    base = dict(step_size=0.05, temperature=0.01, langevin_steps=30, n_chains=16, action_lengthscale=0.5)
    plain = mean_distance_to_the_corner(LangevinPolicyConfig(**base))
    bonus = mean_distance_to_the_corner(LangevinPolicyConfig(**base, ucb_bonus=5.0))
    assert bonus > plain + 0.3, (plain, bonus)
    greedy_plain = mean_distance_to_the_corner(LangevinPolicyConfig(**base), greedy=True)
    greedy_bonus = mean_distance_to_the_corner(LangevinPolicyConfig(**base, ucb_bonus=5.0), greedy=True)
    assert greedy_bonus == pytest.approx(greedy_plain, abs=1e-12)


def test_optimistic_energy_is_q_plus_beta_std() -> None:
    critic, phi = critic_with_a_seen_corner(LangevinPolicyConfig())
    theta = np.random.default_rng(2).uniform(-1, 1, (5, D_A))
    q, g = critic.optimistic_value_and_grad_fn(phi, 2.0)(theta)
    Z = np.hstack([np.tile(phi, (5, 1)), theta])
    np.testing.assert_allclose(q, critic.field.value(Z) + 2.0 * np.sqrt(critic.field.posterior_variance(Z)),
                               rtol=1e-10)
    assert g.shape == (5, D_A)


def test_elite_starts_seed_the_next_decision_and_are_forgotten_at_episode_end() -> None:
    cfg = LangevinPolicyConfig(langevin_steps=3, n_chains=6, elite_starts=3)
    critic, phi = critic_with_a_seen_corner(cfg)
    policy = LangevinPolicy(critic, cfg, D_A, -1.0, 1.0)
    rng = np.random.default_rng(3)
    _, first = policy.sample(phi, rng)
    flat_q, flat_pts = first.values.reshape(-1), first.points.reshape(-1, D_A)
    top = flat_pts[np.argsort(flat_q)[::-1][:3]]
    np.testing.assert_array_equal(policy.elites, top)
    _, second = policy.sample(phi, rng)
    np.testing.assert_array_equal(second.points[0, 1:4], top)  # chains 1..E start at the elites
    # greedy decisions neither start from the elites nor replace them
    kept = policy.elites.copy()
    _, greedy = policy.sample(phi, rng, greedy=True)
    assert not np.any(np.all(np.isclose(greedy.points[0][:, None], kept[None]), axis=-1))
    np.testing.assert_array_equal(policy.elites, kept)
    policy.reset()
    assert policy.elites is None and policy.previous is None


def test_agent_checkpoints_its_elites() -> None:
    from grl_bench.envs import make_env

    env = make_env("grl_bench/PointMass-d2-v0")
    agent = ContinuousRFSarsa(env, ContinuousRFSarsa.Config(elite_starts=2, explore_hold_prob=0.0), seed=0)
    obs, _ = env.reset(seed=0)
    agent.act(obs)
    state = agent.state_dict()
    assert state["elites"].shape == (2, env.action_space.shape[0])
    other = ContinuousRFSarsa(env, ContinuousRFSarsa.Config(elite_starts=2, explore_hold_prob=0.0), seed=5)
    other.load_state_dict(state)
    np.testing.assert_array_equal(other.policy.elites, agent.policy.elites)


def test_bad_options_raise_naming_the_value() -> None:
    with pytest.raises(ValueError, match="elite_starts"):
        LangevinPolicyConfig(n_chains=4, elite_starts=4)
    with pytest.raises(ValueError, match="ucb_bonus"):
        LangevinPolicyConfig(ucb_bonus=-1.0)

    class NoStdCritic:
        def value_and_grad_fn(self, phi_s):  # noqa: ANN001, ANN202
            raise AssertionError("not called")

    with pytest.raises(ValueError, match="ucb_bonus=2.0.*NoStdCritic"):
        LangevinPolicy(NoStdCritic(), LangevinPolicyConfig(ucb_bonus=2.0), D_A, -1.0, 1.0)  # type: ignore[arg-type]
