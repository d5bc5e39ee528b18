"""The rollout part of a recording: the 3-D view "rollout" (``world/…``) and the arena's geometry and path.

:class:`RolloutLog` is owned by :class:`~grl_bench.harness.recording.RerunRecorder` and logs what
the training env's MuJoCo scene does, in the recorder's stream and on its timelines
(``env_steps``, ``decision``); the geometry comes from :mod:`grl_bench.harness.recording_views`.

Entity paths (3-D view "rollout", z up; tasks with ``body_poses()``):

``world/bodies/<name>`` (``<name>`` from ``body_poses()``, e.g. ``mass0``, ``link1``)
    ``Transform3D`` per training control step: translation = MuJoCo ``xpos``, rotation =
    ``xquat`` converted from MuJoCo's wxyz to rerun's xyzw; ``world/bodies/<name>/marker`` is a
    static point that moves with it.
``world/chain``
    ``LineStrips3D`` per training control step: the kinematic chains through the bodies
    (:class:`~grl_bench.harness.recording_views.KinematicChains`: joint to joint along MuJoCo's
    body tree, ending at the last body's site — the reacher's arm from its base to the
    fingertip). Tasks whose bodies hang from the world one by one (point masses, navigation)
    have none.
``world/walls``, ``world/floor``
    ``Boxes3D`` (solid): the scene's walls and obstacles — the world body's colliding box geoms,
    or the arena layout's rectangles without a model — and its finite floor planes, in the
    model's colours (:func:`~grl_bench.harness.recording_views.wall_boxes`, ``floor_boxes``).
    Logged at an episode start when they changed (once in practice).
``world/trajectory``
    ``LineStrips3D``: the current training episode's path, one strip per body — only that
    episode's, since the entity is overwritten: a row with no strips at the episode's first
    control step clears it, a row at every decision holds the path so far (every control
    step's position, thinned to at most ``TRAJECTORY_POINTS`` evenly strided points, first and
    latest kept), and a row at the episode's end (or at ``close`` for an unfinished one) holds
    every control step's position. The viewer shows the latest row: the path up to the cursor.
``world/target``
    ``Points3D``: the target / flag (geoms named ``target*``/``flag*``, or the env's
    ``flag_position``), a row per episode.

Navigation tasks also get (2-D view "arena"; with the task's ``TaskInfo.arena``):

``arena/bounds`` (``LineStrips2D``), ``arena/obstacles`` (``Boxes2D``: the walls and the
    obstacles), ``arena/flag`` (``Points2D``, radius = flag radius): logged whenever they change
    (once per episode at most).
``arena/trajectory``
    ``LineStrips2D``: the first body's (x, y), in the same rows as ``world/trajectory`` (the
    current episode's path).

Control steps, chains and trajectory rows are buffered and sent in columns (``send_columns``)
at each episode end and every ``flush_every`` control steps: a row per control step through
``rec.log`` would cost more than the physics step it records.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

from grl_bench.envs import ArenaLayout
from grl_bench.field.kernel import Array
from grl_bench.harness.recording_views import (
    Boxes,
    KinematicChains,
    _bounds,
    _entity_name,
    arena_layout,
    floor_boxes,
    kinematic_chains,
    pose_reader,
    wall_boxes,
)


def strip_array(strips: list[Array], dim: int) -> pa.Array:
    """Line strips (each an (m, dim) array) as rerun's ``LineStrip{dim}D`` arrow array: one
    concatenation instead of rerun's conversion strip by strip, which costs more than the
    physics step of a control step when a row is sent per step."""
    dtype = (rr.components.LineStrip3DBatch if dim == 3 else rr.components.LineStrip2DBatch)._ARROW_DATATYPE
    flat = (np.concatenate([np.asarray(s, dtype=np.float32).reshape(-1, dim) for s in strips]) if strips
            else np.zeros((0, dim), dtype=np.float32))
    offsets = np.zeros(len(strips) + 1, dtype=np.int32)
    offsets[1:] = np.cumsum([len(s) for s in strips])
    inner = pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), type=dtype.value_type)
    return pa.ListArray.from_arrays(pa.array(offsets), inner, type=dtype)


TRAJECTORY_POINTS = 200
"""At most this many points per body in a decision's ``world/trajectory`` row (the episode's
path evenly thinned): a row per decision of the whole path so far would grow the file with the
square of the episode length."""


class RolloutLog:
    """Logs the training env's bodies, chains, walls, trajectory and target (module docstring).

    Args:
        rec: the recording stream.
        counts: the recorder's row counts; ``"control_steps"`` is added to here.
    """

    def __init__(self, rec: rr.RecordingStream, counts: dict[str, int]) -> None:
        self.rec = rec
        self.counts = counts
        self.layout: ArenaLayout | None = None
        self.body_names: list[str] | None = None
        self.scene: dict[str, Boxes] = {}
        """The latest walls and floor logged (path → boxes), to aim the 3-D view."""
        self._u: Any = None
        self._poses: Callable[[], tuple[Array, Array]] = lambda: (np.zeros((0, 3)), np.zeros((0, 4)))
        self._chains: KinematicChains | None = None
        self._site_xpos: Callable[[], Array | None] = lambda: None
        self._target_geoms: list[int] | None = None
        self._last_static: dict[str, bytes] = {}
        self._episode_pos = np.zeros((0, 0, 3))
        """The current episode's positions, (capacity, n_bodies, 3); the first ``_episode_n`` rows hold it."""
        self._episode_n = 0
        # buffers sent with send_columns: control steps (poses, chains) and trajectory rows
        self._st_t: list[int] = []
        self._st_d: list[int] = []
        self._st_pos: list[Array] = []
        self._st_quat: list[Array] = []
        self._st_chain: list[list[Array]] = []
        self._tr_t: list[int] = []
        self._tr_d: list[int] = []
        self._tr_strips: list[list[Array]] = []

    # ------------------------------------------------------------------ setup
    def setup(self, u: Any, layout: ArenaLayout | None, arena_width: float) -> None:
        """Static styles of the world's entities (``u``: any env of the task, unwrapped)."""
        self.layout = layout
        if hasattr(u, "body_poses"):
            self.body_names = [_entity_name(n) for n in u.body_poses()[0]]
        rec = self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name in self.body_names or []:
            rec.log(f"world/bodies/{name}/marker", rr.Points3D([[0.0, 0.0, 0.0]], radii=rr.Radius.ui_points(4.0),
                                                               colors=[[230, 160, 60]]), static=True)
        # lines in UI points: as visible in the navigation arena (2 m) as on the reacher's table (0.6 m)
        rec.log("world/trajectory", rr.LineStrips3D.from_fields(radii=rr.Radius.ui_points(1.5),
                                                                colors=[[230, 160, 60]]), static=True)
        rec.log("world/chain", rr.LineStrips3D.from_fields(radii=rr.Radius.ui_points(3.0),
                                                           colors=[[90, 170, 240]]), static=True)
        rec.log("world/target", rr.Points3D.from_fields(radii=0.02, colors=[[200, 60, 60]]), static=True)
        if layout is not None:
            rec.log("arena/trajectory", rr.LineStrips2D.from_fields(radii=0.004 * arena_width, draw_order=20.0,
                                                                    colors=[[230, 160, 60]]), static=True)

    def attach(self, u: Any) -> None:
        """Read poses, chains and sites from the training env ``u`` (unwrapped) from now on."""
        self._u = u
        self._poses = pose_reader(u)
        self._chains = kinematic_chains(u) if self.body_names is not None else None
        data = getattr(getattr(u, "physics", None), "data", None)
        self._site_xpos = lambda: None
        if self._chains is not None and data is not None and any(t >= 0 for t in self._chains.tips):
            self._site_xpos = lambda: data.site_xpos  # a view: strips() copies the tips

    # ------------------------------------------------------------------ events
    def episode_start(self, env_steps: int, decision: int) -> None:
        """A new training episode (its first control step): the target, the scene if it
        changed, the arena's geometry, and an empty trajectory row."""
        u = self._u
        target = self._targets(u)
        if target is not None:
            self.rec.log("world/target", rr.Points3D(target))
        if self.layout is not None:
            # the task may hand over a new TaskInfo (and arena) with an episode; the view's bounds
            # stay those of the first
            self.layout = arena_layout(u) or self.layout
        for path, boxes in (("world/walls", wall_boxes(u, self.layout)), ("world/floor", floor_boxes(u))):
            if boxes is not None:
                self._log_changed(path, boxes.key(), lambda b=boxes: rr.Boxes3D(
                    centers=b.centers, half_sizes=b.half_sizes, quaternions=b.quaternions, colors=b.colors,
                    fill_mode="solid"))
                self.scene[path] = boxes
        if self.layout is not None:
            self._log_arena(self.layout)
        self._episode_n = 0
        if self.body_names is not None:
            self._tr_t.append(env_steps)
            self._tr_d.append(decision)
            self._tr_strips.append([])

    def control_step(self, env_steps: int, decision: int) -> None:
        """Buffer the bodies' poses and chains (and the position for the episode's path)."""
        if self.body_names is None:
            return
        pos, quat = self._poses()
        self._st_t.append(env_steps)
        self._st_d.append(decision)
        self._st_pos.append(pos)
        self._st_quat.append(quat)
        if self._chains is not None:
            self._st_chain.append(self._chains.strips(pos, self._site_xpos()))
        if self._episode_n == self._episode_pos.shape[0]:  # grow by doubling
            grown = np.zeros((max(64, 2 * self._episode_n), *np.shape(pos)))
            if self._episode_n:
                grown[:self._episode_n] = self._episode_pos[:self._episode_n]
            self._episode_pos = grown
        self._episode_pos[self._episode_n] = pos
        self._episode_n += 1

    @property
    def buffered(self) -> int:
        """Control steps buffered and not yet sent."""
        return len(self._st_t)

    def decision(self, env_steps: int, decision: int) -> None:
        """A trajectory row: the current episode's path so far, thinned to TRAJECTORY_POINTS."""
        n = self._episode_n
        if not n:
            return
        stride = -(-n // TRAJECTORY_POINTS)
        idx = np.arange(0, n, stride)
        if idx[-1] != n - 1:
            idx = np.append(idx, n - 1)
        self._trajectory_row(env_steps, decision, self._episode_pos[idx])

    def episode_end(self, env_steps: int, decision: int) -> None:
        """The finished (or, at ``close``, unfinished) episode's whole path."""
        if self._episode_n:
            self._trajectory_row(env_steps, decision, self._episode_pos[:self._episode_n].copy())
            self._episode_n = 0

    def _trajectory_row(self, env_steps: int, decision: int, pos: Array) -> None:
        """Buffer a ``world/trajectory`` row of ``pos`` (T, n_bodies, 3)."""
        self._tr_t.append(env_steps)
        self._tr_d.append(decision)
        self._tr_strips.append([pos[:, b] for b in range(pos.shape[1])])

    # ------------------------------------------------------------------ helpers
    def _log_arena(self, lay: ArenaLayout) -> None:
        x0, y0, x1, y1 = _bounds(lay)
        self._log_changed("arena/bounds", np.array(_bounds(lay)).tobytes(), lambda: rr.LineStrips2D(
            [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]], colors=[[200, 200, 200]], radii=0.003 * (x1 - x0)))
        rects = lay.rectangles()  # the walls and the obstacles
        centres = np.array([r.centre for r in rects], dtype=np.float64).reshape(-1, 2)
        half_sizes = np.array([r.half_size for r in rects], dtype=np.float64).reshape(-1, 2)
        self._log_changed("arena/obstacles", np.concatenate([centres, half_sizes]).tobytes(), lambda: rr.Boxes2D(
            centers=centres, half_sizes=half_sizes, colors=[[120, 120, 130]], draw_order=5.0))
        flag, r = lay.flag, lay.flag_radius
        self._log_changed("arena/flag", np.append(flag, r).tobytes(), lambda: rr.Points2D(
            [flag], radii=r, colors=[[220, 50, 50]], draw_order=30.0))

    def _log_changed(self, path: str, key: bytes, make: Callable[[], Any]) -> None:
        if self._last_static.get(path) != key:
            self._last_static[path] = key
            self.rec.log(path, make())

    def _targets(self, u: Any) -> Array | None:
        flag = getattr(u, "flag_position", None)
        if flag is not None:
            p = np.asarray(flag() if callable(flag) else flag, dtype=np.float64).reshape(-1)
            return np.append(p[:3], np.zeros(max(0, 3 - p.shape[0])))[None, :]
        physics = getattr(u, "physics", None)
        if physics is None:
            return None
        if self._target_geoms is None:
            m = physics.model
            names = [m.id2name(i, "geom") or "" for i in range(m.ngeom)]
            self._target_geoms = [i for i, n in enumerate(names) if n.startswith(("target", "flag"))]
        if not self._target_geoms:
            return None
        return np.array(physics.data.geom_xpos[self._target_geoms], dtype=np.float64)

    def flush(self) -> None:
        """Send the buffered control steps and trajectory rows in columns."""
        rec = self.rec
        if self._st_t:
            idx = [rr.TimeColumn("env_steps", sequence=self._st_t), rr.TimeColumn("decision", sequence=self._st_d)]
            self.counts["control_steps"] += len(self._st_t)
            pos = np.stack(self._st_pos)
            quat = np.stack(self._st_quat)[..., [1, 2, 3, 0]]  # MuJoCo wxyz -> rerun xyzw
            for b, name in enumerate(self.body_names or []):
                rec.send_columns(f"world/bodies/{name}", indexes=idx,
                                 columns=rr.Transform3D.columns(translation=pos[:, b], quaternion=quat[:, b]))
            if self._st_chain:
                rec.send_columns("world/chain", indexes=idx, columns=rr.LineStrips3D.columns(
                    strips=strip_array([s for row in self._st_chain for s in row], 3)).partition(
                        [len(r) for r in self._st_chain]))
            self._st_t, self._st_d, self._st_pos, self._st_quat, self._st_chain = [], [], [], [], []
        if self._tr_t:
            idx = [rr.TimeColumn("env_steps", sequence=self._tr_t), rr.TimeColumn("decision", sequence=self._tr_d)]
            lengths = [len(r) for r in self._tr_strips]
            rec.send_columns("world/trajectory", indexes=idx, columns=rr.LineStrips3D.columns(
                strips=strip_array([s for row in self._tr_strips for s in row], 3)).partition(lengths))
            if self.layout is not None:
                rec.send_columns("arena/trajectory", indexes=idx, columns=rr.LineStrips2D.columns(
                    strips=strip_array([row[0][:, :2] for row in self._tr_strips if row], 2)).partition(
                        [min(n, 1) for n in lengths]))
            self._tr_t, self._tr_d, self._tr_strips = [], [], []
