"""RF-Q-learning (agents/rf_q_learning.py) and the field maximiser (grl_bench/field/maximise.py).

The maximiser is checked against a dense grid search on a 2-D action field whose maximiser is
known (one dominant particle among weaker bumps and a dip), for both step rules, batched and
per-problem, with the maximum on the box boundary, and from a start that plain ascent cannot
leave (several starts are what finds the global maximum).
"""

from __future__ import annotations

import numpy as np
import pytest
from grl_bench.agents.rf_q_learning import RFQLearning, RFQLearningConfig

import grl_bench
from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.langevin import ValueAndGrad
from grl_bench.field.maximise import batched_value_and_grad, best_per_problem, maximise_field, maximise_field_batch

STATE = 0.2
DOMINANT = np.array([0.4, -0.3])
GRID = np.linspace(-1.0, 1.0, 401)


def make_field(particles: list[tuple[float, float, float, float]], action_ls: float = 0.35) -> ReinforcementField:
    """Particles (s, θ_0, θ_1, q) in a field with d_s = 1, d_a = 2."""
    f = ReinforcementField(ARDRBFKernel.from_lengthscales([0.5, action_ls, action_ls], 1.0), state_dim=1,
                           capacity=len(particles), noise_variance=0.1)
    for s, t0, t1, q in particles:
        f.insert([s, t0, t1], q)
    return f


FIELD = make_field([(STATE, *DOMINANT, 3.0), (STATE, -0.6, 0.5, 1.0), (STATE, 0.7, 0.7, 0.8),
                    (STATE, -0.2, -0.8, -0.5)])


def vg_at(field: ReinforcementField, s: float = STATE) -> ValueAndGrad:
    """θ (C, 2) → (Q⁺, ∇_θ Q⁺) at state s."""
    return lambda th: field.value_and_action_gradient(np.column_stack([np.full(th.shape[0], s), th]))


def grid_max(field: ReinforcementField, s: float = STATE) -> tuple[np.ndarray, float]:
    T0, T1 = np.meshgrid(GRID, GRID, indexing="ij")
    th = np.column_stack([T0.ravel(), T1.ravel()])
    q = field.value(np.column_stack([np.full(th.shape[0], s), th]))
    k = int(np.argmax(q))
    return th[k], float(q[k])


@pytest.mark.parametrize("backtracking, step_size, steps", [(True, 0.5, 60), (False, 0.01, 300)])
def test_max_matches_a_dense_grid_search(backtracking: bool, step_size: float, steps: int) -> None:
    starts = np.random.default_rng(0).uniform(-1, 1, (8, 2))
    theta, q = maximise_field(vg_at(FIELD), starts, steps, step_size, -1.0, 1.0, backtracking)
    theta_grid, q_grid = grid_max(FIELD)
    assert q >= q_grid - 1e-6  # the grid's best point is never better than the ascent's
    assert np.max(np.abs(theta - theta_grid)) <= 2 * (GRID[1] - GRID[0])
    assert np.linalg.norm(theta - DOMINANT) < 0.1  # the dominant particle's bump
    assert q == pytest.approx(float(FIELD.value([[STATE, *theta]])[0]))


def test_several_starts_find_the_global_max_where_one_start_is_stuck() -> None:
    local_start = np.array([[-0.6, 0.5]])  # on the weaker bump: ascent stays there
    _, q_one = maximise_field(vg_at(FIELD), local_start, 60, 0.5, -1.0, 1.0)
    starts = np.vstack([local_start, np.random.default_rng(1).uniform(-1, 1, (7, 2))])
    _, q_many = maximise_field(vg_at(FIELD), starts, 60, 0.5, -1.0, 1.0)
    assert q_one < 1.5 < q_many


def test_result_is_never_below_the_best_start_and_stays_in_the_box() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        starts = rng.uniform(-1, 1, (3, 2))
        theta, q = maximise_field(vg_at(FIELD), starts, int(rng.integers(0, 5)), 2.0, -1.0, 1.0)
        assert q >= FIELD.value(np.column_stack([np.full(3, STATE), starts])).max() - 1e-12
        assert np.all(np.abs(theta) <= 1.0)


def test_max_on_the_box_boundary() -> None:
    field = make_field([(STATE, 1.4, 0.1, 2.0)], action_ls=0.5)
    theta, q = maximise_field(vg_at(field), np.zeros((1, 2)), 100, 0.5, -1.0, 1.0)
    theta_grid, q_grid = grid_max(field)
    assert theta[0] == 1.0 and abs(theta[1] - 0.1) < 0.01
    assert q >= q_grid - 1e-6


def test_batched_problems_equal_separate_ones() -> None:
    states = np.array([[-0.5], [0.2], [0.9]])
    starts = np.random.default_rng(3).uniform(-1, 1, (3, 5, 2))
    vg = batched_value_and_grad(FIELD.value_and_action_gradient, states, 5)
    thetas, qs = maximise_field_batch(vg, starts, 40, 0.5, -1.0, 1.0)
    for b in range(3):
        t, q = maximise_field(vg_at(FIELD, float(states[b, 0])), starts[b], 40, 0.5, -1.0, 1.0)
        np.testing.assert_allclose(thetas[b], t, atol=1e-9)
        assert qs[b] == pytest.approx(q, abs=1e-9)


def test_best_per_problem_pools_leading_axes() -> None:
    pts = np.arange(2 * 4 * 1, dtype=float).reshape(2, 4, 1)  # (K+1 = 2, B·C = 4, d = 1)
    vals = np.array([[0.0, 5.0, 1.0, 0.0], [3.0, 0.0, 0.0, 7.0]])
    theta, q = best_per_problem(pts, vals, 2)
    np.testing.assert_array_equal(q, [5.0, 7.0])
    np.testing.assert_array_equal(theta[:, 0], [1.0, 7.0])


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="starts"):
        maximise_field_batch(vg_at(FIELD), np.zeros((4, 2)), 5, 0.1, -1.0, 1.0)
    with pytest.raises(ValueError, match="max_method"):
        RFQLearningConfig.build(max_method="newton")
    with pytest.raises(ValueError, match="max_starts"):
        RFQLearningConfig.build(max_starts=-1)


def _trained_agent(**overrides: object) -> tuple[RFQLearning, np.ndarray]:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    agent = RFQLearning(env, RFQLearningConfig.build(**overrides), seed=3)  # type: ignore[arg-type]
    obs, _ = env.reset(seed=0)
    a = agent.act(obs)
    for _ in range(120):
        obs2, r, term, trunc, _ = env.step(a)
        a2 = agent.act(obs2)
        agent.update(obs, a, float(r), obs2, a2, term, term or trunc)
        obs, a = obs2, a2
    return agent, obs


@pytest.mark.parametrize("method", ["ascent", "langevin"])
def test_agent_max_is_at_least_the_behaviour_value(method: str) -> None:
    agent, obs = _trained_agent(max_method=method, replay_per_step=2)
    assert agent.particle_count > 5
    phi = agent.features(obs)
    behaviour = np.random.default_rng(0).uniform(-1, 1, (6, 2))
    _, q_max = agent.max_value(np.repeat(phi[None], 6, axis=0), behaviour)
    q_behaviour = agent.critic.field.value(np.hstack([np.repeat(phi[None], 6, axis=0), behaviour]))
    assert np.all(q_max >= q_behaviour - 1e-12)
    # the replay bootstrap's max from the cache alone is never below the cached θ's value
    _, q_cache = agent.max_value(np.repeat(phi[None], 6, axis=0), behaviour, 0)
    assert np.all(q_cache >= q_behaviour - 1e-12)
    greedy = agent.act(obs, greedy=True)
    assert float(agent.critic.value(phi, greedy)[0]) >= q_behaviour.max() - 0.05
    # the search runs in float32 (the default), but the value returned is the field's own, in float64
    best, value = agent.max_value(np.repeat(phi[None], 6, axis=0), behaviour)
    assert agent.config.max_single_precision and value.dtype == np.float64
    np.testing.assert_array_equal(value, agent.critic.field.value(np.hstack([np.repeat(phi[None], 6, axis=0), best])))




def test_a_transition_is_replayed_from_the_theta_star_its_online_max_found() -> None:
    agent, obs = _trained_agent(replay_per_step=2)
    found: list[np.ndarray] = []
    online = agent.max_value

    def recording(phi_states, extra_starts=None, uniform_starts=None):  # noqa: ANN001, ANN202
        out = online(phi_states, extra_starts, uniform_starts)
        found.append((uniform_starts, out[0].copy()))
        return out

    agent.max_value = recording  # type: ignore[method-assign]
    a, a2 = np.array([0.3, -0.2]), np.array([-0.5, 0.4])
    obs2 = obs + 0.01
    agent.update(obs, a, 0.5, obs2, a2, False, False)
    first_uniform, theta_star = found[0]
    assert first_uniform is None, "the online max uses max_starts uniform starts"
    r = agent.replay
    stored = r.z_next[(r.head - 1) % r.capacity]
    assert np.array_equal(stored[agent.obs_dim:], theta_star[0]) and not np.array_equal(theta_star[0], a2)
    assert found[1:] and all(u == agent.config.replay_max_starts == 2 for u, _ in found[1:]), \
        "replayed maxes: the cache and replay_max_starts uniform starts"


def _recording_max(agent: RFQLearning) -> list[tuple]:
    found: list[tuple] = []
    online = agent.max_value

    def recording(phi_states, extra_starts=None, uniform_starts=None):  # noqa: ANN001, ANN202
        out = online(phi_states, extra_starts, uniform_starts)
        found.append((np.array(phi_states), None if extra_starts is None else np.array(extra_starts), out[0].copy()))
        return out

    agent.max_value = recording  # type: ignore[method-assign]
    return found


def test_max_from_chain_starts_the_online_max_at_the_chains_best_point_at_s_prime_only() -> None:
    agent, obs = _trained_agent(replay_per_step=0, max_from_chain=True, max_starts=0, explore_hold_prob=0.0)
    found = _recording_max(agent)
    a = np.array([0.3, -0.2])
    obs2 = obs + 0.01
    a2 = agent.act(obs2)  # the behaviour's chains ran at s′ on this field
    chain = agent.last_chain
    k, c = np.unravel_index(int(np.argmax(chain.values)), chain.values.shape)
    agent.update(obs, a, 0.5, obs2, a2, False, False)
    assert np.array_equal(found[0][1][0], chain.points[k, c])
    phi2 = agent.features(obs2)
    assert agent.critic.value(phi2, found[0][2][0])[0] >= chain.values.max() - 1e-9  # never below the chain
    agent.act(obs2 + 0.5)  # a chain at another state: the start is the behaviour's θ′
    agent.update(obs, a, 0.5, obs2, a2, False, False)
    assert np.array_equal(found[1][1][0], a2)


def test_replay_write_back_caches_the_replayed_theta_star() -> None:
    agent, obs = _trained_agent(replay_per_step=3, replay_write_back=True, replay_max_starts=1)
    found = _recording_max(agent)
    rep = agent.replay
    agent.update(obs, np.array([0.3, -0.2]), 0.5, obs + 0.01, np.array([-0.5, 0.4]), False, False)
    phis, starts, best = found[1]  # the replayed max (found[0] is the online one)
    ds = agent.obs_dim
    rows = [int(np.flatnonzero((rep.z_next[: rep.size, :ds] == p).all(1))[0]) for p in phis]
    np.testing.assert_array_equal(rep.z_next[rows, ds:], best)  # the next replay of these goes on from θ*
    assert not np.array_equal(best, starts)
