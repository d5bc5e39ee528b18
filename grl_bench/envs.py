"""Task protocol, task registry and ``make_env`` (docs/design.md §1, §5).

Task families are found through the ``grl_bench.tasks`` entry-point group: each
entry point is a function returning a list of :class:`TaskSpec`. This module never
imports ``tasks`` itself — the same door a third-party package uses.

Every env made here carries a :class:`TaskInfo` on ``env.unwrapped.task_info``: what
an agent may learn about the task (observation scales, the hand-made discrete set
f_A⁺, the opaque primitive set, the oracle policy, how it is scored, and for a planar
navigation task the arena's geometry as an :class:`ArenaLayout`).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from importlib.metadata import entry_points
from typing import Any, ClassVar

import gymnasium
import numpy as np

from grl_bench.field.kernel import Array

ENTRY_POINT_GROUP = "grl_bench.tasks"
EXTERNAL_ENTRY_POINT_GROUP = "grl_bench.external"


class LeanMujocoEnv(gymnasium.Env[Array, Array]):
    """Base of the own families' lean Gymnasium envs: each steps a dm_control ``Physics`` with
    ``mujoco.mj_step`` directly. It holds what they share: the render mode check, the raw
    MjModel/MjData pointers, RGB frames from the family's camera and the body poses that
    recordings draw. A family sets ``CAMERA``, ``FRAME`` and ``metadata`` and calls :meth:`_attach`."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}
    CAMERA: ClassVar[str] = "fixed"
    """The MJCF camera of :meth:`render`."""
    FRAME: ClassVar[tuple[int, int]] = (240, 320)
    """(height, width) of a rendered frame."""

    def _attach(self, physics: Any, render_mode: str | None, pose_bodies: Sequence[str]) -> None:
        """Check ``render_mode``, keep ``physics`` and its raw pointers, and name the bodies of
        :meth:`body_poses`."""
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not one of (None, 'rgb_array')")
        self.render_mode = render_mode
        self.physics = physics
        self._model = physics.model.ptr
        self._data = physics.data.ptr
        self._pose_names = list(pose_bodies)
        self._pose_ids = [physics.model.name2id(n, "body") for n in pose_bodies]

    def render(self) -> Array | None:  # type: ignore[override]
        """An RGB frame from ``CAMERA`` (needs MUJOCO_GL=egl or similar); None unless ``rgb_array``."""
        if self.render_mode != "rgb_array":
            return None
        height, width = self.FRAME
        return self.physics.render(height=height, width=width, camera_id=self.CAMERA)

    def body_poses(self) -> tuple[list[str], Array, Array]:
        """(names, xpos (n, 3), xquat (n, 4) wxyz) of the moving bodies, for recordings."""
        ids = self._pose_ids
        return list(self._pose_names), self._data.xpos[ids].copy(), self._data.xquat[ids].copy()


def primitive_vectors(d: int, seed: int) -> Array:
    """The vectors of an opaque primitive set on [−1, 1]^d: ±e_i and ±e_i/2 for each axis i, then
    random directions scaled to the box, max(16, 4d) in all, shuffled (generator ``seed``; each
    task family passes its own, so the sets of two families of the same d differ)."""
    rng = np.random.default_rng(seed)
    n = max(16, 4 * d)
    eye = np.eye(d)
    vecs = [s * eye[i] for i in range(d) for s in (1.0, -1.0, 0.5, -0.5)][:n]
    while len(vecs) < n:
        v = rng.standard_normal(d)
        vecs.append(v / np.abs(v).max())
    return np.array(vecs)[rng.permutation(n)]


class PrimitiveActions:
    """An opaque set of n primitive actions, exposed to agents as indices 0..n−1 only.

    ``execute(i)`` returns the action vector the env must be sent for index i; a
    learning agent that claims to use opaque primitives (Ch. 7a §4) must treat that
    vector as a black box and never use it as a feature.
    """

    def __init__(self, vectors: Array) -> None:
        self._vectors = np.asarray(vectors, dtype=np.float64)
        self._vectors.setflags(write=False)

    def __len__(self) -> int:
        return int(self._vectors.shape[0])

    def execute(self, index: int) -> Array:
        """The env action of primitive ``index``."""
        if not 0 <= index < len(self):
            raise IndexError(f"primitive index {index} not in [0, {len(self)})")
        return self._vectors[index]


@dataclass(frozen=True)
class Rect:
    """A named axis-aligned rectangle [x_min, x_max] × [y_min, y_max] (metres)."""

    name: str
    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self) -> None:
        if not (self.x_min <= self.x_max and self.y_min <= self.y_max):
            raise ValueError(f"rectangle {self.name!r} has x_min > x_max or y_min > y_max: {self}")

    @property
    def centre(self) -> tuple[float, float]:
        """Centre (x, y)."""
        return (0.5 * (self.x_min + self.x_max), 0.5 * (self.y_min + self.y_max))

    @property
    def half_size(self) -> tuple[float, float]:
        """Half extents (x, y)."""
        return (0.5 * (self.x_max - self.x_min), 0.5 * (self.y_max - self.y_min))

    def as_array(self) -> Array:
        """(x_min, x_max, y_min, y_max), the order of the fields."""
        return np.array([self.x_min, self.x_max, self.y_min, self.y_max])


@dataclass(frozen=True)
class ArenaLayout:
    """The geometry of a planar navigation arena: what a planner, the recorder or a test may draw.

    A task fills it and hands it over as :attr:`TaskInfo.arena`; ``grl_bench.harness.recording`` draws
    it (bounds, walls and obstacles, flag) and maps the field over it.

    Attributes:
        bounds: the free floor, as a rectangle (the walls lie outside it).
        walls: the outer walls.
        obstacles: the interior box obstacles.
        flag: flag centre (x, y).
        flag_radius: success radius around the flag centre (> 0).
        start_centre: centre of the start square.
        start_half_size: half-size of the start square.
        body_radius: the agent's radius (obstacles are inflated by it for planning).
        position_obs_indices: the observation coordinates that hold the agent's (x, y).
    """

    bounds: Rect
    walls: tuple[Rect, ...]
    obstacles: tuple[Rect, ...]
    flag: tuple[float, float]
    flag_radius: float
    start_centre: tuple[float, float]
    start_half_size: float
    body_radius: float
    position_obs_indices: tuple[int, int] = (0, 1)

    def __post_init__(self) -> None:
        if not self.flag_radius > 0:
            raise ValueError(f"flag_radius={self.flag_radius} must be > 0")

    def rectangles(self) -> tuple[Rect, ...]:
        """Walls and obstacles together."""
        return self.walls + self.obstacles

    def rectangle_array(self) -> Array:
        """All walls and obstacles as rows (x_min, x_max, y_min, y_max)."""
        return np.stack([r.as_array() for r in self.rectangles()])


@dataclass(frozen=True)
class TaskInfo:
    """What an agent may know about a task, handed over by the env.

    Attributes:
        obs_scale: per-dimension scale s_d; the kernel sees φ(s) = s / obs_scale, so a
            unit lengthscale resolves what matters for the reward.
        discrete_actions: the hand-made set f_A⁺ as rows of action vectors (Ch. 7 baseline),
            or None when the task has none.
        primitives: the opaque primitive set (Ch. 7a §4).
        oracle: a scripted controller, observation → action, or None.
        score: ``"return"`` (sum of rewards) or ``"spl"`` (navigation).
        action_low: lower bound of every action coordinate.
        action_high: upper bound of every action coordinate.
        arena: the arena of a planar navigation task (:class:`ArenaLayout`), else None.
        reward_dims: indices of the observation that decide the reward on their own (the
            reacher's target − fingertip), or () when the task marks none; the kernel rule
            ``lengthscale_rule='sqrt_rest'`` keeps them at the base lengthscale.
        task_id: the grl-bench id the env was made as (set by :func:`make_env`, which replaces
            ``env.unwrapped.task_info``, so a task's ``task_info`` must be a plain attribute; an
            adapter's wrapped env has no Gymnasium spec to name it), or "" for an env made otherwise.
    """

    obs_scale: Array
    discrete_actions: Array | None
    primitives: PrimitiveActions
    oracle: Callable[[Array], Array] | None
    score: str = "return"
    action_low: float = -1.0
    action_high: float = 1.0
    arena: ArenaLayout | None = None
    reward_dims: tuple[int, ...] = ()
    task_id: str = ""


@dataclass(frozen=True)
class TaskSpec:
    """One registered task id.

    Attributes:
        id: versioned id, e.g. ``grl_bench/PointMass-d4-v0``.
        family: task family (``point_mass``, ``reacher``, ``navigation``, ``external``).
        entry_point: ``module:EnvClass`` of the Gymnasium env.
        action_dim: d_a.
        kwargs: constructor arguments of the env.
        max_episode_steps: control steps per episode.
        default_action_repeat: control steps one decision is held for, by default.
        tags: e.g. ``benchmarking``, ``testing``.
        reference_policy: which policy gives the top of the normalised score
            (``oracle`` or ``published_max``).
    """

    id: str
    family: str
    entry_point: str
    action_dim: int
    kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int = 1000
    default_action_repeat: int = 8
    tags: tuple[str, ...] = ()
    reference_policy: str = "oracle"


@functools.cache
def task_registry() -> dict[str, TaskSpec]:
    """All task specs from the ``grl_bench.tasks`` entry points, by id."""
    specs: dict[str, TaskSpec] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        for spec in ep.load()():
            if spec.id in specs:
                raise RuntimeError(f"task id {spec.id!r} registered twice (entry point {ep.name!r})")
            specs[spec.id] = spec
    return specs


def task_spec(task_id: str) -> TaskSpec:
    """The spec of ``task_id``; a clear error listing valid ids otherwise."""
    reg = task_registry()
    if task_id in reg:
        return reg[task_id]
    ext = _external_spec(task_id)
    if ext is not None:
        return ext
    raise KeyError(
        f"unknown task id {task_id!r}; valid ids: {', '.join(sorted(reg))}, "
        "dm_control/<domain>-<task>-v0 (dm_control suite), or a registered Gymnasium id with a Box action space"
    )


def _external_spec(task_id: str) -> TaskSpec | None:
    """Specs for ``dm_control/<domain>-<task>-v0`` and other Gymnasium Box-action ids."""
    for ep in entry_points(group=EXTERNAL_ENTRY_POINT_GROUP):
        spec = ep.load()(task_id)
        if spec is not None:
            return spec
    return None


def listed_external_ids() -> list[str]:
    """The external ids the suite lists by default (``grl-bench list``, ``grl-bench references``).

    Each ``grl_bench.external`` entry point is a function ``task_id -> TaskSpec | None``; the
    ids it lists are its ``listed_ids`` attribute (none if it has no such attribute).
    """
    ids: list[str] = []
    for ep in entry_points(group=EXTERNAL_ENTRY_POINT_GROUP):
        ids += [i for i in getattr(ep.load(), "listed_ids", ()) if i not in ids]
    return ids


def register_gymnasium_envs() -> None:
    """Register every spec with Gymnasium (lazy string entry points: no task import here)."""
    for spec in task_registry().values():
        if spec.id not in gymnasium.registry:
            gymnasium.register(
                id=spec.id,
                entry_point=spec.entry_point,
                max_episode_steps=spec.max_episode_steps,
                kwargs=dict(spec.kwargs),
            )


def make_env(task_id: str, seed: int | None = None, **kwargs: Any) -> gymnasium.Env:
    """A Gymnasium env for any grl-bench id (own or external) with ``task_info`` attached.

    ``kwargs`` go to the env's constructor. ``seed`` is not a constructor argument: it seeds the
    env's generators the Gymnasium way, i.e. ``make_env(id, seed=s)`` is ``env = make_env(id)``
    followed by ``env.reset(seed=s)``, ``env.action_space.seed(s)`` and
    ``env.observation_space.seed(s)``. The env is returned after that first reset, and every later
    ``env.reset()`` without a seed continues the seeded generator, so the same seed gives the same
    sequence of episodes (and of ``action_space.sample()``). ``seed=None`` leaves the env unseeded.
    """
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    spec = task_spec(task_id)
    if spec.family == "external":
        # Built by the adapter's ``module:function``, never registered here: external ids are
        # the sources' own (shimmy registers ``dm_control/...``), so ours would clash.
        import importlib

        module_name, _, function_name = spec.entry_point.partition(":")
        make = getattr(importlib.import_module(module_name), function_name)
        env = make(**{**spec.kwargs, **kwargs})
    else:
        if spec.id not in gymnasium.registry:
            gymnasium.register(
                id=spec.id, entry_point=spec.entry_point, max_episode_steps=spec.max_episode_steps,
                kwargs=dict(spec.kwargs),
            )
        env = gymnasium.make(spec.id, **kwargs)
    info = getattr(env.unwrapped, "task_info", None)
    if not isinstance(info, TaskInfo):
        raise TypeError(f"env of {task_id!r} has no TaskInfo on env.unwrapped.task_info")
    env.unwrapped.task_info = replace(info, task_id=spec.id)  # type: ignore[attr-defined]
    if seed is not None:
        env.reset(seed=int(seed))
        env.action_space.seed(int(seed))
        env.observation_space.seed(int(seed))
    return env


def task_info(env: gymnasium.Env) -> TaskInfo:
    """The :class:`TaskInfo` of a grl-bench env."""
    return env.unwrapped.task_info  # type: ignore[no-any-return, attr-defined]
