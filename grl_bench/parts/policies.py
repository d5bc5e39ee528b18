"""Policies over a finite action set, shared by the discrete agents (Ch. 7, step 6; Ch. 7a §4.3, §5).

:func:`boltzmann_choice` is the ε-mixed Boltzmann law softmax(Q⁺/T) of RF-SARSA's
Algorithm 2, step 6: with probability ε a uniformly random member, otherwise a sample of
softmax(Q⁺/T); greedy evaluation takes the argmax (the first one on ties).
"""

from __future__ import annotations

import numpy as np

from grl_bench.field.kernel import Array


def boltzmann_probabilities(q: Array, temperature: float) -> Array:
    """softmax(q / T), computed with the maximum subtracted (finite for any finite q)."""
    q = np.asarray(q, dtype=np.float64).reshape(-1)
    if temperature <= 0:
        raise ValueError(f"invalid temperature={temperature!r}; must be > 0")
    p = np.exp((q - q.max()) / temperature)
    return p / p.sum()


def boltzmann_choice(q: Array, temperature: float, epsilon: float, rng: np.random.Generator,
                     greedy: bool = False) -> int:
    """Index of the chosen action: argmax if ``greedy``, else ε-uniform / Boltzmann(Q⁺/T).

    Draws from ``rng`` in a fixed order (one uniform for the ε test, then one index), so a
    saved generator state reproduces the choice exactly.
    """
    q = np.asarray(q, dtype=np.float64).reshape(-1)
    if q.size == 0:
        raise ValueError("boltzmann_choice needs at least one action value")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"action values must be finite, got {q}")
    if greedy:
        return int(np.argmax(q))
    if rng.random() < epsilon:
        return int(rng.integers(q.size))
    p = boltzmann_probabilities(q, temperature)
    return int(rng.choice(q.size, p=p))
