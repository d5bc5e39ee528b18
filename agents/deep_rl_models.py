"""The networks and the replay memory behind ``sac`` and ``td3`` (agents/deep_rl.py): skrl model
classes, SAC's tanh-squashed Gaussian policy, the per-call PRNG key source and a seeded NumPy
replay memory.

* **SAC's policy** (:class:`SquashedGaussianMixin`, Haarnoja et al. 2018, App. C):
  a = c + h·tanh(u), u ~ N(μ(s), σ(s)²), with
  log π(a|s) = log N(u; μ, σ²) − Σ_d [log h + 2 (log 2 − u_d − softplus(−2 u_d))].
* **Networks** (:func:`_model_classes`): ReLU MLPs; SAC's log σ is mapped into
  [lo, hi] by lo + (hi − lo)·½(1 + tanh(x)); TD3's actor is c + h·tanh(x); the critic is Q(s, a).
* **Fresh noise** (:class:`KeyStream`): every policy call gets a new key through skrl's
  state-preprocessor slot, because skrl's mixins keep their key in Python state, which a
  ``jax.jit`` trace freezes into a constant.
* **Replay** (:class:`SeededMemory`): skrl's ``RandomMemory`` rule (a circular buffer, uniform
  batches without replacement) in NumPy, sampled from the agent's generator.
* **Target update** (:class:`JitPolyak`): θ ← (1 − ρ) θ + ρ θ_net as one compiled call.

Importing this module before jax sets a one-thread CPU-only XLA client (agents/deep_rl.py,
"Threads").
"""

from __future__ import annotations

import os
import sys

if "jax" not in sys.modules:  # must precede the first jax import to take effect
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    os.environ.setdefault("PJRT_NPROC", "1")  # size of the XLA CPU client's intra-op thread pool
    if "xla_cpu_multi_thread_eigen" not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false").strip()

from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

try:
    import flax
    import flax.linen as nn
    import jax
    import jax.numpy as jnp
    from skrl import config as skrl_config
    from skrl.memories.jax import RandomMemory
    from skrl.models.jax import DeterministicMixin, Model
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(f"the sac/td3 baselines need skrl with JAX: pip install 'grl-bench[baselines]' ({exc})") from exc

CPU = jax.devices("cpu")[0]
skrl_config.jax.device = CPU


# ---------------------------------------------------------------------- networks
@jax.jit
def _polyak(target: Any, source: Any, polyak: Any) -> Any:
    return jax.tree_util.tree_map(lambda t, s: polyak * s + (1 - polyak) * t, target, source)


class JitPolyak:
    """skrl's soft target update θ ← (1 − ρ) θ + ρ θ_net as one compiled call instead of one eager op per leaf."""

    def update_parameters(self, model: Any, *, polyak: float = 1.0) -> None:
        """Hard copy when ρ = 1, else the soft update (Model.update_parameters)."""
        if polyak == 1:
            self.state_dict = self.state_dict.replace(params=model.state_dict.params)
        else:
            self.state_dict = self.state_dict.replace(
                params=_polyak(self.state_dict.params, model.state_dict.params, jnp.float32(polyak)))


def _mlp(x: Any, hidden: tuple[int, ...], init: Any) -> Any:
    for h in hidden:
        x = nn.relu(nn.Dense(h, kernel_init=init)(x))
    return x


def _initialisers(orthogonal: bool) -> tuple[Any, Any]:
    """(hidden, output) kernel initialisers: SimBa's orthogonal ones (gain √2 before a ReLU, 1 for
    a head), or Flax's default (LeCun normal) for both."""
    if orthogonal:
        return nn.initializers.orthogonal(float(np.sqrt(2.0))), nn.initializers.orthogonal(1.0)
    default = nn.initializers.lecun_normal()
    return default, default


LOG_SQRT_2PI = 0.5 * float(np.log(2.0 * np.pi))


@jax.jit
def _squashed_gaussian(loc: Any, log_std: Any, centre: float, half: float,
                       key: Any) -> tuple[Any, Any, Any, Any]:
    """a = c + h·tanh(u), u ~ N(loc, σ²); log π(a) with the tanh change of variables (Haarnoja et al. 2018, App. C)."""
    log_std = jnp.broadcast_to(log_std, loc.shape)
    std = jnp.exp(log_std)
    eps = jax.random.normal(key, loc.shape)
    u = loc + std * eps
    log_prob = -0.5 * eps**2 - log_std - LOG_SQRT_2PI
    log_prob -= jnp.log(half) + 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))  # log |da/du|
    return centre + half * jnp.tanh(u), log_prob.sum(axis=-1, keepdims=True), centre + half * jnp.tanh(loc), log_std


class SquashedGaussianMixin:
    """A skrl model mixin (the ``GaussianMixin`` interface) for SAC's tanh-squashed Gaussian policy.

    skrl's ``GaussianMixin`` samples an unsquashed Gaussian and leaves the box to clipping; on
    this suite's box-bounded tasks that policy's mean ran into a corner of the box and its σ
    grew without bound (measured: docs/agent_notes.md#deep_rl). This mixin is SAC's own policy class.

    The sampling key comes from ``inputs["states"]`` when present (see :class:`KeyStream`),
    so the reparameterisation noise is fresh in skrl's compiled policy loss too; skrl's mixins
    read their key from Python state, which a ``jax.jit`` trace freezes into a constant.
    """

    def __init__(self, *, low: float, high: float) -> None:
        self._sq = ((high + low) / 2.0, (high - low) / 2.0)
        flax.linen.Module.__post_init__(self)  # as skrl's mixins: the Model's own __init__ bypasses Flax's

    def act(self, inputs: dict[str, Any], *, role: str = "",
            params: Any = None) -> tuple[Any, dict[str, Any]]:
        """Sample actions; outputs carry ``log_prob``, ``mean_actions`` (the squashed mean) and ``log_std``."""
        key = inputs.get("states")
        if key is None:
            raise ValueError("SquashedGaussianMixin needs a PRNG key in inputs['states'] (KeyStream)")
        loc, outputs = self.apply(self.state_dict.params if params is None else params, inputs, role)
        centre, half = self._sq
        actions, log_prob, mean, log_std = _squashed_gaussian(loc, outputs["log_std"], centre, half, key)
        outputs.update(log_prob=log_prob, mean_actions=mean, log_std=log_std, stddev=jnp.exp(log_std))
        return actions, outputs


class KeyStream:
    """skrl's "state preprocessor" slot used as a key source: returns a fresh PRNG key per call.

    The tasks have no separate state (``state_space=None``), so skrl passes ``None`` through
    this preprocessor into every policy input (acting, the critic target's next actions and
    the policy loss); the key is drawn from the agent's generator, so the agent's seed (and a
    saved state) determines it.
    """

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, states: Any, train: bool = False, inverse: bool = False) -> Any:
        """A raw threefry key [0, k], k uniform on 32 bits."""
        return np.array([0, self.rng.integers(0, 2**32)], dtype=np.uint32)


def _model_classes(hidden: tuple[int, ...], low: float, high: float, min_log_std: float,
                   max_log_std: float, orthogonal: bool) -> tuple[type, type, type]:
    """ReLU MLPs of widths ``hidden``: SAC's squashed Gaussian policy with a state-dependent log σ,
    mapped into [min_log_std, max_log_std] by lo + (hi − lo)·½(1 + tanh(x)) (SimBa's
    NormalTanhPolicy); TD3's deterministic actor, its output tanh-scaled to the box; the Q critic
    on [s, a].

    The constructors keep skrl's signature: Flax clones a module by calling it with its fields.
    """
    centre, half = (high + low) / 2.0, (high - low) / 2.0
    hidden_init, head_init = _initialisers(orthogonal)

    class GaussianActor(JitPolyak, SquashedGaussianMixin, Model):  # type: ignore[misc]
        def __init__(self, observation_space: Any, state_space: Any, action_space: Any, device: Any,
                     **kwargs: Any) -> None:
            Model.__init__(self, observation_space=observation_space, state_space=state_space,
                           action_space=action_space, device=device, **kwargs)
            SquashedGaussianMixin.__init__(self, low=low, high=high)

        @nn.compact
        def __call__(self, inputs: dict[str, Any], role: str) -> tuple[Any, dict[str, Any]]:
            z = _mlp(inputs["observations"], hidden, hidden_init)
            raw = nn.Dense(self.num_actions, kernel_init=head_init)(z)
            log_std = min_log_std + (max_log_std - min_log_std) * 0.5 * (1.0 + nn.tanh(raw))
            return nn.Dense(self.num_actions, kernel_init=head_init)(z), {"log_std": log_std}

    class DeterministicActor(JitPolyak, DeterministicMixin, Model):  # type: ignore[misc]
        def __init__(self, observation_space: Any, state_space: Any, action_space: Any, device: Any,
                     **kwargs: Any) -> None:
            Model.__init__(self, observation_space=observation_space, state_space=state_space,
                           action_space=action_space, device=device, **kwargs)
            DeterministicMixin.__init__(self, clip_actions=False)

        @nn.compact
        def __call__(self, inputs: dict[str, Any], role: str) -> tuple[Any, dict[str, Any]]:
            x = nn.Dense(self.num_actions, kernel_init=head_init)(_mlp(inputs["observations"], hidden, hidden_init))
            return centre + half * nn.tanh(x), {}

    class Critic(JitPolyak, DeterministicMixin, Model):  # type: ignore[misc]
        def __init__(self, observation_space: Any, state_space: Any, action_space: Any, device: Any,
                     **kwargs: Any) -> None:
            Model.__init__(self, observation_space=observation_space, state_space=state_space,
                           action_space=action_space, device=device, **kwargs)
            DeterministicMixin.__init__(self)

        @nn.compact
        def __call__(self, inputs: dict[str, Any], role: str) -> tuple[Any, dict[str, Any]]:
            x = jnp.concatenate([inputs["observations"], inputs["taken_actions"]], axis=-1)
            return nn.Dense(1, kernel_init=head_init)(_mlp(x, hidden, hidden_init)), {}

    return GaussianActor, DeterministicActor, Critic


class SeededMemory(RandomMemory):  # type: ignore[misc]
    """skrl's ``RandomMemory`` (uniform batches without replacement, a circular buffer of
    ``memory_size`` transitions) kept in NumPy and drawing from the agent's generator.

    skrl stores the buffer as JAX arrays, so every write copies the whole buffer and every
    batch is a chain of eager gathers (timed: docs/agent_notes.md#deep_rl), and it samples
    with NumPy's global generator. The sampling rule is unchanged.
    """

    def __init__(self, rng: np.random.Generator, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        if self.num_envs != 1:
            raise ValueError("SeededMemory holds one environment's transitions")
        self._rng = rng
        self.batches_drawn = 0
        """Batches sampled so far: one per gradient step of skrl's update loop."""

    def create_tensor(self, name: str, *, size: Any, dtype: Any = None, keep_dimensions: bool = False) -> bool:
        """A (memory_size, size) NumPy buffer (NaN-filled for floats, as skrl's)."""
        if size is None:
            return False
        if keep_dimensions:
            raise NotImplementedError("keep_dimensions is not used by SAC/TD3")
        from skrl.utils.spaces.jax import compute_space_size

        width = compute_space_size(size, occupied_size=True)
        dt = np.dtype(dtype if dtype is not None else np.float32)
        if name in self.tensors:
            if self.tensors[name].shape[-1] != width or self.tensors[name].dtype != dt:
                raise ValueError(f"tensor {name!r} exists with another size or dtype")
            return False
        buf = np.zeros((self.memory_size, width), dtype=dt)
        if np.issubdtype(dt, np.floating):
            buf[:] = np.nan
        self.tensors[name] = buf
        return True

    def add_samples(self, **tensors: Any) -> None:
        """Store one transition (arrays of shape (1, size)) at the write index; wrap when full."""
        for name, tensor in tensors.items():
            if name in self.tensors and tensor is not None:
                self.tensors[name][self.memory_index] = np.asarray(tensor).reshape(-1)
        self.memory_index += 1
        if self.memory_index >= self.memory_size:
            self.memory_index = 0
            self.filled = True

    def sample(self, names: list[str], *, batch_size: int, mini_batches: int = 1,
               sequence_length: int = 1) -> list[list[Any]]:
        """A uniform batch (without replacement unless ``replacement``), as RandomMemory.sample."""
        if sequence_length != 1:
            raise NotImplementedError("sequence sampling is not used by SAC/TD3")
        size = len(self)
        if self._replacement:
            indexes = self._rng.integers(0, size, batch_size)
        else:
            indexes = self._rng.choice(size, min(batch_size, size), replace=False)
        self.sampling_indexes = indexes
        self.batches_drawn += 1
        return self.sample_by_index(names=names, indexes=indexes, mini_batches=mini_batches)

    def sample_by_index(self, names: list[str], *, indexes: Any, mini_batches: int = 1) -> list[list[Any]]:
        """The rows ``indexes`` of each named tensor (None for a tensor that does not exist)."""
        batches = np.array_split(indexes, mini_batches) if mini_batches > 1 else [indexes]
        return [[self.tensors[n][b] if n in self.tensors else None for n in names] for b in batches]

    def state_dict(self) -> dict[str, Any]:
        """The stored rows (all of them once the buffer has wrapped), the indices and the batch count."""
        rows = self.memory_size if self.filled else self.memory_index
        return {"tensors": {k: v[:rows].copy() for k, v in self.tensors.items()}, "filled": self.filled,
                "memory_index": self.memory_index, "batches_drawn": self.batches_drawn}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict` (rows not stored stay NaN, as in a fresh buffer)."""
        for k, v in state["tensors"].items():
            buf = self.tensors[k]
            if v.ndim != 2 or v.shape[1] != buf.shape[1] or v.shape[0] > buf.shape[0]:
                raise ValueError(f"replay tensor {k!r} has shape {v.shape}, this agent's {buf.shape}")
            buf[:] = np.nan if np.issubdtype(buf.dtype, np.floating) else 0
            buf[:v.shape[0]] = v
        self.filled = bool(state["filled"])
        self.memory_index = int(state["memory_index"])
        self.batches_drawn = int(state["batches_drawn"])


def _to_numpy(tree: Any) -> list[np.ndarray]:
    return [np.array(leaf) for leaf in jax.tree_util.tree_leaves(tree)]


def _from_numpy(like: Any, leaves: list[np.ndarray]) -> Any:
    ref = jax.tree_util.tree_leaves(like)
    if len(ref) != len(leaves) or any(np.shape(r) != np.shape(x) for r, x in zip(ref, leaves, strict=True)):
        raise ValueError("saved parameters do not match this agent's networks (other task or hidden sizes?)")
    return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(like),
                                        [jnp.asarray(x, dtype=r.dtype) for r, x in zip(ref, leaves, strict=True)])
