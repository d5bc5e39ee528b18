"""The decision tree of Ch. 7a §8.1, applied to a task's action spec.

    Is action space discrete with < 100 actions?
    ├─ YES → RF-SARSA (Ch. 7)
    └─ NO → Is action dimensionality high (d_a > 5)?
        ├─ YES → Actor-Critic in RKHS (Solution 2)
        └─ NO → Is gradient computation feasible?
            ├─ YES → Continuous RF-SARSA with Langevin (Solution 1)
            └─ NO → Learned Embeddings (Solution 3) or Hierarchical Discovery (Solution 4)

How a task's spec answers each question (rules chosen here):

* *discrete*: the env's action space is ``gymnasium.spaces.Discrete``, or the user asks
  about the task's opaque primitive set (``use_primitives=True``) — a Box task's
  hand-made f_A⁺ does not make its action space discrete.
* *d_a*: the Box's flattened size.
* *gradient feasible*: ∇_θ Q⁺ is analytic for the suite's RBF field whenever θ lives in
  a continuous box, so it is "no" only for the opaque primitive set (indices have no
  gradient); there, with more than 100 primitives, the tree's last branch applies.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium


@dataclass(frozen=True)
class Recommendation:
    """The agent the tree recommends, the alternatives, and the branch taken."""

    agent: str
    alternatives: tuple[str, ...]
    branch: tuple[str, ...]


def recommend(action_space: gymnasium.Space, n_primitives: int | None = None) -> Recommendation:
    """Walk §8.1's tree for ``action_space`` (or the opaque primitive set of size ``n_primitives``)."""
    path: list[str] = []
    if isinstance(action_space, gymnasium.spaces.Discrete) or n_primitives is not None:
        n = int(action_space.n) if isinstance(action_space, gymnasium.spaces.Discrete) else int(n_primitives or 0)
        if n < 100:
            path.append(f"discrete with {n} < 100 actions: YES")
            return Recommendation("rf_sarsa", (), tuple(path))
        path.append(f"discrete with {n} >= 100 actions: NO")
        path.append("action dimensionality: indices (no d_a) — not high")
        path.append("gradient computation feasible: NO (opaque indices)")
        return Recommendation("learned_embedding", ("action_discovery",), tuple(path))
    if not isinstance(action_space, gymnasium.spaces.Box):
        raise ValueError(f"action space {action_space} is neither Discrete nor Box; valid: Discrete, Box")
    d_a = int(action_space.shape[0]) if action_space.shape else 1
    path.append("discrete with < 100 actions: NO (continuous Box)")
    if d_a > 5:
        path.append(f"d_a = {d_a} > 5: YES")
        return Recommendation("rkhs_actor_critic", (), tuple(path))
    path.append(f"d_a = {d_a} > 5: NO")
    path.append("gradient computation feasible: YES (analytic ∇_θ of the RBF field)")
    return Recommendation("continuous_rf_sarsa", (), tuple(path))
