"""Contrastive action embedding: InfoNCE on outcome similarity (Ch. 7a §4.2, Solution 3).

An embedding f_ψ: primitive index → ℝ^{d_e} is a table; the loss of §4.2 for an anchor
primitive a with positive a⁺ is

    L = −log [ exp(⟨f(a), f(a⁺)⟩/τ) / Σ_{b ∈ N(a)} exp(⟨f(a), f(b)⟩/τ) ],

N(a) the candidates of the denominator: every primitive, or every primitive but a itself
when the anchor's index is given (the positive is one of them, as in van den Oord et
al.'s InfoNCE — a softmax classification of the positive among the candidates).

Pieces, each a plain vectorised function:

* :func:`infonce_loss_and_grad` — the batch-mean loss and its analytic gradient with
  respect to the table.
* :func:`sphere_normalise` / :func:`sphere_normalise_backward` — f = w/‖w‖ row-wise and
  the chain rule through it, so the embedding lives on the unit sphere (a bounded set,
  which keeps kernel lengthscales on the action coordinates meaningful).
* :func:`outcome_positives` — the positive of each anchor transition: among the stored
  transitions of a *different* primitive, the ``neighbours`` nearest in state φ(s)
  ("at similar s"), the one whose outcome Δ = φ(s′) − φ(s) is nearest the anchor's.
* :class:`Adam` — Kingma & Ba's optimiser, with its state as plain arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from grl_bench.field.kernel import Array

IntArray = NDArray[np.int64]


def infonce_loss_and_grad(anchor_emb: Array, positive_idx: IntArray, emb_table: Array, temperature: float,
                          anchor_idx: IntArray | None = None) -> tuple[float, Array]:
    """Batch-mean InfoNCE loss and its gradient with respect to ``emb_table``.

    Args:
        anchor_emb: f(a_j) of the B anchors, shape (B, d_e).
        positive_idx: index of each anchor's positive a⁺_j in the table, shape (B,).
        emb_table: f of every primitive, shape (n, d_e); the candidates b of the denominator.
        temperature: τ > 0.
        anchor_idx: optional table index of each anchor, shape (B,). When given, the anchor
            is left out of its own denominator and the anchors are rows of the table, so
            their gradient is added to the returned table gradient too; when None the
            anchors are treated as constants.

    Returns:
        (L, ∂L/∂table): L = mean_j [ −s_{j,p_j} + log Σ_b exp s_{jb} ], s_{jb} = ⟨f(a_j), f(b)⟩/τ;
        with π_{jb} = softmax_b s_{jb},
        ∂L/∂f(b) ∋ (1/B) Σ_j (π_{jb} − 1[b = p_j]) f(a_j)/τ   (b as a candidate) and
        ∂L/∂f(a_j) = (1/B) (Σ_b π_{jb} f(b) − f(p_j))/τ        (as an anchor, if ``anchor_idx``).
    """
    if temperature <= 0:
        raise ValueError(f"invalid temperature={temperature!r}; must be > 0")
    A = np.atleast_2d(np.asarray(anchor_emb, dtype=np.float64))
    E = np.atleast_2d(np.asarray(emb_table, dtype=np.float64))
    p = np.asarray(positive_idx, dtype=np.int64).reshape(-1)
    B, n = A.shape[0], E.shape[0]
    if A.shape[1] != E.shape[1] or p.shape[0] != B:
        raise ValueError(f"shapes do not match: anchors {A.shape}, positives {p.shape}, table {E.shape}")
    if np.any((p < 0) | (p >= n)):
        raise IndexError(f"positive indices {p} out of range [0, {n})")
    rows = np.arange(B)
    logits = A @ E.T / temperature  # s_{jb}
    if anchor_idx is not None:
        a = np.asarray(anchor_idx, dtype=np.int64).reshape(-1)
        if a.shape[0] != B or np.any((a < 0) | (a >= n)):
            raise ValueError(f"anchor indices {a} must be B={B} indices in [0, {n})")
        if np.any(a == p):
            raise ValueError("a positive equals its anchor, which is left out of the denominator")
        logits[rows, a] = -np.inf
    top = logits.max(axis=1, keepdims=True)
    expd = np.exp(logits - top)
    Z = expd.sum(axis=1, keepdims=True)
    pi = expd / Z
    loss = float(np.mean(-logits[rows, p] + (top[:, 0] + np.log(Z[:, 0]))))
    W = pi.copy()
    W[rows, p] -= 1.0  # π − 1[b = p]
    grad = W.T @ A / (temperature * B)
    if anchor_idx is not None:
        g_anchor = (pi @ E - E[p]) / (temperature * B)
        np.add.at(grad, a, g_anchor)
    return loss, grad


def sphere_normalise(w: Array) -> Array:
    """f = w/‖w‖ for every row (rows must be non-zero)."""
    norms = np.linalg.norm(w, axis=1, keepdims=True)
    if np.any(norms == 0):
        raise ValueError("cannot normalise a zero embedding row")
    return w / norms


def sphere_normalise_backward(w: Array, grad_f: Array) -> Array:
    """∂L/∂w from ∂L/∂f for f = w/‖w‖: (I − f fᵀ) ∂L/∂f / ‖w‖, row-wise."""
    norms = np.linalg.norm(w, axis=1, keepdims=True)
    f = w / norms
    return (grad_f - f * np.sum(f * grad_f, axis=1, keepdims=True)) / norms


def outcome_positives(states: Array, primitives: IntArray, outcomes: Array, anchors: IntArray,
                      neighbours: int) -> tuple[IntArray, NDArray[np.bool_]]:
    """The positive primitive of each anchor transition (module docstring) and a validity mask.

    Args:
        states: φ(s) of the stored transitions, shape (P, d_s).
        primitives: primitive index of each stored transition, shape (P,).
        outcomes: Δ = φ(s′) − φ(s) of each, shape (P, d_s).
        anchors: rows of the store used as anchors, shape (B,).
        neighbours: how many nearest states (of other primitives) compete on outcome.

    Returns:
        (positive primitive per anchor, shape (B,); mask of anchors that have a candidate —
        False when every stored transition uses the anchor's own primitive).
    """
    if neighbours < 1:
        raise ValueError(f"invalid neighbours={neighbours!r}; must be >= 1")
    anchors = np.asarray(anchors, dtype=np.int64).reshape(-1)
    S, D = states[anchors], outcomes[anchors]
    d_state = (np.sum(S**2, 1)[:, None] + np.sum(states**2, 1)[None, :] - 2.0 * S @ states.T)
    d_state[primitives[anchors][:, None] == primitives[None, :]] = np.inf
    k = min(neighbours, states.shape[0])
    near = np.argpartition(d_state, k - 1, axis=1)[:, :k]  # (B, k) nearest states
    rows = np.arange(anchors.shape[0])[:, None]
    d_out = np.sum((outcomes[near] - D[:, None, :]) ** 2, axis=2)
    d_out[~np.isfinite(d_state[rows, near])] = np.inf
    best = near[rows[:, 0], np.argmin(d_out, axis=1)]
    valid = np.isfinite(d_state[rows[:, 0], best])
    return primitives[best].astype(np.int64), valid


@dataclass
class Adam:
    """Adam (Kingma & Ba, 2015, Alg. 1) on one parameter array; state kept as plain arrays."""

    shape: tuple[int, ...]
    lr: float = 0.05
    beta1: float = 0.9
    beta2: float = 0.999
    eps: float = 1e-8
    m: Array = field(init=False)
    v: Array = field(init=False)
    t: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if self.lr <= 0 or not 0 <= self.beta1 < 1 or not 0 <= self.beta2 < 1 or self.eps <= 0:
            raise ValueError(f"invalid Adam settings lr={self.lr}, betas=({self.beta1}, {self.beta2}), eps={self.eps}")
        self.m = np.zeros(self.shape)
        self.v = np.zeros(self.shape)

    def step(self, params: Array, grad: Array) -> Array:
        """The parameters after one step of descent on ``grad``."""
        self.t += 1
        self.m = self.beta1 * self.m + (1 - self.beta1) * grad
        self.v = self.beta2 * self.v + (1 - self.beta2) * grad**2
        m_hat = self.m / (1 - self.beta1**self.t)
        v_hat = self.v / (1 - self.beta2**self.t)
        return params - self.lr * m_hat / (np.sqrt(v_hat) + self.eps)

    def state_dict(self) -> dict[str, object]:
        """Moments and step count."""
        return {"m": self.m.copy(), "v": self.v.copy(), "t": self.t}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.m = np.array(state["m"], dtype=np.float64)
        self.v = np.array(state["v"], dtype=np.float64)
        self.t = int(state["t"])  # type: ignore[call-overload]
