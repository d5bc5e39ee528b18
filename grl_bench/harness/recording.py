"""A rerun recording (``.rrd``) of a run: field heatmaps, Langevin chains, rollouts, scalars.

:class:`RerunRecorder` implements the runner's ``Recorder`` protocol and writes a file with its
own ``rerun.RecordingStream`` (never the global one), so no viewer is needed while the run
goes; open the file afterwards with ``rerun PATH.rrd``. ``grl-bench run --record PATH.rrd``
and ``grl-bench demo`` use it. The values it logs come from
:mod:`grl_bench.harness.recording_views`; the 3-D rollout (``world/…``, and the arena's geometry
and path) is logged by :mod:`grl_bench.harness.recording_world`, whose docstring lists those
entity paths.

Timelines: ``env_steps`` (sequence; the env step count after the event) and ``decision``
(sequence; the decision an event belongs to — control steps of decision t carry t, the
evaluations carry the number of decisions done). Every row has both. Defaults:
``heatmap_every=50`` decisions, ``grid=32``, ``render_every=500`` decisions.

Entity paths
------------

Q⁺ over the action slice (the 2-D view "action slice"; agents with a field only, i.e.
``agent.critic.field``):

``action/heatmap``
    ``DepthImage`` (float32, G×G, colormap viridis scaled to the image's own min…max) of
    Q⁺(φ(s), θ) on the slice θ = (θ_0, θ_1, 0, …, 0): θ_0 and θ_1 at the centres of a G×G grid
    over the action box, every other action coordinate 0 (for d_a = 1 a single row, θ_1 ≡ 0).
    Pixel [i, j] holds θ_0 = centre j, θ_1 = centre i (:func:`action_grid`); a static
    ``Transform3D`` maps pixels onto action coordinates, so everything under ``action/`` is in
    units of θ. The values are exact float32 casts of :func:`action_slice_values` — hover a
    pixel to read Q⁺ (shown as a depth "in m"). Logged every ``heatmap_every`` decisions at the
    decision's state s_t, and at each evaluation at the latest training state (the zero
    observation before the first decision). The same row carries ``AnyValues`` ``obs`` (the
    raw observation s) and ``phi`` (φ(s)), so the slice can be recomputed.
``action/particles``
    ``Points2D``: every particle of Ω at its action coordinates (θ_0, θ_1) — particles of all
    states, projected — coloured by value q_i (viridis over the memory's own min…max). Logged
    with each heatmap.
``action/chains``
    ``LineStrips2D``: the C chains (θ_0, θ_1 of every step, K+1 points each) of the Langevin
    run (``agent.last_chain``) that chose the action executed at decision t — the run one of
    whose points is that action, so it is drawn at the state s_t it was sampled at. Decisions
    whose action was not sampled by a chain (held random exploration) have no row.
``action/chains/start``, ``action/chains/end``
    ``Points2D``: θ_0 (green) and θ_K (red) of each chain, same rows.
``action/taken``
    ``Points2D`` (white): the executed action a_t, on every decision.

Navigation tasks (the task's ``TaskInfo.arena``, a typed :class:`~grl_bench.envs.ArenaLayout`;
2-D view "arena"; the agent's (x, y) are the observation coordinates
``arena.position_obs_indices``):

``arena/value``
    ``DepthImage`` (float32, G×G) of max_{a ∈ A} Q⁺(φ(s with the agent at (x, y)), a) over the
    arena's (x, y) cell centres, the other observation coordinates taken from s_t; A is the
    task's discrete set f_A⁺ (``arena_actions="discrete"``, the default, when the task has
    one) or the executed action a_t alone (``"taken"``) (:func:`arena_slice_values`). Static
    transform to arena coordinates; same rows as ``action/heatmap``, also with ``obs``/``phi``.
``arena/particles``
    ``Points2D``: particles at their state's (x, y), coloured by value, with each heatmap.
``arena/bounds``, ``arena/obstacles``, ``arena/flag``, ``arena/trajectory``
    the arena's geometry and the current episode's path (:mod:`grl_bench.harness.recording_world`).

``camera/frame``
    ``Image`` (RGB uint8) of ``env.unwrapped.render()`` every ``render_every`` decisions (own
    2-D view "camera"). If the env was made without a render mode but lists ``rgb_array``, the
    mode is switched on for the call and restored; if rendering is unavailable or fails, a
    one-line notice is printed once and frames are skipped. (A frame costs tens of ms with
    software EGL — hence the sparse default.)

Scalars (``Scalars``; one time-series view each, present only when the agent reports the
quantity — :attr:`RerunRecorder.series`):

``scalars/train/episode_return`` (a row per training episode),
``scalars/train/td_error`` (``stats['td_error']``, a row per decision),
``scalars/train/particles`` (particle count, a row per decision),
``scalars/train/langevin_acceptance`` (``chain.acceptance``, a row per ``action/chains`` row),
``scalars/eval/mean_score`` and ``scalars/eval/normalised_score`` (a row per evaluation; the
normalised one only when the task has references), ``scalars/field/…`` (the field's scale at
each evaluation: geometric-mean lengthscale of each block, m₀).

A default blueprint lays these out: the action-slice view (and the arena view for navigation)
and the camera on the left, the rollout 3-D view in the middle, the time series on the right,
the time panel on ``env_steps``. Scrub the time panel to see the field, chains and bodies at
any point of training.

Reading a view
--------------

* **action slice**: bright = high Q⁺ at this state; the chains (from green starts) should
  climb toward bright regions, and one of them ends (red) at the executed action (white) —
  greedy evaluation takes the best point instead. Particles of other states show too, so
  their colours need not match the background. Heatmap and particles update every
  ``heatmap_every`` decisions (the view keeps the latest), chains and the action on every
  decision. The vertical axis points down (rerun's 2-D convention): θ_1 grows downward.
* **arena**: the greedy value map over positions with obstacles (boxes) and the flag
  (circle); y grows downward as above.
* **rollout**: the bodies (orange points) and the arm's links (blue line) at every control
  step, the walls and floor, the current episode's path up to the cursor, and the episode's
  target (red).
* **time series**: training returns and the normalised evaluation score (the learning
  curve), the TD error (signed), the memory's growth to capacity, the Langevin acceptance
  (1 without the MALA correction).

Cost and determinism: the recorder evaluates the field directly (``critic.field.value``) and
never calls ``agent.act`` or draws from the agent's or the env's generators, so a recorded run
gives the same result file as an unrecorded one; control steps and per-decision rows are
buffered and sent in columns. ``benchmarks/perf_recording.py`` measures the overhead.
"""

from __future__ import annotations

import os
import sys
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from grl_bench.envs import ArenaLayout
from grl_bench.field.kernel import Array
from grl_bench.harness.recording_views import (
    KinematicChains,
    _bounds,
    _depth_range,
    action_grid,
    action_slice_points,
    action_slice_values,
    arena_grid,
    arena_layout,
    arena_slice_values,
    floor_boxes,
    kinematic_chains,
    pose_reader,
    scene_extent,
    value_colors,
    wall_boxes,
)
from grl_bench.harness.recording_world import TRAJECTORY_POINTS, RolloutLog

__all__ = [
    "ARENA_ENTITY_PATHS", "ENTITY_PATHS", "SERIES", "TRAJECTORY_POINTS", "KinematicChains", "RecordPathError",
    "RerunRecorder", "action_grid", "action_slice_points", "action_slice_values", "arena_grid", "arena_layout",
    "arena_slice_values", "check_record_path", "floor_boxes", "kinematic_chains", "pose_reader", "value_colors",
    "wall_boxes",
]

ENTITY_PATHS: tuple[str, ...] = (
    "action/heatmap", "action/particles", "action/chains", "action/chains/start", "action/chains/end",
    "action/taken", "world/bodies", "world/trajectory", "world/target", "world/floor", "camera/frame",
    "scalars/train/episode_return", "scalars/train/td_error", "scalars/train/particles",
    "scalars/train/langevin_acceptance", "scalars/eval/mean_score", "scalars/eval/normalised_score",
)
"""The entity paths of a point-mass recording (``world/bodies`` has one child per body; a
reacher's also has ``world/chain``, a navigation one ``world/walls``)."""

ARENA_ENTITY_PATHS: tuple[str, ...] = (
    "arena/value", "arena/bounds", "arena/obstacles", "arena/flag", "arena/particles", "arena/trajectory",
)
"""The additional entity paths of a navigation recording."""

SERIES: tuple[str, ...] = ("train/episode_return", "eval/normalised_score", "eval/mean_score", "train/td_error",
                           "train/particles", "train/langevin_acceptance")
"""The time-series panels under ``scalars/``, in the blueprint's order (each shown only once its
agent reports the quantity; ``RerunRecorder.series``)."""


class RecordPathError(SystemExit, ValueError):
    """An unusable recording path: a SystemExit for the CLI, a ValueError for library callers."""


def check_record_path(path: str | os.PathLike[str]) -> Path:
    """Check (before a run starts) that ``path`` is a writable ``.rrd`` file; returns it.

    Creates missing parent directories. Raises :class:`RecordPathError` naming the path and
    the reason otherwise.
    """
    p = Path(path)
    if p.suffix.lower() != ".rrd":
        raise RecordPathError(f"error: recording path {str(p)!r} must end in .rrd")
    if p.is_dir():
        raise RecordPathError(f"error: recording path {str(p)!r} is a directory, not a .rrd file")
    existed = p.exists()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise RecordPathError(f"error: cannot write recording {str(p)!r}: {exc.strerror or exc}") from None
    if not existed:
        p.unlink(missing_ok=True)
    return p


# ---------------------------------------------------------------------------------- recorder
class RerunRecorder:
    """Writes a run to a ``.rrd`` file (module docstring: entity paths, timelines, views).

    Args:
        path: the ``.rrd`` file (checked with :func:`check_record_path`).
        task_id: the run's task id (the recording's name).
        heatmap_every: log the field heatmaps (and particles) every this many decisions (0 =
            only at evaluations).
        grid: G, the heatmaps' resolution (G×G).
        render_every: log a camera frame every this many decisions (0 = never).
        flush_every: send buffered control steps and decision rows at least every this many
            control steps (they are also sent at each episode end and at ``close``).
        arena_actions: ``"discrete"`` (max over the task's f_A⁺) or ``"taken"`` (the executed
            action) for the navigation value map.
        application_id: the rerun application id (blueprints are per application).
    """

    def __init__(self, path: str | os.PathLike[str], task_id: str, heatmap_every: int = 50, grid: int = 32,
                 render_every: int = 500, flush_every: int = 1000, arena_actions: str = "discrete",
                 application_id: str = "grl_bench") -> None:
        if heatmap_every < 0 or render_every < 0 or flush_every < 1 or grid < 2:
            raise ValueError(f"need heatmap_every >= 0, render_every >= 0, flush_every >= 1, grid >= 2; got "
                             f"{heatmap_every}, {render_every}, {flush_every}, {grid}")
        if arena_actions not in ("discrete", "taken"):
            raise ValueError(f"arena_actions={arena_actions!r} is not one of ('discrete', 'taken')")
        self.path = check_record_path(path)
        self.task_id = task_id
        self.heatmap_every = int(heatmap_every)
        self.grid = int(grid)
        self.render_every = int(render_every)
        self.flush_every = int(flush_every)
        self.arena_actions = arena_actions
        self.rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        self.rec.save(self.path)
        self.rec.send_recording_name(task_id)
        self.counts: dict[str, int] = {"heatmaps": 0, "chains": 0, "control_steps": 0, "frames": 0,
                                       "episodes": 0, "evaluations": 0}
        """Rows written per kind (for tests and reports)."""
        self.world = RolloutLog(self.rec, self.counts)
        """The rollout's logger (3-D view, the arena's geometry and path)."""
        self._ready = False
        self._closed = False
        self._layout: ArenaLayout | None = None
        self._low, self._high = -1.0, 1.0
        self._decision = 0
        self._env_steps = 0
        self._agent: Any = None
        self._train_env: Any = None
        self._last_obs: Array | None = None
        self._last_action: Array | None = None
        self._candidates: list[Any] = []
        self._new_episode = True
        self._capture_chain = True
        self._render_ok = True
        self._notices: set[str] = set()
        self.series: set[str] = {"train/episode_return", "eval/normalised_score", "eval/mean_score"}
        """The time-series panels of the blueprint: a panel appears once its agent reports the quantity
        (no "td error" panel for the field policy gradient, no particles or chains for sac)."""
        # buffers sent with send_columns
        self._dec_t: list[int] = []
        self._dec_d: list[int] = []
        self._dec_td: list[float] = []
        self._dec_n: list[float] = []
        self._dec_action: list[Array] = []
        self._ch_t: list[int] = []
        self._ch_d: list[int] = []
        self._ch_pts: list[Array] = []
        self._ch_acc: list[float] = []

    # ------------------------------------------------------------------ protocol
    def on_decision(self, env_steps: int, decision: int, env: Any, agent: Any, obs: Array, action: Array,
                    stats: dict[str, float]) -> None:
        """Buffer the decision's scalars, action and chain; heatmaps and frames on schedule."""
        self._setup(env, agent)
        self._agent = agent
        self._decision, self._env_steps = decision, env_steps
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        obs = np.asarray(obs, dtype=np.float64).reshape(-1)
        self._dec_t.append(env_steps)
        self._dec_d.append(decision)
        self._dec_td.append(float(stats.get("td_error", np.nan)))
        self._dec_n.append(float(getattr(agent, "particle_count", 0)))
        self._dec_action.append(action[:2] if action.shape[0] >= 2 else np.array([action[0], 0.0]))
        chain = next((c for c in self._candidates if c is not None and _holds(c, action)), None)
        if chain is not None:
            self._ch_t.append(env_steps)
            self._ch_d.append(decision)
            self._ch_pts.append(self._slice2(np.asarray(chain.points)))
            self._ch_acc.append(float(chain.acceptance))
            self.counts["chains"] += 1
        # the chain that chose the next action: set by act(s') before update (or after a reset)
        self._candidates = [getattr(agent, "last_chain", None)]
        self._last_obs, self._last_action = obs, action
        self.world.decision(env_steps, decision)
        if self.heatmap_every and decision % self.heatmap_every == 0:
            self._log_heatmaps(env, agent, obs, action)
        if self.render_every and decision % self.render_every == 0 and self._render_ok:
            self._log_frame(env)

    def on_control_step(self, env_steps: int, env: Any) -> None:
        """Buffer the bodies' poses; a new episode's target and first chain."""
        if env is not self._train_env:
            self._setup(env, None)
            self._train_env = env
            self.world.attach(env.unwrapped)
        self._env_steps = env_steps
        if self._capture_chain and self._agent is not None:
            self._candidates.append(getattr(self._agent, "last_chain", None))
            self._capture_chain = False
        if self._new_episode:
            self._new_episode = False
            self._log_episode_start(env_steps)
        self.world.control_step(env_steps, self._decision + 1)
        if self.world.buffered >= self.flush_every:
            self._flush()

    def on_episode_end(self, env_steps: int, episode_return: float) -> None:
        """Log the episode's return and trajectory; send the buffers."""
        self._set_time(env_steps, self._decision)
        self.rec.log("scalars/train/episode_return", rr.Scalars(float(episode_return)))
        self.world.episode_end(env_steps, self._decision)
        self.counts["episodes"] += 1
        self._new_episode = True
        self._capture_chain = True
        self._candidates = []
        self._flush()

    def _log_kernel(self, agent: Any) -> None:
        """The field's scale (issue 22): the geometric-mean lengthscale of each block and m₀."""
        summary = agent.kernel_summary() if hasattr(agent, "kernel_summary") else None
        if not summary:
            return
        self._has("field")
        for block in ("state", "action"):
            ls = np.asarray(summary[f"{block}_lengthscales"], dtype=np.float64)
            if ls.size:
                self.rec.log(f"scalars/field/lengthscale_{block}", rr.Scalars(float(np.exp(np.log(ls).mean()))))
        self.rec.log("scalars/field/prior_mean", rr.Scalars(float(summary["prior_mean"])))

    def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float,
                      normalised: float | None) -> None:
        """Log the evaluation's scores and the heatmaps at the latest training state."""
        self._setup(env, agent)
        self._agent = agent
        self._set_time(env_steps, self._decision)
        self.rec.log("scalars/eval/mean_score", rr.Scalars(float(mean_score)))
        if normalised is not None and np.isfinite(normalised):
            self.rec.log("scalars/eval/normalised_score", rr.Scalars(float(normalised)))
        self._log_kernel(agent)
        self.counts["evaluations"] += 1
        obs = self._last_obs
        if obs is None:
            obs = np.zeros(int(np.prod(env.observation_space.shape)))
        action = self._last_action
        if action is None:
            action = np.zeros(int(np.prod(env.action_space.shape)))
        self._log_heatmaps(env, agent, obs, action, env_steps=env_steps)

    def close(self) -> None:
        """Send what is buffered (and the unfinished episode's trajectory) and finish the file."""
        if self._closed:
            return
        self._closed = True
        self.world.episode_end(self._env_steps, self._decision)  # the unfinished episode's path
        self._flush()
        if self._ready:  # one blueprint, with a panel for each quantity the agent reported
            self.rec.send_blueprint(self._blueprint())
        self.rec.flush()
        self.rec.disconnect()

    # ------------------------------------------------------------------ setup
    def _setup(self, env: Any, agent: Any) -> None:
        if self._ready:
            return
        self._ready = True
        u = env.unwrapped
        info = getattr(u, "task_info", None)
        if info is not None:
            self._low, self._high = float(info.action_low), float(info.action_high)
        self._layout = arena_layout(env)
        width = 0.0 if self._layout is None else self._layout.bounds.x_max - self._layout.bounds.x_min
        self.world.setup(u, self._layout, width)
        rec = self.rec
        c = (self._high - self._low) / self.grid
        rec.log("action/heatmap", rr.Transform3D(translation=[self._low, self._low, 0.0], scale=[c, c, 1.0]),
                static=True)
        rec.log("action/particles", rr.Points2D.from_fields(radii=0.012, draw_order=10.0), static=True)
        rec.log("action/chains", rr.LineStrips2D.from_fields(radii=0.006, colors=[[235, 235, 235]],
                                                             draw_order=20.0), static=True)
        rec.log("action/chains/start", rr.Points2D.from_fields(radii=0.02, colors=[[60, 200, 80]],
                                                               draw_order=30.0), static=True)
        rec.log("action/chains/end", rr.Points2D.from_fields(radii=0.02, colors=[[220, 50, 50]],
                                                             draw_order=30.0), static=True)
        rec.log("action/taken", rr.Points2D.from_fields(radii=0.03, colors=[[255, 255, 255]],
                                                        draw_order=40.0), static=True)
        if self._layout is not None:
            x0, y0, x1, y1 = _bounds(self._layout)
            rec.log("arena/value", rr.Transform3D(translation=[x0, y0, 0.0],
                                                  scale=[(x1 - x0) / self.grid, (y1 - y0) / self.grid, 1.0]),
                    static=True)
            rec.log("arena/particles", rr.Points2D.from_fields(radii=0.01 * (x1 - x0), draw_order=10.0), static=True)

    def _has(self, series: str) -> None:
        """The agent has this quantity: its panel goes into the blueprint, sent when the file closes."""
        self.series.add(series)

    def _blueprint(self) -> rrb.Blueprint:
        lo, hi = self._low, self._high
        left: list[Any] = [rrb.Spatial2DView(origin="action", name="action slice: Q⁺ and Langevin chains",
                                             visual_bounds=rrb.VisualBounds2D(x_range=[lo, hi], y_range=[lo, hi]))]
        if self._layout is not None:
            x0, y0, x1, y1 = _bounds(self._layout)
            left.append(rrb.Spatial2DView(origin="arena", name="arena: value map",
                                          visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1])))
        left.append(rrb.Spatial2DView(origin="camera", name="camera"))
        series = [rrb.TimeSeriesView(origin=f"scalars/{p}", name=p.replace("/", ": ").replace("_", " "))
                  for p in SERIES if p in self.series]
        if "field" in self.series:
            series.append(rrb.TimeSeriesView(origin="scalars/field", name="field: scale (lengthscales, m₀)"))
        extent = scene_extent(*self.world.scene.values())
        eye = None
        if extent is not None:  # look down on the floor and walls at 45°, from the −y side
            centre, radius = extent
            eye = rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=centre + radius * np.array([0.0, -1.0, 1.0]),
                                    look_target=centre, eye_up=[0.0, 0.0, 1.0])
        return rrb.Blueprint(
            rrb.Horizontal(rrb.Vertical(*left), rrb.Spatial3DView(origin="world", name="rollout", eye_controls=eye),
                           rrb.Vertical(*series), column_shares=[2, 2, 1]),
            rrb.TimePanel(timeline="env_steps"),
            collapse_panels=False,
        )

    # ------------------------------------------------------------------ logging
    def _set_time(self, env_steps: int, decision: int) -> None:
        self.rec.set_time("env_steps", sequence=int(env_steps))
        self.rec.set_time("decision", sequence=int(decision))

    def _notice(self, key: str, msg: str) -> None:
        if key not in self._notices:
            self._notices.add(key)
            print(f"grl_bench.harness.recording: {msg}", file=sys.stderr)

    def _slice2(self, theta: Array) -> Array:
        """The first two action coordinates (θ_1 ≡ 0 when d_a = 1), shape (..., 2)."""
        if theta.shape[-1] >= 2:
            return np.array(theta[..., :2], dtype=np.float64)
        return np.concatenate([theta[..., :1], np.zeros_like(theta[..., :1])], axis=-1)

    def _features(self, agent: Any, env: Any) -> Callable[[Array], Array]:
        f = getattr(agent, "features", None)
        if callable(f):
            return f  # type: ignore[no-any-return]
        scale = env.unwrapped.task_info.obs_scale
        return lambda o: np.asarray(o, dtype=np.float64) / scale

    def _log_heatmaps(self, env: Any, agent: Any, obs: Array, action: Array, env_steps: int | None = None) -> None:
        critic = getattr(agent, "critic", None)
        field = getattr(critic, "field", None)
        if field is None:
            return
        features = self._features(agent, env)
        phi = np.asarray(features(obs), dtype=np.float64).reshape(-1)
        d_a = field.kernel.dim - field.state_dim
        if phi.shape[0] != field.state_dim:
            self._notice("phi", f"φ(s) has {phi.shape[0]} coordinates but the field {field.state_dim}; no heatmaps")
            return
        self._set_time(self._env_steps if env_steps is None else env_steps, self._decision)
        img = action_slice_values(field, phi, d_a, self.grid, self._low, self._high)
        rec = self.rec
        rec.log("action/heatmap", rr.DepthImage(img, meter=1.0, colormap="viridis", depth_range=_depth_range(img),
                                                draw_order=-10.0), rr.AnyValues(obs=obs, phi=phi))
        Z, q = field.memory.Z, field.memory.q
        cols = value_colors(q)
        rec.log("action/particles", rr.Points2D(self._slice2(Z[:, field.state_dim:]), colors=cols))
        lay = self._layout
        if lay is not None:
            info = getattr(env.unwrapped, "task_info", None)
            disc = getattr(info, "discrete_actions", None)
            acts = disc if (self.arena_actions == "discrete" and disc is not None) else action[None, :]
            val = arena_slice_values(field, features, obs, lay, acts, self.grid)
            rec.log("arena/value", rr.DepthImage(val, meter=1.0, colormap="viridis", depth_range=_depth_range(val),
                                                 draw_order=-10.0), rr.AnyValues(obs=obs, phi=phi))
            ix, iy = lay.position_obs_indices
            scale = np.asarray(getattr(info, "obs_scale", np.ones(field.state_dim)), dtype=np.float64)
            xy = np.stack([Z[:, ix] * scale[ix], Z[:, iy] * scale[iy]], axis=1)
            rec.log("arena/particles", rr.Points2D(xy, colors=cols))
        self.counts["heatmaps"] += 1

    def _log_frame(self, env: Any) -> None:
        u = env.unwrapped
        try:
            frame = u.render()
            if (frame is None and getattr(u, "render_mode", "") is None
                    and "rgb_array" in getattr(u, "metadata", {}).get("render_modes", ())):
                u.render_mode = "rgb_array"
                try:
                    frame = u.render()
                finally:
                    u.render_mode = None
        except Exception as exc:  # noqa: BLE001 — any renderer failure only disables frames
            self._render_ok = False
            self._notice("render", f"rendering failed ({type(exc).__name__}: {exc}); no camera frames recorded")
            return
        if frame is None:
            self._render_ok = False
            self._notice("render", "the env renders no rgb_array frames; no camera frames recorded")
            return
        self._set_time(self._env_steps, self._decision)
        self.rec.log("camera/frame", rr.Image(np.asarray(frame)))
        self.counts["frames"] += 1

    def _log_episode_start(self, env_steps: int) -> None:
        self._set_time(env_steps, self._decision + 1)
        self.world.episode_start(env_steps, self._decision + 1)
        self._layout = self.world.layout

    def _flush(self) -> None:
        rec = self.rec
        self.world.flush()
        if self._dec_t:
            idx = [rr.TimeColumn("env_steps", sequence=self._dec_t), rr.TimeColumn("decision", sequence=self._dec_d)]
            td = np.asarray(self._dec_td)
            if np.any(np.isfinite(td)):
                self._has("train/td_error")
                keep = np.isfinite(td)
                rec.send_columns("scalars/train/td_error",
                                 indexes=[rr.TimeColumn("env_steps", sequence=np.asarray(self._dec_t)[keep]),
                                          rr.TimeColumn("decision", sequence=np.asarray(self._dec_d)[keep])],
                                 columns=rr.Scalars.columns(scalars=td[keep]))
            if any(self._dec_n):
                self._has("train/particles")
            rec.send_columns("scalars/train/particles", indexes=idx,
                             columns=rr.Scalars.columns(scalars=np.asarray(self._dec_n)))
            rec.send_columns("action/taken", indexes=idx,
                             columns=rr.Points2D.columns(positions=np.stack(self._dec_action)))
            self._dec_t, self._dec_d, self._dec_td, self._dec_n, self._dec_action = [], [], [], [], []
        if self._ch_t:
            idx = [rr.TimeColumn("env_steps", sequence=self._ch_t), rr.TimeColumn("decision", sequence=self._ch_d)]
            n_chains = [p.shape[1] for p in self._ch_pts]
            strips: Array | list[Array]
            if len({p.shape for p in self._ch_pts}) == 1:  # one (strips, points, 2) array: rerun's fast path
                strips = np.concatenate([p.transpose(1, 0, 2) for p in self._ch_pts])
            else:
                strips = [p[:, c] for p in self._ch_pts for c in range(p.shape[1])]
            rec.send_columns("action/chains", indexes=idx,
                             columns=rr.LineStrips2D.columns(strips=strips).partition(n_chains))
            rec.send_columns("action/chains/start", indexes=idx, columns=rr.Points2D.columns(
                positions=np.concatenate([p[0] for p in self._ch_pts])).partition(n_chains))
            rec.send_columns("action/chains/end", indexes=idx, columns=rr.Points2D.columns(
                positions=np.concatenate([p[-1] for p in self._ch_pts])).partition(n_chains))
            self._has("train/langevin_acceptance")
            rec.send_columns("scalars/train/langevin_acceptance", indexes=idx,
                             columns=rr.Scalars.columns(scalars=np.asarray(self._ch_acc)))
            self._ch_t, self._ch_d, self._ch_pts, self._ch_acc = [], [], [], []


def _holds(chain: Any, action: Array) -> bool:
    """Whether ``action`` is one of the chain's points (i.e. the chain chose it)."""
    pts = np.asarray(chain.points)
    return bool(pts.shape[-1] == action.shape[0] and np.any(np.all(pts == action, axis=-1)))
