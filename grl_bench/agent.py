"""The agent protocol, the agent registry and hyperparameter overrides (docs/design.md §2, §4).

Agents are found through the ``grl_bench.agents`` entry-point group (name → class);
this module never imports ``agents``. An agent learns about its task only from the
:class:`~grl_bench.envs.TaskInfo` and the spaces of the env it is handed.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import pickle
import re
import sys
from collections.abc import Mapping
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar, cast

import gymnasium
import numpy as np

from grl_bench.config import (  # noqa: F401 (re-exported)
    AgentConfig,
    build,
    canonical_options,
    field_docs,
    first_sentence,
    hyperparameters,
    option_pairs,
    part_fields,
)
from grl_bench.envs import TaskInfo, task_info
from grl_bench.field.kernel import Array
from grl_bench.field.langevin import LangevinChain

ENTRY_POINT_GROUP = "grl_bench.agents"


C = TypeVar("C", bound=AgentConfig)
"""An agent's config type."""


class TaskUnsupportedError(ValueError):
    """An agent cannot run this task (no oracle, no discrete action set, too few primitives, not a
    Box action space): bad input, reported by the CLI as one ``error:`` line, not a traceback."""


class Agent(abc.ABC, Generic[C]):
    """An agent: ``act`` then ``update`` in SARSA order (the runner chooses a′ before updating).

    Generic in its config: ``class X(Agent[XConfig])`` with ``Config = XConfig`` gives
    ``self.config`` the type ``XConfig``. Subclasses set ``name`` and ``Config`` and implement
    :meth:`act` and :meth:`update`.
    """

    name: ClassVar[str] = "agent"
    Config: ClassVar[type[AgentConfig]] = AgentConfig
    """The config class (the runtime twin of ``C``); ``__init__`` checks ``config`` against it."""
    description: ClassVar[str] = ""
    config: C

    def __init__(self, env: gymnasium.Env, config: C | None = None, seed: int = 0) -> None:
        if config is None:
            config = cast(C, self.Config())
        if not isinstance(config, self.Config):
            raise TypeError(f"{self.name} needs a {self.Config.__name__}, got {type(config).__name__}")
        self.config = config
        space = env.action_space
        if not isinstance(space, gymnasium.spaces.Box):
            raise TaskUnsupportedError(f"{self.name} needs a Box action space, got {space}")
        self.obs_dim = int(np.prod(env.observation_space.shape))
        self.action_dim = int(np.prod(space.shape))
        self.info: TaskInfo = task_info(env)
        self.episode_steps: int | None = episode_steps(env)
        """Control steps per episode (the env's time limit), or None when unknown."""
        self.rng = np.random.default_rng(seed)
        self.last_chain: LangevinChain | None = None

    def features(self, obs: Array) -> Array:
        """φ(s) = s / obs_scale, after checking ``obs`` is finite."""
        obs = np.asarray(obs, dtype=np.float64)
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation must be finite, got {obs}")
        return obs / self.info.obs_scale

    @abc.abstractmethod
    def act(self, obs: Array, greedy: bool = False) -> Array:
        """The action θ ∈ [-1, 1]^d_a for observation ``obs`` (greedy: evaluation mode)."""

    def update(
        self, obs: Array, action: Array, reward: float, next_obs: Array, next_action: Array, terminated: bool,
        episode_end: bool = False,
    ) -> dict[str, float]:
        """Learn from one decision; returns diagnostics (e.g. ``td_error``).

        ``terminated``: s′ is terminal (no bootstrap); ``episode_end``: the episode ends
        here (terminated or truncated), a boundary for n-step returns.
        """
        return {}

    def end_episode(self) -> None:
        """Called by the runner when a training episode ends."""

    def set_budget(self, decisions: int) -> None:
        """Called by the runner before training with the run's budget in decisions (⌈env steps /
        action repeat⌉). Agents whose schedule is a fraction of the run (the deep-RL warm-up) use it."""

    def set_action_repeat(self, repeat: int) -> None:
        """Called by the runner before training with the control steps a decision is held for.
        Agents that learn from the summed rather than the mean control-step reward use it; a field
        agent's critic learns the episode length in decisions from it (the discount rule
        ``critic.gamma_rule='episode'``)."""
        set_episode = getattr(getattr(self, "critic", None), "set_episode_decisions", None)
        if callable(set_episode) and self.episode_steps:
            set_episode(-(-self.episode_steps // max(int(repeat), 1)))

    @property
    def particle_count(self) -> int:
        """Particles in the agent's memory (0 for agents without a field)."""
        return 0

    def kernel_summary(self) -> dict[str, Any] | None:
        """The scale of the agent's field now (its critic's ``kernel_summary``), or None without one."""
        critic = getattr(self, "critic", None)
        summary = getattr(critic, "kernel_summary", None)
        return summary() if callable(summary) else None

    # ------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly (subclasses extend)."""
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.rng.bit_generator.state = state["rng"]

    def save(self, path: str | Path) -> None:
        """Pickle :meth:`state_dict` to ``path`` atomically."""
        from grl_bench.io import atomic_write_bytes

        atomic_write_bytes(Path(path), pickle.dumps({"agent": self.name, "state": self.state_dict()}))

    def load(self, path: str | Path) -> None:
        """Restore a state written by :meth:`save` (same agent and task)."""
        blob = pickle.loads(Path(path).read_bytes())
        if blob.get("agent") != self.name:
            raise ValueError(f"{path} holds a {blob.get('agent')!r} agent, not {self.name!r}")
        self.load_state_dict(blob["state"])


@functools.cache
def _agent_entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def agent_names() -> list[str]:
    """Names of every registered agent (nothing is imported)."""
    return sorted(_agent_entry_points())


def agent_registry() -> dict[str, type[Agent[Any]]]:
    """Agent classes by name (imports every agent module)."""
    return {name: agent_class(name) for name in agent_names()}


@functools.cache
def agent_class(name: str) -> type[Agent[Any]]:
    """The class of agent ``name``; a clear error listing valid names otherwise."""
    eps = _agent_entry_points()
    if name not in eps:
        raise KeyError(f"unknown agent {name!r}; valid agents: {', '.join(sorted(eps))}")
    return eps[name].load()  # type: ignore[no-any-return]


def parse_overrides(config_cls: type[AgentConfig], items: Mapping[str, Any] | list[str] | None) -> AgentConfig:
    """The typed config from ``key=value`` strings or a {name: value} dict (grl_bench.config.build)."""
    pairs = dict(items) if isinstance(items, Mapping) else option_pairs(items or [])
    return build(config_cls, pairs)


def agent_options(agent: str, items: Mapping[str, Any] | list[str] | None) -> dict[str, Any]:
    """Options of agent ``agent`` as a run records them (grl_bench.config.canonical_options): parsed
    and checked once, typed, under their shortest unambiguous names."""
    cls = agent_class(agent).Config
    pairs = dict(items) if isinstance(items, Mapping) else option_pairs(items or [])
    canonical = canonical_options(cls, pairs)
    build(cls, canonical)  # every value checked against its part's constraints
    return canonical


def episode_steps(env: gymnasium.Env) -> int | None:
    """The env's time limit in control steps: its spec's ``max_episode_steps``, else that of the
    first ``TimeLimit`` in its wrapper chain (the external adapter's envs carry no spec), else None."""
    steps = getattr(getattr(env, "spec", None), "max_episode_steps", None)
    inner: Any = env
    while steps is None and inner is not None:
        steps = getattr(inner, "_max_episode_steps", None)
        inner = getattr(inner, "env", None)
    return int(steps) if steps else None


def make_agent(name: str, env: gymnasium.Env, seed: int = 0,
               overrides: Mapping[str, Any] | list[str] | None = None) -> Agent[Any]:
    """Construct agent ``name`` for ``env`` with hyperparameter ``overrides``."""
    cls = agent_class(name)
    return cls(env, parse_overrides(cls.Config, overrides), seed=seed)


_SECTION = re.compile(r"\((Ch\. 7[^()]*)\)")
"""The chapter citation in an agent module docstring's first paragraph, e.g. ``(Ch. 7a §2.4, Solution 1)``."""


def describe_agent(name: str) -> dict[str, Any]:
    """What ``grl-bench describe NAME`` prints, read from the agent's declarations (nothing copied):
    its class, description, chapter section (the ``(Ch. 7…)`` citation of its module docstring's
    first paragraph, None for an agent that cites none), its config, the tuning page its defaults
    come from (``tuned_by``, None for hand defaults), its parts and every
    hyperparameter (:func:`grl_bench.config.hyperparameters`). KeyError for an unknown name (listing
    the valid ones); JSON-ready."""
    cls = agent_class(name)
    module = sys.modules.get(cls.__module__)
    head = ((module.__doc__ if module is not None else None) or "").strip().split("\n\n")[0]
    found = _SECTION.search(" ".join(head.split()))
    config = cls.Config
    own_docs = field_docs(config)
    parts = []
    for field, default in part_fields(config).items():
        plain = type(default)()
        changed = {f.name: getattr(default, f.name) for f in dataclasses.fields(default)
                   if getattr(default, f.name) != getattr(plain, f.name)}
        parts.append({"name": field, "config": type(default).__name__, "module": type(default).__module__,
                      "doc": first_sentence(own_docs.get(field, "") or (type(default).__doc__ or "")),
                      "defaults_changed": changed})
    return {
        "agent": name,
        "class": f"{cls.__module__}.{cls.__qualname__}",
        "description": cls.description,
        "section": found.group(1) if found else None,
        "module_doc": first_sentence(head),
        "config": f"{config.__module__}.{config.__qualname__}",
        "tuned_by": config.tuned_by,
        "parts": parts,
        "hyperparameters": [{"name": h.name, "option": h.option, "type": h.type, "default": h.default,
                             "constraint": h.rule or None,
                             "search": h.search.text() if h.search is not None else None,
                             "doc": h.summary, "docstring": h.doc}
                            for h in hyperparameters(config)],
    }
