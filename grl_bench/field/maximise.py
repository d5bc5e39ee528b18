"""max_θ Q⁺(s, θ) over the action box, by projected gradient ascent from several starts (Ch. 7a §7.1).

Q-learning in RKHS replaces SARSA's Q⁺(s′, θ′) by max_θ′ Q⁺(s′, θ′), and "for continuous
actions [the max is found by] gradient ascent or Langevin sampling" (§7.1). This module is
the gradient-ascent half, batched: B independent problems (e.g. B next states) × C starts
each, all chains advanced by one call of ``value_and_grad`` per iteration:

    θ_c ← Π_box(θ_c + η_c ∇_θ Q⁺(s, θ_c))                       (projected gradient ascent)

Rules chosen here (the chapter names the method only):

* **Step size.** With ``backtracking=True`` each chain has its own step η_c, starting at
  ``step_size``: a proposal is accepted when it satisfies the projected Armijo condition
  Q⁺(θ_new) ≥ Q⁺(θ) + c ∇Q⁺(θ)·(θ_new − θ) (c = 10⁻⁴); on rejection the chain stays and η_c
  halves, on acceptance η_c grows by ``growth`` up to ``step_size``. The field's gradient
  scale changes by orders of magnitude over learning (Q⁺ grows from 0 to ~1/(1−γ)), so a
  fixed step is either timid early or overshooting late; backtracking makes ``step_size``
  an upper bound rather than a tuning knob. ``backtracking=False`` is the plain fixed-step
  iteration (every proposal accepted).
* **Box.** Π_box clips to [low, high] (the projection onto a box).
* **Result.** The best point among *every* evaluated point (starts, accepted and rejected
  proposals) of a problem's chains — so the result is never worse than the best start, and
  a caller that adds its own candidate (e.g. the behaviour action) as a start gets a max at
  least as large as the candidate's value.
* **Stopping.** After ``steps`` iterations, or earlier when no chain's proposal moved more than
  ``tol`` (max-norm) from its point: every chain sits at a stationary point of the projected
  gradient (zero gradient, or pressed against the box) or its step has shrunk below ``tol``.

The Langevin half of §7.1 (low-temperature sampling, best chain point) is
:class:`grl_bench.field.langevin.LangevinSampler` plus :func:`best_per_problem`.

**Evaluation at fixed states.** Every chain of a max (or of a Langevin sampler) keeps its state
φ(s_b) and moves only θ, and the product RBF splits over the two blocks:

    Q⁺(s_b, θ) = m₀ + Σ_i c_i exp(−½‖(s_b − s_i)/ℓ_s‖²) exp(−½‖(θ − θ_i)/ℓ_a‖²),   c_i = σ_f² α_i

so :func:`field_value_and_grad` computes the state factor and its ‖θ_i/ℓ_a‖² term once per
(state, particle) pair, and each evaluation costs one d_a-wide matrix product, one exp and
one d_a-wide product for the gradient — the same sums as
ReinforcementField.value_and_action_gradient, in another order (equal to round-off).

**Single precision** (``dtype=np.float32``, issue 39's cost target): the same sums in float32, where
the SIMD exp and the matrix products are about 3× faster at N = 3000, d_a = 8 than in float64 (one
BLAS thread, this suite's machines). The values then carry a relative error of about 10⁻⁶ —
far below the field's own noise σ_n, so a search (which needs only the order of its values and a
direction) lands on the same points, but a value that becomes a TD target is evaluated again in
float64 at the point the search found (:func:`exact_values`), so the target is exact.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from grl_bench.field.iterative_field import IterativeField
from grl_bench.field.kernel import ARDRBFKernel, Array
from grl_bench.field.langevin import ValueAndGrad
from grl_bench.field.reinforcement_field import ReinforcementField

ARMIJO_C = 1e-4

FieldValueAndGrad = Callable[[Array], tuple[Array, Array]]
"""Z (M, d_s + d_a) → (Q⁺ (M,), ∇_θ Q⁺ (M, d_a)), e.g. ReinforcementField.value_and_action_gradient."""


def batched_value_and_grad(field_value_and_grad: FieldValueAndGrad, phi_states: Array,
                           per_state: int) -> ValueAndGrad:
    """θ (B·C, d_a) → (Q⁺, ∇_θ Q⁺) where row b·C + c is chain c at state ``phi_states[b]``.

    Lets one sampler or one ascent serve B states at once (rows grouped by state, C = ``per_state``).
    """
    phi = np.repeat(np.atleast_2d(np.asarray(phi_states, dtype=np.float64)), per_state, axis=0)

    def f(theta: Array) -> tuple[Array, Array]:
        return field_value_and_grad(np.hstack([phi, theta]))

    return f


def _search_dtype(dtype: object) -> type:
    """numpy.float64 or numpy.float32 for any spelling numpy accepts (np.float32, np.dtype('float32'),
    'float32'); ValueError naming the value for anything else."""
    try:
        name = np.dtype(dtype).name if dtype is not None else None  # type: ignore[call-overload]
    except TypeError:
        name = None
    if name not in ("float64", "float32"):
        raise ValueError(f"dtype must be float64 or float32 (numpy.float64, numpy.float32), got {dtype!r}")
    return np.float32 if name == "float32" else np.float64


def product_kernel_value_and_grad(kernel: ARDRBFKernel, points: Array, coef: Array, state_dim: int,
                                  prior_mean: float, phi_states: Array, scaled_points: Array | None = None,
                                  dtype: type = np.float64) -> ValueAndGrad:
    """θ (B·C, d_a) → (m₀ + Σ_i c_i k(z, z_i)/σ_f², its ∇_θ) at B fixed states, rows grouped by state
    (C = rows / B, any C).

    ``points`` (N, d) are the particles z_i, ``coef`` (N,) the weights c_i/σ_f² (α, or A w of a
    multi-output field), ``scaled_points`` z_i/ℓ if the caller has them cached; the state factor
    is formed once here (module docstring). ``dtype`` float32: the per-evaluation sums in single
    precision (module docstring, "Single precision"); the values and gradients are returned in it.
    """
    dtype = _search_dtype(dtype)
    phi = np.atleast_2d(np.asarray(phi_states, dtype=np.float64))
    B, ds = phi.shape[0], int(state_dim)
    inv = np.exp(-kernel.log_lengthscales)
    scaled = points * inv if scaled_points is None else scaled_points
    inv_a = inv[ds:]
    theta_i = points[:, ds:]
    scaled_a = scaled[:, ds:]  # θ_i/ℓ_a, (N, d_a)
    s, scaled_s = phi * inv[:ds], scaled[:, :ds]
    # the exponent of every (state, particle) pair without its θ terms: −½(‖Δs/ℓ_s‖² + ‖θ_i/ℓ_a‖²)
    base = s @ scaled_s.T
    base *= -2.0
    base += np.einsum("bd,bd->b", s, s)[:, None]
    base += np.einsum("nd,nd->n", scaled_s, scaled_s)[None, :]
    np.maximum(base, 0.0, out=base)
    base += np.einsum("nd,nd->n", scaled_a, scaled_a)[None, :]
    base *= -0.5
    weight = kernel.signal_variance * np.asarray(coef, dtype=np.float64)
    inv_l2 = inv_a * inv_a
    if dtype is np.float32:  # the state factor above stays float64; only the loop's sums are single
        base, weight, scaled_a, theta_i = (x.astype(np.float32) for x in (base, weight, scaled_a, theta_i))
        inv_a, inv_l2 = inv_a.astype(np.float32), inv_l2.astype(np.float32)

    def f(theta: Array) -> tuple[Array, Array]:
        theta = np.asarray(theta, dtype=dtype)
        t = theta * inv_a
        X = t @ scaled_a.T  # θ·θ_i/ℓ_a², (B·C, N)
        X3 = X.reshape(B, -1, X.shape[1])
        X3 += base[:, None, :]
        X3 -= 0.5 * np.einsum("bcd,bcd->bc", t.reshape(B, X3.shape[1], -1), t.reshape(B, X3.shape[1], -1))[:, :, None]
        np.exp(X, out=X)
        X *= weight
        w = X.sum(1)
        grad = X @ theta_i
        grad -= w[:, None] * theta
        grad *= inv_l2
        return prior_mean + w, grad

    return f


def field_value_and_grad(field: ReinforcementField, phi_states: Array, dtype: type = np.float64) -> ValueAndGrad:
    """θ (B·C, d_a) → (Q⁺, ∇_θ Q⁺) where rows b·C … b·C + C − 1 are chains at ``phi_states[b]``.

    As :func:`batched_value_and_grad` on ``field.value_and_action_gradient``, with the state
    factor formed once (:func:`product_kernel_value_and_grad`) when the field is a plain
    ReinforcementField or an IterativeField over the product RBF (both read only α and z_i/ℓ);
    other fields (baseline, additive) are evaluated as they are. The field must not change while
    the returned function is in use. ``dtype`` float32 asks for the single-precision sums (module
    docstring); the other fields ignore it and evaluate in float64.
    """
    phi = np.atleast_2d(np.asarray(phi_states, dtype=np.float64))
    dtype = _search_dtype(dtype)
    if type(field) in (ReinforcementField, IterativeField) and type(field.kernel) is ARDRBFKernel and field.size:
        return product_kernel_value_and_grad(field.kernel, field.memory.Z, field.alpha, field.state_dim,
                                             field.prior_mean, phi, field._scaled[: field.size],  # cached z_i/ℓ
                                             dtype)

    def f(theta: Array) -> tuple[Array, Array]:
        return field.value_and_action_gradient(np.hstack([np.repeat(phi, theta.shape[0] // phi.shape[0], axis=0),
                                                          theta]))

    return f


def exact_values(field: ReinforcementField, phi_states: Array, thetas: Array) -> Array:
    """Q⁺(s_b, θ_b) (B,) in float64 at row b of ``phi_states`` (B, d_s) and ``thetas`` (B, d_a): the
    value a single-precision search found, evaluated again exactly (module docstring)."""
    phi = np.atleast_2d(np.asarray(phi_states, dtype=np.float64))
    return np.asarray(field.value(np.hstack([phi, np.atleast_2d(np.asarray(thetas, dtype=np.float64))])))


def best_per_problem(points: Array, values: Array, n_problems: int) -> tuple[Array, Array]:
    """The best point of each problem from evaluated points (..., B·C, d) and values (..., B·C).

    Rows are grouped by problem (problem b owns rows b·C … b·C + C − 1); leading axes (e.g. the
    K + 1 steps of a Langevin chain) are pooled. Returns (best θ (B, d), best value (B,)).
    """
    d = points.shape[-1]
    P = points.reshape(-1, n_problems, points.shape[-2] // n_problems, d).transpose(1, 0, 2, 3)
    V = values.reshape(-1, n_problems, values.shape[-1] // n_problems).transpose(1, 0, 2)
    P = P.reshape(n_problems, -1, d)
    V = V.reshape(n_problems, -1)
    k = np.argmax(V, axis=1)
    rows = np.arange(n_problems)
    return P[rows, k].copy(), V[rows, k].copy()


def maximise_field_batch(
    value_and_grad: ValueAndGrad,
    starts: Array,
    steps: int,
    step_size: float,
    low: float | Array,
    high: float | Array,
    backtracking: bool = True,
    growth: float = 1.5,
    tol: float = 1e-6,
) -> tuple[Array, Array]:
    """Maximise B problems from C starts each: starts (B, C, d) → (best θ (B, d), best Q⁺ (B,)).

    ``value_and_grad`` maps all chains at once, rows flattened problem-major ((B·C, d), see
    :func:`batched_value_and_grad`). Module docstring for the rules.
    """
    starts = np.asarray(starts, dtype=np.float64)
    if starts.ndim != 3 or starts.shape[0] < 1 or starts.shape[1] < 1:
        raise ValueError(f"starts must have shape (B, C, d) with B, C >= 1, got {starts.shape}")
    if steps < 0 or not step_size > 0 or not growth >= 1.0:
        raise ValueError(f"need steps >= 0, step_size > 0, growth >= 1; got {steps}, {step_size}, {growth}")
    if not np.all(np.asarray(low) < np.asarray(high)):
        raise ValueError(f"need low < high, got [{low}, {high}]")
    B, C, d = starts.shape
    theta = np.clip(starts.reshape(B * C, d), low, high)
    q, g = value_and_grad(theta)
    best_theta, best_q = theta.copy(), q.copy()
    eta = np.full(B * C, float(step_size))
    for _ in range(steps):
        prop = np.clip(theta + eta[:, None] * g, low, high)
        q_p, g_p = value_and_grad(prop)
        better = q_p > best_q
        best_theta[better], best_q[better] = prop[better], q_p[better]
        if backtracking:
            ok = q_p >= q + ARMIJO_C * np.einsum("ij,ij->i", g, prop - theta)
            eta = np.where(ok, np.minimum(eta * growth, step_size), 0.5 * eta)
        else:
            ok = np.ones(B * C, dtype=bool)
        displacement = float(np.max(np.abs(prop - theta)))
        theta = np.where(ok[:, None], prop, theta)
        q = np.where(ok, q_p, q)
        g = np.where(ok[:, None], g_p, g)
        if displacement <= tol:
            break
    return best_per_problem(best_theta, best_q, B)


def maximise_field(
    value_and_grad: ValueAndGrad,
    starts: Array,
    steps: int,
    step_size: float,
    low: float | Array,
    high: float | Array,
    backtracking: bool = True,
    growth: float = 1.5,
    tol: float = 1e-6,
) -> tuple[Array, float]:
    """One problem: starts (C, d) → (best θ (d,), best Q⁺). See :func:`maximise_field_batch`."""
    starts = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    theta, q = maximise_field_batch(value_and_grad, starts[None], steps, step_size, low, high,
                                    backtracking, growth, tol)
    return theta[0], float(q[0])
