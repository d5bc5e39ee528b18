"""``learned_embedding``: RF-SARSA on learned embeddings of opaque primitives (Ch. 7a §4, Solution 3).

The task's primitive set is opaque: the agent knows n = len(primitives) and may call
``execute(i)`` to obtain the env action it returns, but never looks at those vectors.
Instead it learns f_ψ: i ↦ x_i ∈ ℝ^{d_e} (§4.1) and runs RF-SARSA on the augmented points
z = (φ(s), f_ψ(a)) (§4.3):

1. **Policy** (Ch. 7 step 6 on embedded points): Q⁺(φ(s), f_ψ(i)) for all n primitives in one
   batched query, ε-mixed Boltzmann softmax(Q⁺/T) (grl_bench.parts.policies); greedy = argmax.
2. **TD** (§4.3 step 4): the critic of grl_bench.parts.critic with action coordinates f_ψ(a), f_ψ(a′)
   (FieldCritic with action_dim = d_e; MemoryUpdate, n-step replay, ARD as there).
3. **Embedding** (§4.2, §4.3 step 5): every ``embed_every`` decisions, ``embed_steps`` Adam
   steps on the InfoNCE loss of grl_bench.parts.infonce over a replay of (φ(s), a, Δ) with
   Δ = φ(s′) − φ(s) the outcome in φ-units; then the particles are re-embedded.

Rules the chapter leaves open, chosen here:

* **Positives** ("pairs with similar outcomes"): for an anchor transition (s, a, Δ), among
  the stored transitions of *other* primitives the ``outcome_neighbours`` nearest in φ(s)
  are "at similar s", and the one whose Δ is nearest gives a⁺
  (grl_bench.parts.infonce.outcome_positives). Negatives: every other primitive (the anchor's
  own row is left out of the denominator, the positive is in it). Anchors are drawn
  uniformly from the store; an anchor whose primitive is the only one stored is skipped.
* **Parametrisation**: ψ is an (n, d_e) table w with f_ψ(i) = w_i/‖w_i‖ — the unit sphere,
  so ⟨f, f′⟩ ∈ [−1, 1], the InfoNCE temperature has a fixed meaning and the action
  coordinates stay in [−1, 1] where the kernel's ``action_lengthscale`` is meaningful.
  The gradient goes through the normalisation (grl_bench.parts.infonce.sphere_normalise_backward).
  w is initialised to standard normal rows (uniform directions) from the agent's generator.
* **The moving target** (§4.4): each particle keeps the index of the primitive that made it,
  in the memory's tag (ParticleMemory.tags, which every field moves with its particle, whatever
  its solver or eviction rule; written after each critic update for the particles it inserted).
  When ψ changes every particle's action coordinates are rewritten to f_ψ of its label — and so
  are the action coordinates of the critic's stored replay transitions — and the field is
  refactored once (exact: O(N³); iterative: the residual recomputed, O(N² d); hence every
  ``embed_every`` decisions only). Particle values q_i are kept: the value stays with the
  primitive, the field is rebuilt around the moved points. A new particle's label is the
  primitive whose current embedding equals its action coordinates exactly (every point the
  critic sees is built from the current table); an exact tie of two rows — probability zero
  under the continuous initialisation — would go to the lower index.
* **Which primitive a vector is**: ``update`` receives action vectors; the agent remembers
  the indices of its last two training choices (the runner's SARSA order: a then a′) and
  checks that ``execute`` of them is what it was handed; otherwise it finds the index by
  exact identity with an ``execute`` output (identity only — never as a feature).
* **Exploration**: besides ε, the held random actions of the prototype (docs/design.md §9,
  lesson 4) in primitive form — with probability ``explore_hold_prob`` per training
  decision a uniformly random primitive is held for ``explore_hold_decisions`` decisions
  (0 turns it off and leaves the chapter's Boltzmann policy alone).
* **No ARD by default** (``ard_every=0``; the critic's option stays available): the first
  ARD fit took every lengthscale to its lower bound, the memory then filled (slower) and the
  score fell (measured: docs/agent_notes.md#learned_embedding).
* T and ε are fixed (no annealing); the embedding keeps training for the whole run.
* The chapter-literal variant: grl_bench.parts.critic.SEED_PRESET (online, 1-step) with
  ``explore_hold_prob=0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np
from numpy.typing import NDArray

from grl_bench.agent import Agent, TaskUnsupportedError
from grl_bench.config import AgentConfig, param, part
from grl_bench.field.kernel import Array
from grl_bench.parts.critic import FieldConfig, FieldCritic
from grl_bench.parts.infonce import (
    Adam,
    infonce_loss_and_grad,
    outcome_positives,
    sphere_normalise,
    sphere_normalise_backward,
)
from grl_bench.parts.policies import boltzmann_choice


@dataclass(frozen=True)
class LearnedEmbeddingConfig(AgentConfig):
    """Hyperparameters of the learned-embedding agent: the critic's, the policy's and the embedding's."""

    tuned_by = "leaderboards/tuning/learned_embedding"

    critic: FieldConfig = part(FieldConfig, gamma_rule="fixed", gamma=0.8172, noise_variance=0.4452,
                               signal_variance=1.090, fill_tau=0.9302, eta=0.2522)
    """The particle critic over (φ(s), f_ψ(a)), at its tuned values: γ fixed at 0.82, σ_f² 1.09 (hand
    4), η 0.25 (ARD off, the critic's default: it took every lengthscale to its lower bound at the
    first fit; module docstring, measured: docs/agent_notes.md#learned_embedding)."""
    embedding_dim: int = param(3, ge=1)
    """d_e, the dimension of the embedding f_ψ (points on the unit sphere of ℝ^{d_e})."""
    temperature: float = param(0.1, gt=0)
    """T of the Boltzmann policy softmax(Q⁺/T) over the embedded primitives."""
    epsilon: float = param(0.05, ge=0.0, le=1.0)
    """Probability of a uniformly random primitive (on top of Boltzmann)."""
    explore_hold_prob: float = param(0.1, ge=0.0, le=1.0)
    """Probability per training decision of starting to hold a uniformly random primitive (0 = off)."""
    explore_hold_decisions: int = param(10, ge=1)
    """How many decisions a held random primitive is kept."""
    infonce_temperature: float = param(0.2, gt=0)
    """τ of the InfoNCE loss (§4.2), on inner products of unit vectors."""
    embed_every: int = param(100, ge=1)
    """M: decisions between embedding updates (each ends with a re-embedding and an O(N³) refactor)."""
    embed_steps: int = param(20, ge=0)
    """Adam steps on the InfoNCE loss per embedding update."""
    embed_batch: int = param(64, ge=1)
    """Anchor transitions per Adam step."""
    embed_lr: float = param(0.05, gt=0)
    """Adam learning rate on the table w."""
    outcome_neighbours: int = param(32, ge=1)
    """Stored transitions of other primitives nearest in φ(s) that compete to be the positive."""
    outcome_capacity: int = param(4000, ge=2)
    """Transitions (φ(s), a, Δ) kept for the embedding loss (a ring buffer)."""


class OutcomeStore:
    """Ring buffer of (φ(s), primitive, Δ = φ(s′) − φ(s)) for the embedding loss."""

    def __init__(self, capacity: int, state_dim: int) -> None:
        self.capacity = capacity
        self.states = np.zeros((capacity, state_dim))
        self.outcomes = np.zeros((capacity, state_dim))
        self.primitives = np.zeros(capacity, dtype=np.int64)
        self.size = 0
        self.head = 0

    def add(self, phi_s: Array, primitive: int, outcome: Array) -> None:
        """Store one transition."""
        h = self.head
        self.states[h], self.primitives[h], self.outcomes[h] = phi_s, primitive, outcome
        self.head = (h + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def state_dict(self) -> dict[str, object]:
        """Arrays and pointers."""
        n = self.size
        return {"states": self.states[:n].copy(), "outcomes": self.outcomes[:n].copy(),
                "primitives": self.primitives[:n].copy(), "size": n, "head": self.head}

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Inverse of :meth:`state_dict`."""
        n = int(state["size"])  # type: ignore[call-overload]
        self.states[:n] = state["states"]
        self.outcomes[:n] = state["outcomes"]
        self.primitives[:n] = state["primitives"]
        self.size, self.head = n, int(state["head"])  # type: ignore[call-overload]


class LearnedEmbedding(Agent[LearnedEmbeddingConfig]):
    """RF-SARSA on an InfoNCE-learned embedding of opaque primitives (module docstring)."""

    name = "learned_embedding"
    Config = LearnedEmbeddingConfig
    description = "Solution 3 (§4): InfoNCE embedding of opaque primitives, RF-SARSA on the embedded points"

    def __init__(self, env: gymnasium.Env, config: LearnedEmbeddingConfig | None = None, seed: int = 0) -> None:
        super().__init__(env, config, seed)
        cfg = self.config
        self.n_primitives = len(self.info.primitives)
        if self.n_primitives < 2:
            raise TaskUnsupportedError(f"learned_embedding needs at least 2 primitives, the task has "
                                       f"{self.n_primitives}")
        d_e = cfg.embedding_dim
        self.weights = self.rng.standard_normal((self.n_primitives, d_e))
        self.embedding = sphere_normalise(self.weights)
        self.optimiser = Adam((self.n_primitives, d_e), lr=cfg.embed_lr)
        self.critic = FieldCritic(self.obs_dim, d_e, cfg.critic, self.rng, self.info.reward_dims)
        self.field = self.critic.field
        replay_cap = cfg.critic.replay_capacity if self.critic.replay is not None else 1
        self.replay_primitive = np.zeros(replay_cap, dtype=np.int64)
        self.replay_next_primitive = np.zeros(replay_cap, dtype=np.int64)
        self.outcomes = OutcomeStore(cfg.outcome_capacity, self.obs_dim)
        self.recent: list[int] = [-1, -1]  # indices of the last two training choices (a, a′)
        self.decisions = 0
        self.last_loss = float("nan")
        self.hold_remaining, self.hold_index = 0, 0  # held random primitive (exploration)

    # ---------------------------------------------------------------- primitives
    def _label_new_particles(self) -> None:
        """Tag every untagged particle (tag −1: inserted since the last call) with the primitive whose
        current embedding is exactly its action coordinates."""
        mem, n = self.field.memory, self.field.size
        new = np.flatnonzero(mem.tags[:n] < 0)
        if new.size == 0:
            return
        X = mem.points[new][:, self.field.action_dims]
        match = np.all(self.embedding[None, :, :] == X[:, None, :], axis=2)  # (new, n_primitives)
        if not np.all(match.any(1)):
            bad = X[int(np.flatnonzero(~match.any(1))[0])]
            raise RuntimeError(f"action coordinates {bad} are not the current embedding of any primitive")
        mem.tags[new] = np.argmax(match, axis=1)

    def _index_of(self, action: Array, hint: int) -> int:
        """The primitive index of an action vector this agent returned (module docstring)."""
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        prims = self.info.primitives
        for i in (hint, *self.recent):
            if i >= 0 and np.array_equal(prims.execute(i), action):
                return i
        for i in range(self.n_primitives):
            if np.array_equal(prims.execute(i), action):
                return i
        raise ValueError(f"action {action} is not one of the task's {self.n_primitives} primitives")

    # ---------------------------------------------------------------- policy
    def action_values(self, obs: Array) -> Array:
        """Q⁺(φ(s), f_ψ(i)) for every primitive i."""
        return self.critic.value(self.features(obs), self.embedding)

    def act(self, obs: Array, greedy: bool = False) -> Array:
        """ε-Boltzmann (or greedy) choice among the embedded primitives; returns execute(i)."""
        cfg = self.config
        if not greedy and self.hold_remaining == 0 and cfg.explore_hold_prob > 0 \
                and self.rng.random() < cfg.explore_hold_prob:
            self.hold_remaining, self.hold_index = cfg.explore_hold_decisions, int(self.rng.integers(self.n_primitives))
        if not greedy and self.hold_remaining > 0:
            self.hold_remaining -= 1
            i = self.hold_index
        else:
            i = boltzmann_choice(self.action_values(obs), cfg.temperature, cfg.epsilon, self.rng, greedy)
        if not greedy:
            self.recent = [self.recent[1], i]
        return np.array(self.info.primitives.execute(i), dtype=np.float64)

    def end_episode(self) -> None:
        """Stop holding a random primitive."""
        self.hold_remaining = 0

    # ---------------------------------------------------------------- learning
    def update(self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array,
               terminated: bool, episode_end: bool = False) -> dict[str, float]:
        """Field TD on the embedded points; every M decisions an embedding update and re-embedding."""
        cfg = self.config
        a = self._index_of(action, self.recent[0])
        a2 = self._index_of(next_action, self.recent[1])
        phi, phi2 = self.features(obs), self.features(next_obs)
        replay = self.critic.replay
        slot = replay.head if replay is not None else 0
        stats = self.critic.update(phi, self.embedding[a], reward, phi2, self.embedding[a2], terminated, episode_end)
        self._label_new_particles()
        if replay is not None:
            self.replay_primitive[slot], self.replay_next_primitive[slot] = a, a2
        self.outcomes.add(phi, a, phi2 - phi)
        self.decisions += 1
        if self.decisions % cfg.embed_every == 0 and cfg.embed_steps > 0:
            self.last_loss = self.train_embedding()
            self.reembed()
        return {**stats, "embedding_loss": self.last_loss}

    def train_embedding(self) -> float:
        """``embed_steps`` Adam steps on the InfoNCE loss; returns the mean loss (nan if no anchor)."""
        cfg = self.config
        st = self.outcomes
        n = st.size
        S, D, A = st.states[:n], st.outcomes[:n], st.primitives[:n]
        losses = []
        for _ in range(cfg.embed_steps):
            anchors = self.rng.integers(0, n, size=min(cfg.embed_batch, n))
            positives, valid = outcome_positives(S, A, D, anchors, cfg.outcome_neighbours)
            if not np.any(valid):
                break
            anchor_idx = A[anchors][valid]
            f = sphere_normalise(self.weights)
            loss, grad_f = infonce_loss_and_grad(f[anchor_idx], positives[valid], f, cfg.infonce_temperature,
                                                 anchor_idx)
            self.weights = self.optimiser.step(self.weights, sphere_normalise_backward(self.weights, grad_f))
            losses.append(loss)
        self.embedding = sphere_normalise(self.weights)
        return float(np.mean(losses)) if losses else float("nan")

    def reembed(self) -> None:
        """Move every particle (and stored replay transition) to f_ψ of its primitive; refactor once."""
        E = self.embedding
        f = self.field
        n, a = f.size, f.action_dims
        f.memory.points[:n, a] = E[f.memory.tags[:n]]
        replay = self.critic.replay
        if replay is not None:
            m = replay.size
            replay.z[:m, self.obs_dim:] = E[self.replay_primitive[:m]]
            replay.z_next[:m, self.obs_dim:] = E[self.replay_next_primitive[:m]]
        f.refactor()

    # ---------------------------------------------------------------- bookkeeping
    @property
    def particle_count(self) -> int:
        """Particles in Ω."""
        return self.field.size

    @property
    def particle_primitives(self) -> NDArray[np.int64]:
        """The primitive index of every active particle (a view)."""
        return self.field.memory.tags[: self.field.size]

    def state_dict(self) -> dict:
        """Generator, critic (with labels), embedding table and optimiser, stores, recent choices."""
        m = self.critic.replay.size if self.critic.replay is not None else 0
        return {**super().state_dict(), "critic": self.critic.state_dict(), "weights": self.weights.copy(),
                "embedding": self.embedding.copy(), "optimiser": self.optimiser.state_dict(),
                "outcomes": self.outcomes.state_dict(), "replay_primitive": self.replay_primitive[:m].copy(),
                "replay_next_primitive": self.replay_next_primitive[:m].copy(), "recent": list(self.recent),
                "decisions": self.decisions, "last_loss": self.last_loss,
                "hold": (self.hold_remaining, self.hold_index)}

    def load_state_dict(self, state: dict) -> None:
        """Inverse of state_dict."""
        super().load_state_dict(state)
        self.critic.load_state_dict(state["critic"])
        self.weights = np.array(state["weights"], dtype=np.float64)
        self.embedding = np.array(state["embedding"], dtype=np.float64)
        self.optimiser.load_state_dict(state["optimiser"])
        self.outcomes.load_state_dict(state["outcomes"])
        m = len(state["replay_primitive"])
        self.replay_primitive[:m] = state["replay_primitive"]
        self.replay_next_primitive[:m] = state["replay_next_primitive"]
        self.recent = list(state["recent"])
        self.decisions = int(state["decisions"])
        self.last_loss = float(state["last_loss"])
        self.hold_remaining, self.hold_index = (int(v) for v in state["hold"])
