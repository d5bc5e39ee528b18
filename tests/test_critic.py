"""The particle critic's replay (grl_bench/parts/critic.py): vectorised n-step targets against the plain loop."""

from __future__ import annotations

import numpy as np
import pytest

from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.parts.replay import TransitionReplay


def loop_targets(rep: TransitionReplay, idx: np.ndarray, field: ReinforcementField, gamma: float,
                 n: int) -> np.ndarray:
    """The definition, one transition and one step at a time."""
    newest = (rep.head - 1) % rep.capacity
    out = np.zeros(len(idx))
    for b, j in enumerate(idx):
        G = 0.0
        for k in range(n):
            i = (j + k) % rep.capacity
            G += gamma**k * rep.r[i]
            if rep.terminal[i]:
                break
            if rep.boundary[i] or k == n - 1 or i == newest:
                G += gamma ** (k + 1) * float(field.value(rep.z_next[i])[0])
                break
        out[b] = G
    return out


@pytest.mark.parametrize("filled", [7, 23, 61])  # part full, exactly wrapped once, wrapped twice
@pytest.mark.parametrize("n", [1, 3, 8])
def test_vectorised_nstep_targets_equal_the_loop(filled: int, n: int) -> None:
    rng = np.random.default_rng(filled * 10 + n)
    d = 3
    field = ReinforcementField(ARDRBFKernel.from_lengthscales(np.full(d, 0.7), 2.0), 1, capacity=20)
    for _ in range(15):
        field.insert(rng.uniform(-1, 1, d), float(rng.normal()))
    rep = TransitionReplay(capacity=23, dim=d)
    for _ in range(filled):
        u = rng.random()
        rep.add(rng.uniform(-1, 1, d), float(rng.normal()), rng.uniform(-1, 1, d), terminal=u < 0.1,
                boundary=u > 0.8)
    stored = (rep.head - rep.size + rng.integers(0, rep.size, size=40)) % rep.capacity
    Z, G = rep.nstep_targets(stored, field, 0.9, n)
    np.testing.assert_array_equal(Z, rep.z[stored])
    np.testing.assert_allclose(G, loop_targets(rep, stored, field, 0.9, n), rtol=1e-12, atol=1e-12)
    assert rep.terminal.any() and rep.boundary.any()


def test_lengthscale_rules() -> None:
    from grl_bench.parts.critic import FieldConfig, FieldCritic, kernel_lengthscales

    fixed = kernel_lengthscales(FieldConfig(lengthscale_rule="fixed"), 16, 8)
    np.testing.assert_array_equal(fixed, np.r_[np.full(16, 1.0), np.full(8, 0.5)])
    rule = kernel_lengthscales(FieldConfig(lengthscale_rule="sqrt_dim"), 16, 8)
    np.testing.assert_allclose(rule, np.r_[np.full(16, 4.0), np.full(8, 0.5 * np.sqrt(8))])
    # the point of the rule: two uniform random actions keep the same expected scaled distance
    rng = np.random.default_rng(0)
    for d_a in (2, 8, 32):
        ls = kernel_lengthscales(FieldConfig(lengthscale_rule="sqrt_dim"), 4, d_a)[4:]
        x, y = rng.uniform(-1, 1, (2, 20000, d_a))
        assert np.mean(np.sum(((x - y) / ls) ** 2, 1)) == pytest.approx((2 / 3) / 0.25, rel=0.05)  # E Δ² = 2/3 per dim
    critic = FieldCritic(3, 2, FieldConfig(lengthscale_rule="sqrt_dim", state_lengthscale=2.0),
                         np.random.default_rng(0))
    np.testing.assert_allclose(critic.field.kernel.lengthscales, [2 * np.sqrt(3)] * 3 + [0.5 * np.sqrt(2)] * 2)
    # the default 'data' rule starts as sqrt_dim, before the first rescale from the visited states
    np.testing.assert_array_equal(kernel_lengthscales(FieldConfig(), 16, 8), rule)
    with pytest.raises(ValueError, match="lengthscale_rule='sqrt'.*'data', 'data_per_dim', 'fixed', 'sqrt_dim'"):
        FieldConfig(lengthscale_rule="sqrt")


def test_sqrt_rest_keeps_the_reward_dims_and_widens_the_rest() -> None:
    from grl_bench.parts.critic import FieldConfig, kernel_lengthscales

    cfg = FieldConfig(lengthscale_rule="sqrt_rest", state_lengthscale=1.5)
    ls = kernel_lengthscales(cfg, 8, 2, reward_dims=(6, 7))
    np.testing.assert_allclose(ls, [1.5 * np.sqrt(6)] * 6 + [1.5, 1.5] + [0.5 * np.sqrt(2)] * 2)
    # no reward dims marked: the same as sqrt_dim
    np.testing.assert_array_equal(kernel_lengthscales(cfg, 8, 2),
                                  kernel_lengthscales(FieldConfig(lengthscale_rule="sqrt_dim", state_lengthscale=1.5),
                                                      8, 2))
    # the other rules ignore the marks
    np.testing.assert_array_equal(kernel_lengthscales(FieldConfig(), 8, 2, (6, 7)),
                                  kernel_lengthscales(FieldConfig(), 8, 2))
    with pytest.raises(ValueError, match=r"reward_dims \[8\].*0\.\.7"):
        kernel_lengthscales(cfg, 8, 2, reward_dims=(7, 8))


def test_the_reacher_marks_target_minus_fingertip_and_the_agents_use_it() -> None:
    from grl_bench.agents.rkhs_actor_critic import RKHSActorCritic

    from grl_bench.envs import make_env, task_info

    env = make_env("grl_bench/Reacher-2link-v0")
    assert task_info(env).reward_dims == (6, 7)
    agent = RKHSActorCritic(env, RKHSActorCritic.Config.build(lengthscale_rule="sqrt_rest"), seed=0)
    np.testing.assert_allclose(agent.critic.field.kernel.lengthscales[:8], [np.sqrt(6)] * 6 + [1.0, 1.0])


def test_memory_horizon_is_the_age_of_the_oldest_particle() -> None:
    from grl_bench.parts.critic import FieldConfig, FieldCritic

    # τ = 1: every update inserts
    cfg = FieldConfig(capacity=5, tau=1.0, tau_rule="fixed", eviction="lru", replay_per_step=0)
    critic = FieldCritic(1, 1, cfg, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    horizons = []
    for _ in range(12):
        s, s2 = rng.normal(size=1), rng.normal(size=1)
        st = critic.update(s, rng.uniform(-1, 1, 1), 0.5, s2, rng.uniform(-1, 1, 1), False, False)
        horizons.append(st["memory_horizon"])
    # a FIFO of 5 (LRU with no associations): once full the memory spans the last 5 decisions
    assert horizons[:5] == [1.0, 2.0, 3.0, 4.0, 5.0] and set(horizons[5:]) == {5.0}
    assert critic.field.size == 5


def test_the_novelty_reward_is_beta_far_from_the_memory_and_zero_on_a_particle() -> None:
    """critic.novelty_reward=β: the decision's reward gains β(1 − max association); a point the memory
    holds gains nothing, an empty memory gives β; agents without FieldCritic's TD refuse it."""
    from grl_bench.agents.field_policy_gradient import FieldPolicyGradientConfig
    from grl_bench.agents.successor_field import SuccessorFieldConfig

    from grl_bench.parts.critic import FieldConfig, FieldCritic

    cfg = FieldConfig(novelty_reward=0.5, tau=1.0, tau_rule="fixed", replay_per_step=0, clip_targets=False)
    critic = FieldCritic(1, 1, cfg, np.random.default_rng(0))
    z = np.array([0.2, -0.3])
    assert critic.novelty_reward(z) == 0.5
    critic.update(z[:1], z[1:], 0.0, z[:1], z[1:], True, True)  # terminal: the target is the reward alone
    assert critic.field.memory.q[0] == pytest.approx(0.5)  # inserted with r + β
    assert critic.novelty_reward(z) == pytest.approx(0.0, abs=1e-12)
    far = np.array([5.0, 0.9])
    assert 0.49 < critic.novelty_reward(far) <= 0.5
    assert FieldCritic(1, 1, FieldConfig(), np.random.default_rng(0)).novelty_reward(far) == 0.0
    for cls in (SuccessorFieldConfig, FieldPolicyGradientConfig):
        with pytest.raises(ValueError, match="critic.novelty_reward=0.5"):
            cls.build(novelty_reward=0.5)
