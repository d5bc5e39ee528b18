"""LangevinPolicy's issue-12 options (grl_bench/parts/langevin_policy.py): the directed-exploration
bonus and the amortised (elite) chain starts."""

from __future__ import annotations

import numpy as np
import pytest
from grl_bench.agents.continuous_rf_sarsa import ContinuousRFSarsa

from grl_bench.parts.critic import FieldCritic
from grl_bench.parts.langevin_policy import LangevinAgentConfig, LangevinPolicy

D_S, D_A = 2, 2


def critic_with_a_seen_corner(config: LangevinAgentConfig) -> tuple[FieldCritic, np.ndarray]:
    """A critic whose particles all sit near θ = (0.6, 0.6) at one state, every value 0, so
    Q⁺ ≡ 0 and only the posterior std tells seen actions from unseen ones."""
    rng = np.random.default_rng(0)
    critic = FieldCritic(D_S, D_A, config.critic, rng)
    phi = np.zeros(D_S)
    for _ in range(30):
        critic.field.insert(np.concatenate([phi, 0.6 + 0.1 * rng.standard_normal(D_A)]), 0.0)
    return critic, phi


def mean_distance_to_the_corner(config: LangevinAgentConfig, greedy: bool = False) -> float:
    critic, phi = critic_with_a_seen_corner(config)
    policy = LangevinPolicy(critic, config.langevin, D_A, -1.0, 1.0)
    rng = np.random.default_rng(1)
    ends = np.concatenate([policy.sample(phi, rng, greedy)[1].final for _ in range(20)])
    return float(np.linalg.norm(ends - 0.6, axis=1).mean())


def test_ucb_bonus_drives_the_training_chains_away_from_seen_actions_and_greedy_ignores_it() -> None:
    base = dict(step_size=0.05, temperature=0.01, langevin_steps=30, n_chains=16, action_lengthscale=0.5)
    plain = mean_distance_to_the_corner(LangevinAgentConfig.build(**base))
    bonus = mean_distance_to_the_corner(LangevinAgentConfig.build(**base, ucb_bonus=5.0))
    assert bonus > plain + 0.3, (plain, bonus)
    greedy_plain = mean_distance_to_the_corner(LangevinAgentConfig.build(**base), greedy=True)
    greedy_bonus = mean_distance_to_the_corner(LangevinAgentConfig.build(**base, ucb_bonus=5.0), greedy=True)
    assert greedy_bonus == pytest.approx(greedy_plain, abs=1e-12)


def test_optimistic_energy_is_q_plus_beta_std() -> None:
    critic, phi = critic_with_a_seen_corner(LangevinAgentConfig.build())
    theta = np.random.default_rng(2).uniform(-1, 1, (5, D_A))
    q, g = critic.optimistic_value_and_grad_fn(phi, 2.0)(theta)
    Z = np.hstack([np.tile(phi, (5, 1)), theta])
    np.testing.assert_allclose(q, critic.field.value(Z) + 2.0 * np.sqrt(critic.field.posterior_variance(Z)),
                               rtol=1e-10)
    assert g.shape == (5, D_A)


def test_elite_starts_seed_the_next_decision_and_are_forgotten_at_episode_end() -> None:
    cfg = LangevinAgentConfig.build(langevin_steps=3, n_chains=6, elite_starts=3)
    critic, phi = critic_with_a_seen_corner(cfg)
    policy = LangevinPolicy(critic, cfg.langevin, D_A, -1.0, 1.0)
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
    agent = ContinuousRFSarsa(env, ContinuousRFSarsa.Config.build(elite_starts=2, explore_hold_prob=0.0), seed=0)
    obs, _ = env.reset(seed=0)
    agent.act(obs)
    state = agent.state_dict()
    assert state["elites"].shape == (2, env.action_space.shape[0])
    other = ContinuousRFSarsa(env, ContinuousRFSarsa.Config.build(elite_starts=2, explore_hold_prob=0.0), seed=5)
    other.load_state_dict(state)
    np.testing.assert_array_equal(other.policy.elites, agent.policy.elites)


def test_bad_options_raise_naming_the_value() -> None:
    with pytest.raises(ValueError, match="elite_starts"):
        LangevinAgentConfig.build(n_chains=4, elite_starts=4)
    with pytest.raises(ValueError, match="ucb_bonus"):
        LangevinAgentConfig.build(ucb_bonus=-1.0)

    class NoStdCritic:
        def value_and_grad_fn(self, phi_s):  # noqa: ANN001, ANN202
            raise AssertionError("not called")

    with pytest.raises(ValueError, match="ucb_bonus=2.0.*NoStdCritic"):
        LangevinPolicy(NoStdCritic(), LangevinAgentConfig.build(ucb_bonus=2.0).langevin, D_A, -1.0, 1.0)  # type: ignore[arg-type]


class QuadraticCritic:
    """A stand-in critic with energy Q⁺(θ) = −scale·‖θ − θ*‖² at every state."""

    def __init__(self, scale: float, target: np.ndarray) -> None:
        self.scale, self.target = scale, target

    def value_and_grad_fn(self, phi_s: np.ndarray, dtype: type = np.float64):  # noqa: ANN201
        def f(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            diff = theta - self.target
            return -self.scale * (diff ** 2).sum(-1), -2.0 * self.scale * diff
        return f


def chain_ends(config: LangevinAgentConfig, scale: float, greedy: bool = False, d: int = 8) -> np.ndarray:
    policy = LangevinPolicy(QuadraticCritic(scale, np.full(d, 0.5)), config.langevin, d, -1.0, 1.0)  # type: ignore[arg-type]
    rng = np.random.default_rng(4)
    return np.concatenate([policy.sample(np.zeros(2), rng, greedy)[1].final for _ in range(10)])


def test_spread_scaled_keeps_the_noise_and_sets_lambda_to_kappa_times_the_spread() -> None:
    from grl_bench.field.langevin import LangevinSampler
    from grl_bench.parts.langevin_policy import spread_scaled

    base = LangevinSampler(step_size=0.01, temperature=0.1)
    values = np.array([0.0, 0.02, 0.05, 0.1])
    scaled = spread_scaled(base, 0.5, values, reference_temperature=0.1)
    assert scaled.temperature == pytest.approx(0.5 * np.std(values))
    assert scaled.step_size * scaled.temperature == pytest.approx(base.step_size * base.temperature)
    greedy = spread_scaled(LangevinSampler(step_size=0.01, temperature=0.01), 0.5, values, reference_temperature=0.1)
    assert greedy.temperature == pytest.approx(0.1 * scaled.temperature)  # the greedy fraction is kept
    assert spread_scaled(base, 0.5, np.zeros(4), 0.1) is base  # a flat energy keeps λ and ε


def test_temperature_spread_makes_the_chains_blind_to_the_fields_scale() -> None:
    cfg = LangevinAgentConfig.build(temperature_spread=0.3, langevin_steps=5)
    np.testing.assert_allclose(chain_ends(cfg, 0.01), chain_ends(cfg, 3.0), rtol=1e-9, atol=1e-12)
    fixed = LangevinAgentConfig.build(langevin_steps=5)
    assert not np.allclose(chain_ends(fixed, 0.01), chain_ends(fixed, 3.0))


def test_temperature_spread_concentrates_the_chains_on_a_flat_field_at_d8() -> None:
    """The d_a = 8 regime of the drift diagnosis: Q⁺ varies by about λ over the box, so with the
    fixed λ π is nearly uniform and the chains stay as far from the optimum as their starts; with
    κ = 0.2, π has sd ≈ 0.33 a dim around θ*, and chains of a few mixing times (≈ 1/(ελ·2·4.7)
    ≈ 100 steps) approach it."""
    d, scale = 8, 0.1 / (8 * 1.5 ** 2)  # spread of Q⁺ over the box ≈ λ = 0.1
    fixed = LangevinAgentConfig.build(langevin_steps=300)
    spread = LangevinAgentConfig.build(langevin_steps=300, temperature_spread=0.2)
    dist_fixed = np.linalg.norm(chain_ends(fixed, scale, d=d) - 0.5, axis=1).mean()
    dist_spread = np.linalg.norm(chain_ends(spread, scale, d=d) - 0.5, axis=1).mean()
    start = np.linalg.norm(np.random.default_rng(0).uniform(-1, 1, (1000, d)) - 0.5, axis=1).mean()
    assert dist_fixed > 0.9 * start, (dist_fixed, start)
    assert dist_spread < 0.6 * dist_fixed, (dist_spread, dist_fixed)


def test_temperature_spread_is_refused_where_it_would_bias_the_score() -> None:
    from grl_bench.agents.field_policy_gradient import FieldPolicyGradientConfig

    with pytest.raises(ValueError, match="temperature_spread=-0.1"):
        LangevinAgentConfig.build(temperature_spread=-0.1)
    with pytest.raises(ValueError, match="temperature_spread=0.5 in FieldPolicyGradientConfig"):
        FieldPolicyGradientConfig.build(temperature_spread=0.5)
    with pytest.raises(ValueError, match="ucb_bonus=1.0 in FieldPolicyGradientConfig"):
        FieldPolicyGradientConfig.build(ucb_bonus=1.0)


@pytest.mark.parametrize(("scale", "sign"), [(1.0, 1), (-1.0, -1)])
def test_the_default_agents_chains_climb_a_real_field_and_the_reversed_drift_descends(scale: float,
                                                                                       sign: int) -> None:
    """continuous_rf_sarsa at its (tuned) defaults, on a field with one high corner: the Langevin chains
    end higher on Q⁺ than they start, and lower with the drift reversed. This is the regression check
    of the drift's sign on the real field (the smoke suite's reversed-gradient ordering was dropped:
    at its 8k env steps the tuned agent's two variants differ by less than their seeds do)."""
    import grl_bench

    agent = ContinuousRFSarsa(grl_bench.make_env("grl_bench/PointMass-d2-v0"),
                              ContinuousRFSarsa.Config.build(gradient_scale=scale, explore_hold_prob=0.0), seed=0)
    critic, phi = agent.critic, np.zeros(agent.obs_dim)
    rng = np.random.default_rng(0)
    for _ in range(60):  # Q⁺ rises toward the action corner (0.8, 0.8)
        theta = rng.uniform(-1, 1, 2)
        critic.field.insert(np.concatenate([phi, theta]), float(-np.linalg.norm(theta - 0.8)))
    critic.field.settle()
    chain = agent.policy.sample(phi, rng)[1]
    climb = float(chain.values[-1].mean() - chain.values[0].mean())
    assert sign * climb > 0.05, climb
