"""What a recording draws, as plain arrays: the slices of the field, colours, and the scene's geometry.

No rerun here: these functions turn a field, an env and its MuJoCo model into the numbers that
:mod:`grl_bench.harness.recording` (the field's 2-D views) and
:mod:`grl_bench.harness.recording_world` (the 3-D rollout) log, so tests can recompute every
logged value.

* **Action slice.** Q⁺(φ(s), θ) on θ = (θ_0, θ_1, 0, …, 0): θ_0 and θ_1 at the G cell centres
  low + (j + ½)(high − low)/G of the action box, every other action coordinate 0 (for d_a = 1
  a single row, θ_1 ≡ 0). Pixel [i, j] holds θ_0 = centre j, θ_1 = centre i.
* **Arena slice.** max over a set A of actions of Q⁺ with the agent placed at each (x, y) cell
  centre of the arena, the other observation coordinates kept. For the ARD RBF kernel the
  kernel factorises over the state and action blocks, k((φ, θ), z_i) = k_s(φ, φ_i) k_θ(θ, θ_i)/σ_f²,
  so all G²·|A| values cost about one G² evaluation: Q⁺ = m₀ + σ_f² (K_s ∘ α) K_θᵀ.
* **Colours.** viridis over the values' own min…max (a constant gets the middle colour).
* **Scene.** Body poses as MuJoCo gives them (xpos, xquat in wxyz); kinematic chains from the
  model's body tree; walls and floors from the world body's geoms (the reasons are in each
  function's docstring).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from grl_bench.envs import ArenaLayout, TaskInfo
from grl_bench.field.kernel import ARDRBFKernel, Array, sq_dist_rows, state_action_points

_VIRIDIS = np.array([[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 145, 140],
                     [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]], dtype=np.float64)

GEOM_PLANE, GEOM_BOX = 0, 6
"""MuJoCo's geom type codes (``mjtGeom``) of a plane and a box."""
WALL_HALF_HEIGHT = 0.05
"""Half height (m) of a wall drawn from an arena layout alone (no MuJoCo model): the navigation
model's walls are this high."""
FLOOR_HALF_THICKNESS = 0.001
"""A floor plane is drawn as a box this thin (m), its top face on the plane."""


# ---------------------------------------------------------------------------------- grids
def action_grid(grid: int, low: float = -1.0, high: float = 1.0) -> Array:
    """The G cell centres low + (j + ½)(high − low)/G of one action coordinate, shape (G,)."""
    return low + (np.arange(grid) + 0.5) * (high - low) / grid


def action_slice_points(phi: Array, action_dim: int, grid: int, low: float = -1.0, high: float = 1.0) -> Array:
    """Augmented points (φ(s), θ) of the action slice, shape (rows·G, len(φ) + d_a), row-major.

    θ_0 runs along a row, θ_1 down the rows (rows = G, or 1 with θ_1 ≡ 0 when d_a = 1); the
    other action coordinates are 0.
    """
    phi = np.asarray(phi, dtype=np.float64).reshape(-1)
    c = action_grid(grid, low, high)
    rows = c if action_dim >= 2 else np.zeros(1)
    t1, t0 = np.meshgrid(rows, c, indexing="ij")
    theta = np.zeros((t0.size, action_dim))
    theta[:, 0] = t0.reshape(-1)
    if action_dim >= 2:
        theta[:, 1] = t1.reshape(-1)
    return state_action_points(phi, theta)


def action_slice_values(field: Any, phi: Array, action_dim: int, grid: int, low: float = -1.0,
                        high: float = 1.0) -> Array:
    """Q⁺ on the action slice as logged at ``action/heatmap``: float32, shape (G, G) (or (1, G))."""
    Z = action_slice_points(phi, action_dim, grid, low, high)
    rows = grid if action_dim >= 2 else 1
    return np.asarray(field.value(Z), dtype=np.float64).reshape(rows, grid).astype(np.float32)


def arena_layout(env: Any) -> ArenaLayout | None:
    """The arena of a navigation env, ``env.unwrapped.task_info.arena`` (a typed
    :class:`~grl_bench.envs.ArenaLayout`), or None when the task has none."""
    info = getattr(getattr(env, "unwrapped", env), "task_info", None)
    return info.arena if isinstance(info, TaskInfo) else None


def arena_grid(layout: ArenaLayout, grid: int) -> tuple[Array, Array]:
    """The (x, y) cell centres of a G×G grid over the arena's bounds, shapes (G,), (G,)."""
    b = layout.bounds
    return action_grid(grid, b.x_min, b.x_max), action_grid(grid, b.y_min, b.y_max)


def _bounds(layout: ArenaLayout) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) of the arena's bounds."""
    b = layout.bounds
    return (b.x_min, b.y_min, b.x_max, b.y_max)


def arena_slice_values(field: Any, features: Callable[[Array], Array], obs: Array, layout: ArenaLayout,
                       actions: Array, grid: int) -> Array:
    """max over ``actions`` of Q⁺ with the agent at each arena cell centre, float32 (G, G).

    Pixel [i, j] is x = centre j, y = centre i of :func:`arena_grid`; the observation is ``obs``
    with the agent moved there (its ``layout.position_obs_indices`` coordinates replaced).
    For the ARD RBF kernel, k((φ, θ), z_i) = k_s(φ, φ_i) k_θ(θ, θ_i)/σ_f² factorises, so all
    G²·|A| values cost about one G² evaluation: Q⁺ = m₀ + σ_f² (K_s ∘ α) K_θᵀ; other kernels
    go through ``field.value``.
    """
    xs, ys = arena_grid(layout, grid)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    xy = np.stack([xx.reshape(-1), yy.reshape(-1)], axis=1)
    obs = np.asarray(obs, dtype=np.float64).reshape(-1)
    batch = np.repeat(obs[None, :], xy.shape[0], axis=0)
    batch[:, list(layout.position_obs_indices)] = xy
    phi = np.asarray(features(batch), dtype=np.float64)
    if phi.shape != (batch.shape[0], field.state_dim):
        phi = np.stack([np.asarray(features(o), dtype=np.float64).reshape(-1) for o in batch])
    actions = np.atleast_2d(np.asarray(actions, dtype=np.float64))
    sd = field.state_dim
    if isinstance(field.kernel, ARDRBFKernel) and field.size:
        inv = np.exp(-field.kernel.log_lengthscales)
        Zm = field.memory.Z
        k_s = np.exp(-0.5 * sq_dist_rows(phi * inv[:sd], Zm[:, :sd] * inv[:sd]))
        k_a = np.exp(-0.5 * sq_dist_rows(actions * inv[sd:], Zm[:, sd:] * inv[sd:]))
        q = field.prior_mean + field.kernel.signal_variance * ((k_s * field.alpha) @ k_a.T)
    else:
        q = np.stack([field.value(np.hstack([phi, np.broadcast_to(a, (phi.shape[0], a.shape[0]))]))
                      for a in actions], axis=1)
    return q.max(axis=1).reshape(grid, grid).astype(np.float32)


def value_colors(values: Array) -> Array:
    """RGB uint8 colours (viridis) of ``values`` scaled to their own min…max, shape (n, 3)."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.size == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    lo, hi = float(v.min()), float(v.max())
    t = (v - lo) / (hi - lo) if hi > lo else np.full_like(v, 0.5)
    x = np.linspace(0.0, 1.0, _VIRIDIS.shape[0])
    return np.stack([np.interp(t, x, _VIRIDIS[:, c]) for c in range(3)], axis=1).round().astype(np.uint8)


def _entity_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name) or "body"


def _depth_range(img: Array) -> tuple[float, float]:
    lo, hi = float(np.min(img)), float(np.max(img))
    return (lo, hi) if hi > lo else (lo - 0.5, lo + 0.5)


# ---------------------------------------------------------------------------------- scene
def pose_reader(u: Any) -> Callable[[], tuple[Array, Array]]:
    """A function returning fresh copies of (xpos (n, 3), xquat (n, 4) wxyz) of ``u.body_poses()``'s bodies.

    When ``u`` has a dm_control ``physics`` whose bodies of those names give exactly what
    ``body_poses()`` gives (checked here), they are read from MuJoCo's data by index — the same
    numbers without the per-call name lookups; otherwise ``body_poses()`` is called.
    """
    if not hasattr(u, "body_poses"):
        return lambda: (np.zeros((0, 3)), np.zeros((0, 4)))

    def slow() -> tuple[Array, Array]:
        _, xpos, xquat = u.body_poses()
        return np.array(xpos, dtype=np.float64), np.array(xquat, dtype=np.float64)

    names, xpos, xquat = u.body_poses()
    physics = getattr(u, "physics", None)
    try:
        ids = np.array([physics.model.name2id(n, "body") for n in names], dtype=np.int64)  # type: ignore[union-attr]
        data = physics.data  # type: ignore[union-attr]
        same = np.array_equal(data.xpos[ids], xpos) and np.array_equal(data.xquat[ids], xquat)
    except Exception:  # noqa: BLE001 — no usable physics: use the env's accessor
        return slow
    if not same:
        return slow
    return lambda: (data.xpos[ids], data.xquat[ids])  # fancy indexing copies


def _model(u: Any) -> Any:
    """The dm_control model of ``u.physics``, or None."""
    return getattr(getattr(u, "physics", None), "model", None)


@dataclass(frozen=True)
class KinematicChains:
    """The line strips of the kinematic chains through a task's ``body_poses()`` bodies.

    A chain is a maximal run b_0, b_1, … of those bodies (in ``body_poses()`` order) in which
    each body is the MuJoCo parent of the next (``body_parentid``), continued to the first site
    of its last body when it has one (the reacher's fingertip): the points are the bodies'
    origins — the joints — and the tip. Bodies hanging from the world each on their own (the
    point masses, the navigation agent) make no chain, since a strip of one point shows nothing.

    Attributes:
        bodies: per chain, the indices of its bodies in ``body_poses()`` order.
        tips: per chain, the MuJoCo id of its tip site, or -1 for none.
    """

    bodies: tuple[tuple[int, ...], ...]
    tips: tuple[int, ...]

    @cached_property
    def _gather(self) -> tuple[int, Array, list[Array]]:
        """(n: the bodies used, tip site ids, per chain its rows of [xpos[:n]; site_xpos[tips]])."""
        n = 1 + max(max(b) for b in self.bodies)
        tip_ids = np.array([t for t in self.tips if t >= 0], dtype=np.int64)
        rows, k = [], 0
        for idx, tip in zip(self.bodies, self.tips, strict=True):
            rows.append(np.array([*idx, *([n + k] if tip >= 0 else [])], dtype=np.int64))
            k += tip >= 0
        return n, tip_ids, rows

    def strips(self, xpos: Array, site_xpos: Array | None) -> list[Array]:
        """The chains' points, one (m, 3) array each, from the bodies' ``xpos`` (n, 3) and
        MuJoCo's ``site_xpos`` (all sites; None when no chain has a tip)."""
        n, tip_ids, rows = self._gather
        pts = np.asarray(xpos, dtype=np.float64)[:n]
        if tip_ids.size and site_xpos is not None:
            pts = np.concatenate([pts, site_xpos[tip_ids]])
        return [pts[r] for r in rows]


def kinematic_chains(u: Any) -> KinematicChains | None:
    """The :class:`KinematicChains` of ``u`` (an unwrapped env with ``body_poses()`` and a
    dm_control ``physics``), or None when it has none (no model, or no chain of two points)."""
    model = _model(u)
    if model is None or not hasattr(u, "body_poses"):
        return None
    try:
        ids = [int(model.name2id(n, "body")) for n in u.body_poses()[0]]
        parent = np.asarray(model.body_parentid)
        site_body = np.asarray(model.site_bodyid)
    except Exception:  # noqa: BLE001 — a model without these names: no chain
        return None
    runs: list[list[int]] = []
    for k, b in enumerate(ids):
        if runs and parent[b] == ids[runs[-1][-1]]:
            runs[-1].append(k)
        else:
            runs.append([k])
    bodies, tips = [], []
    for run in runs:
        sites = np.flatnonzero(site_body == ids[run[-1]])
        tip = int(sites[0]) if sites.size else -1
        if len(run) + (tip >= 0) >= 2:
            bodies.append(tuple(run))
            tips.append(tip)
    return KinematicChains(tuple(bodies), tuple(tips)) if bodies else None


@dataclass(frozen=True)
class Boxes:
    """Boxes in world coordinates, as ``rr.Boxes3D`` takes them.

    Attributes:
        centers: (n, 3) m.
        half_sizes: (n, 3) m.
        quaternions: (n, 4), xyzw (rerun's order).
        colors: (n, 4) RGBA uint8.
    """

    centers: Array
    half_sizes: Array
    quaternions: Array
    colors: Array

    def key(self) -> bytes:
        """The boxes as bytes (to log them only when they change)."""
        return b"".join(np.ascontiguousarray(a, dtype=np.float64).tobytes()
                        for a in (self.centers, self.half_sizes, self.quaternions, self.colors))


def _rgba(rgba: Array) -> Array:
    return np.clip(np.round(np.asarray(rgba, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8).reshape(-1, 4)


def _world_geoms(model: Any, geom_type: int) -> Array:
    """Ids of the geoms of type ``geom_type`` fixed to the world body (body 0)."""
    return np.flatnonzero((np.asarray(model.geom_bodyid) == 0) & (np.asarray(model.geom_type) == geom_type))


def wall_boxes(u: Any, layout: ArenaLayout | None = None) -> Boxes | None:
    """The walls and obstacles of a scene, or None when it has none.

    From the MuJoCo model when there is one: its box geoms fixed to the world body that take
    part in contacts (``contype`` or ``conaffinity`` ≠ 0) — what a body bumps into; markers such
    as the navigation start square do not collide and are left out. Pose, half sizes and colour
    are the geom's own (the world body's frame is the world frame, so ``geom_pos``/``geom_quat``
    are world coordinates). Without a model, the ``layout``'s walls and obstacles, extruded to
    z ∈ [0, 2·WALL_HALF_HEIGHT] and coloured grey (walls) and brown (obstacles).
    """
    model = _model(u)
    if model is not None:
        ids = _world_geoms(model, GEOM_BOX)
        ids = ids[(np.asarray(model.geom_contype)[ids] != 0) | (np.asarray(model.geom_conaffinity)[ids] != 0)]
        if ids.size:
            return Boxes(np.array(model.geom_pos[ids], dtype=np.float64),
                         np.array(model.geom_size[ids], dtype=np.float64),
                         np.array(model.geom_quat[ids], dtype=np.float64)[:, [1, 2, 3, 0]],
                         _rgba(model.geom_rgba[ids]))
    if layout is None or not layout.rectangles():
        return None
    rects = layout.rectangles()
    h = WALL_HALF_HEIGHT
    colors = [[102, 102, 115, 255]] * len(layout.walls) + [[140, 77, 64, 255]] * len(layout.obstacles)
    return Boxes(np.array([[*r.centre, h] for r in rects], dtype=np.float64),
                 np.array([[*r.half_size, h] for r in rects], dtype=np.float64),
                 np.tile([0.0, 0.0, 0.0, 1.0], (len(rects), 1)), np.array(colors, dtype=np.uint8))


def floor_boxes(u: Any) -> Boxes | None:
    """The finite floor planes of the MuJoCo model (plane geoms of the world body with sizes > 0;
    an infinite plane has size 0) as boxes FLOOR_HALF_THICKNESS thin whose top face is the
    plane, or None."""
    model = _model(u)
    if model is None:
        return None
    ids = _world_geoms(model, GEOM_PLANE)
    size = np.asarray(model.geom_size, dtype=np.float64)
    ids = ids[(size[ids, 0] > 0) & (size[ids, 1] > 0)]
    if not ids.size:
        return None
    quat = np.array(model.geom_quat[ids], dtype=np.float64)  # wxyz
    normal = np.stack([_rotate_z(q) for q in quat])  # the plane's normal: its frame's z axis
    centers = np.array(model.geom_pos[ids], dtype=np.float64) - FLOOR_HALF_THICKNESS * normal
    half = np.column_stack([size[ids, 0], size[ids, 1], np.full(ids.size, FLOOR_HALF_THICKNESS)])
    return Boxes(centers, half, quat[:, [1, 2, 3, 0]], _rgba(model.geom_rgba[ids]))


def _rotate_z(q: Array) -> Array:
    """The z axis of the frame of unit quaternion q = (w, x, y, z)."""
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def scene_extent(*boxes: Boxes | None, points: Array | None = None) -> tuple[Array, float] | None:
    """(centre (3,), radius) of the axis-aligned hull of the boxes (their centres ± half sizes)
    and the points, or None when there is nothing (to aim the 3-D view's camera)."""
    lo, hi = [], []
    for b in boxes:
        if b is not None and len(b.centers):
            r = np.linalg.norm(b.half_sizes, axis=1, keepdims=True)  # covers any rotation
            lo.append((b.centers - r).min(axis=0))
            hi.append((b.centers + r).max(axis=0))
    if points is not None and np.asarray(points).size:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        lo.append(p.min(axis=0))
        hi.append(p.max(axis=0))
    if not lo:
        return None
    a, b = np.min(lo, axis=0), np.max(hi, axis=0)
    return 0.5 * (a + b), float(max(0.5 * np.linalg.norm(b - a), 1e-3))
