"""The fixed-state evaluation of the field (grl_bench.field.maximise.field_value_and_grad and
MultiOutputField.weighted_value_and_grad_at) gives the field's own values and gradients, and the
field agents that use it act and learn as with the field's generic evaluation, on a fixed seed."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from agent_loop import drive

import grl_bench.field.maximise as maximise
import grl_bench.parts.dynamics_model as dynamics_model
from grl_bench.agent import agent_class, make_agent
from grl_bench.config import leaf_fields
from grl_bench.envs import make_env
from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.maximise import batched_value_and_grad, field_value_and_grad
from grl_bench.parts.dynamics_model import MultiOutputField


def _field(ds: int = 3, da: int = 2, n: int = 60) -> ReinforcementField:
    rng = np.random.default_rng(1)
    f = ReinforcementField(ARDRBFKernel.from_lengthscales(rng.uniform(0.4, 1.5, ds + da), 2.0), ds, 80, 0.3, 0.2)
    for _ in range(n):
        f.insert(rng.uniform(-1, 1, ds + da), float(rng.normal()))
    return f


def test_fixed_state_evaluation_equals_the_field() -> None:
    f = _field()
    rng = np.random.default_rng(2)
    states, theta = rng.uniform(-1, 1, (3, 3)), rng.uniform(-1, 1, (12, 2))
    q0, g0 = batched_value_and_grad(f.value_and_action_gradient, states, 4)(theta)
    q1, g1 = field_value_and_grad(f, states)(theta)
    np.testing.assert_allclose(q1, q0, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(g1, g0, rtol=1e-11, atol=1e-13)


def test_multi_output_fixed_state_evaluation_equals_the_field() -> None:
    rng = np.random.default_rng(3)
    m = MultiOutputField(ARDRBFKernel.from_lengthscales(rng.uniform(0.4, 1.5, 5), 2.0), 3, 40, 4, 0.3)
    for _ in range(30):
        m.insert(rng.uniform(-1, 1, 5), rng.normal(size=4))
    w, states, theta = rng.normal(size=4), rng.uniform(-1, 1, (2, 3)), rng.uniform(-1, 1, (6, 2))
    Z = np.hstack([np.repeat(states, 3, axis=0), theta])
    q0, g0 = m.weighted_value_and_action_gradient(Z, w)
    q1, g1 = m.weighted_value_and_grad_at(states, w)(theta)
    np.testing.assert_allclose(q0, m.predict(Z) @ w, rtol=1e-11)
    np.testing.assert_allclose(q1, q0, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(g1, g0, rtol=1e-11, atol=1e-13)


def _generic_multi_output(kernel: Any, points: Any, coef: Any, state_dim: int, prior_mean: float,
                          phi_states: Any, scaled_points: Any = None, dtype: Any = np.float64) -> Any:
    """The fixed-state evaluation written as the generic one (the reference of the agent test)."""
    phi = np.atleast_2d(phi_states)

    def f(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Z = np.hstack([np.repeat(phi, theta.shape[0] // phi.shape[0], axis=0), theta])
        K = kernel(Z, points)
        return prior_mean + K @ coef, kernel.weighted_input_gradient(Z, points, coef, slice(state_dim, None))

    return f


def _run(name: str, overrides: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    env = make_env("grl_bench/PointMass-d2-v0")
    # both paths in float64 (the single-precision sums are tested on their own, below)
    exact = {k: False for k in ("langevin.single_precision", "max_single_precision")
             if k in leaf_fields(agent_class(name).Config)}
    agent = make_agent(name, env, seed=0, overrides=overrides | exact)
    log: list[tuple[str, Any]] = []
    drive(agent, env, 80, log, seed=0, episode_decisions=30)
    acts = np.array([r for k, _, r in log if k == "act"])
    probe = agent.act(np.full(env.observation_space.shape[0], 0.05), True)
    return acts, probe


@pytest.mark.parametrize("name,overrides", [
    ("rf_q_learning", {"critic.capacity": 30}),
    ("rf_dyna", {"critic.capacity": 30, "model_capacity": 40, "plan_min_particles": 10}),
    ("successor_field", {"critic.capacity": 30}),
    ("field_policy_gradient", {"critic.capacity": 30, "update_every": 10}),
    ("continuous_rf_sarsa", {"critic.capacity": 30}),  # FieldCritic.value_and_grad_fn itself
    ("staged_hybrid", {"critic.capacity": 30, "discovery_start": 1, "actor_start": 2}),
])
def test_agents_act_as_with_the_generic_evaluation(name: str, overrides: dict[str, Any],
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    fast = _run(name, overrides)
    # the generic path: no field counts as a plain ReinforcementField, ψ evaluated by its kernel
    monkeypatch.setattr(maximise, "ReinforcementField", type("NoField", (), {}))
    monkeypatch.setattr(dynamics_model, "product_kernel_value_and_grad", _generic_multi_output)
    slow = _run(name, overrides)
    np.testing.assert_allclose(fast[0], slow[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast[1], slow[1], rtol=1e-9, atol=1e-12)


def test_single_precision_evaluation_is_the_field_to_float32_round_off() -> None:
    f = _field(n=70)
    m = MultiOutputField(ARDRBFKernel.from_lengthscales(np.full(5, 0.8), 2.0), 3, 40, 4, 0.3)
    rng = np.random.default_rng(4)
    for _ in range(30):
        m.insert(rng.uniform(-1, 1, 5), rng.normal(size=4))
    states, theta, w = rng.uniform(-1, 1, (3, 3)), rng.uniform(-1, 1, (12, 2)), rng.normal(size=4)
    for make in (lambda dt: field_value_and_grad(f, states, dt),
                 lambda dt: m.weighted_value_and_grad_at(states, w, dt)):
        q64, g64 = make(np.float64)(theta)
        q32, g32 = make(np.float32)(theta)
        assert q32.dtype == g32.dtype == np.float32 and q64.dtype == np.float64
        scale = np.abs(q64).max()
        np.testing.assert_allclose(q32, q64, rtol=0, atol=1e-5 * scale)
        np.testing.assert_allclose(g32, g64, rtol=0, atol=1e-5 * np.abs(g64).max())
        assert np.abs(q32 - q64).max() > 0  # it really is the single-precision path
    with pytest.raises(ValueError, match="float16"):
        field_value_and_grad(f, states, np.float16)


def test_single_precision_chains_follow_the_float64_chains_on_one_seed() -> None:
    """Same seed, same noise: the float32 drift moves the chains by round-off only."""
    env = make_env("grl_bench/PointMass-d2-v0")
    agent = make_agent("continuous_rf_sarsa", env, seed=0, overrides={"critic.capacity": 40})
    drive(agent, env, 60, [], seed=0, episode_decisions=30)
    assert agent.critic.field.size > 10
    phi = agent.features(np.full(env.observation_space.shape[0], 0.05))
    chains = {}
    for single in (False, True):
        policy = agent.policy
        policy.config = policy.config.replace(single_precision=single)
        policy.reset()
        chains[single] = policy.sample(phi, np.random.default_rng(7))[1].points
    np.testing.assert_allclose(chains[True], chains[False], rtol=0, atol=1e-5)
    assert not np.array_equal(chains[True], chains[False])  # the flag is honoured: the sums differ
