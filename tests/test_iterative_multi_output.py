"""The iterative multi-output field (grl_bench/parts/iterative_multi_output.py): its residual matrix is
exact after every change, its Gauss–Southwell steps converge to the dense solve, and its state
round-trips; the oracle is numpy's dense solve of (K + σ_n² I) A = Y − m₀."""

from __future__ import annotations

import dataclasses

import field_changes
import numpy as np
import pytest

from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.parts.dynamics_model import MultiOutputField
from grl_bench.parts.iterative_multi_output import IterativeMultiOutputField

D_S, D_A, M = 2, 2, 4
PRIOR = np.array([0.1, -0.2, 0.3, 0.0])
NOISE = 0.3


def make(capacity: int = 40, block: int = 4, eviction: str = "redundant") -> IterativeMultiOutputField:
    kernel = ARDRBFKernel.from_lengthscales(np.array([0.7, 0.5, 0.6, 0.8]), 1.3)
    return IterativeMultiOutputField(kernel, D_S, capacity, M, NOISE, PRIOR, eviction,  # type: ignore[arg-type]
                                     block_size=block, relax_blocks=2)


def gram(f: MultiOutputField) -> np.ndarray:
    return f.kernel(f.points) + f.noise_variance * np.eye(f.size)


def random_changes(f: IterativeMultiOutputField, rng: np.random.Generator, n: int, settle: bool) -> int:
    return field_changes.random_changes(f, rng, n, D_S + D_A, M, settle)


@pytest.mark.parametrize("eviction", ["lru", "redundant"])
def test_the_residual_is_exact_after_every_kind_of_change(eviction: str) -> None:
    rng = np.random.default_rng(0)
    f = make(capacity=15, eviction=eviction)
    evictions = random_changes(f, rng, 300, settle=True)
    assert evictions > 20
    np.testing.assert_allclose(f.residual, (f.values - PRIOR) - gram(f) @ f.coefficients, atol=1e-10, rtol=0)


def test_settling_converges_to_the_dense_solve() -> None:
    rng = np.random.default_rng(1)
    f = make(capacity=40, block=4)
    random_changes(f, rng, 120, settle=False)  # changes booked, nothing solved yet
    exact = np.linalg.solve(gram(f), f.values - PRIOR)
    before = np.linalg.norm(f.coefficients - exact)
    ran = f.relax(2000)
    assert 0 < ran < 2000  # stopped at the tolerance: every ‖R_i‖ ≤ 1e-4
    assert np.linalg.norm(f.residual, axis=1).max() <= 1e-4
    error = np.linalg.norm(f.coefficients - exact, axis=0)
    assert np.all(error <= np.linalg.norm(f.residual, axis=0) / NOISE)  # the module's bound, per output
    assert error.sum() < 1e-4 * before


def test_one_block_as_large_as_the_memory_is_the_exact_solve() -> None:
    rng = np.random.default_rng(2)
    f = make(capacity=10, block=10)
    random_changes(f, rng, 40, settle=False)
    assert f.relax(1) == 1
    np.testing.assert_allclose(f.coefficients, np.linalg.solve(gram(f), f.values - PRIOR), atol=1e-10)
    assert f.relax(1) == 0  # solved: the next step is skipped


def test_each_gauss_southwell_step_lowers_every_outputs_energy_error() -> None:
    rng = np.random.default_rng(3)
    f = make(capacity=30, block=3)
    random_changes(f, rng, 60, settle=False)
    G = gram(f)
    exact = np.linalg.solve(G, f.values - PRIOR)

    def energy() -> np.ndarray:
        e = f.coefficients - exact
        return np.einsum("ic,ij,jc->c", e, G, e)

    for _ in range(20):
        before = energy()
        f.relax(1)
        assert np.all(energy() <= before * (1 + 1e-12) + 1e-15)


def test_agrees_with_the_exact_field_after_a_kernel_change() -> None:
    rng = np.random.default_rng(4)
    it = make(capacity=25, eviction="lru")
    ex = MultiOutputField(it.kernel, D_S, 25, M, NOISE, PRIOR, "lru")
    for _ in range(60):  # the same inserts and value changes in both (lru evicts the same particle)
        z, y = rng.uniform(-1, 1, D_S + D_A), rng.normal(size=M)
        it.insert(z, y)
        ex.insert(z, y)
        if rng.random() < 0.3:
            J, dY = rng.integers(0, it.size, 2), rng.normal(size=(2, M))
            it.add_to_values(J, dY)
            ex.add_to_values(J, dY)
    new = dataclasses.replace(it.kernel, log_lengthscales=it.kernel.log_lengthscales + 0.2)
    it.set_kernel(new)
    ex.set_kernel(new)
    it.solve()
    np.testing.assert_allclose(it.points, ex.points)
    np.testing.assert_allclose(it.coefficients, ex.coefficients, atol=1e-8)
    Zq = rng.uniform(-1, 1, (7, D_S + D_A))
    np.testing.assert_allclose(it.predict(Zq), ex.predict(Zq), atol=1e-8)


def test_state_round_trips_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    f = make(capacity=12)
    random_changes(f, rng, 50, settle=False)
    g = make(capacity=12)
    g.load_state_dict(f.state_dict())
    for a, b in ((f.points, g.points), (f.values, g.values), (f.coefficients, g.coefficients),
                 (f.residual, g.residual)):
        np.testing.assert_array_equal(a, b)
    f.relax(3)
    g.relax(3)
    np.testing.assert_array_equal(f.coefficients, g.coefficients)


def test_loo_eviction_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"eviction='loo' is not one of \('lru', 'redundant'\)"):
        make(eviction="loo")
