"""2-D navigation — the GRL paper's domain (Chiu & Huber 2022, Fig. 1/4) as a MuJoCo arena.

Ids: ``grl_bench/Navigation-Polar-v0`` (d_a = 2) and ``grl_bench/Navigation-Waypoints{2,4,8}-v0``
(d_a = 2K = 4, 8, 16).

A disk-shaped agent (radius 0.04 m, mass 1 kg, slide joints x and y, frictionless contacts)
moves in a walled 2 m × 2 m arena, [−1, 1]² m, from a start region in the lower left to a
flag in the upper right. The straight line between them is blocked by an L-shaped trap whose
open side faces the start, so greedy descent of the Euclidean distance to the flag runs into
the trap's inner corner and stays there; a shelf to the right of the trap makes the way round
its lower end a second dead end. The only way to the flag is the corridor between the trap's
top bar and a baffle on the left wall, then east to the flag.

Arena (metres; rectangles ``(x_min, x_max, y_min, y_max)``; also :func:`obstacle_map` and
``env.task_info.arena``, a :class:`grl_bench.envs.ArenaLayout`)

    | element    | geometry                                    |
    |------------|---------------------------------------------|
    | arena      | [−1, 1] × [−1, 1], walls 0.05 thick outside |
    | trap_top   | (−0.35, 0.35, 0.25, 0.35)                   |
    | trap_side  | (0.35, 0.45, −0.45, 0.35)                   |
    | shelf      | (0.45, 1.00, −0.10, 0.00)                   |
    | baffle     | (−1.00, −0.65, 0.25, 0.35)                  |
    | start      | square of half-size 0.1 around (−0.7, −0.7) |
    | flag       | fixed disk of radius 0.08 around (0.7, 0.7) |

The corridor between baffle and trap_top is 0.3 m wide (0.22 m free for the agent's centre).

The action operator (the paper's "action operator": action parameters θ → a motion)
turns θ into a polyline of relative waypoints starting at the agent's position; one
``env.step()`` is **one decision**: 50 physics steps of 0.01 s (0.5 s) in which two position
servos (kp = 900 N/m, kv = 60 N·s/m, critically damped for 1 kg, force limit ±60 N per axis)
track a reference that runs along the polyline with a smoothstep time law (40 steps) and then
holds its end (10 steps), so the agent is back near rest when the next decision is taken.
The reference ignores obstacles — walls stop the body (frictionless contacts, so it slides
along them; Euler integrator, gravity off). Hence ``default_action_repeat = 1``: the operator
is itself the temporal abstraction.

Operators (action box [−1, 1]^d_a, r_max = 0.25 m; :class:`PolarOperator`, :class:`WaypointsOperator`)

    | id         | d_a | θ                              | motion                                        |
    |------------|-----|--------------------------------|-----------------------------------------------|
    | Polar      | 2   | (θ_r, θ_φ)                     | straight move of Δr = r_max (θ_r + 1)/2 ∈ [0, r_max] |
    |            |     |                                | at absolute heading φ = π θ_φ (from +x, ccw)  |
    | WaypointsK | 2K  | (θ_1x, θ_1y, …, θ_Kx, θ_Ky)    | K offsets (r_max/K)·(θ_kx, θ_ky), in order    |

The heading is absolute, not a change of heading: the observation carries no orientation,
so a relative heading would make the transition depend on the previous decision (a hidden
state); with an absolute heading the paper's (Δr, Δθ) is a displacement in polar form and
the task stays Markov in the observation. The ±π seam of θ_φ points west, away from the
directions the task needs. Waypoint offsets are scaled by r_max/K, so a decision reaches as
far at every K (at most √2·r_max along a diagonal, r_max along an axis) and the oracle needs
the same number of decisions at every K: the d_a axis changes how the motion is described,
not how far it goes.

Observation (float64, shape (4,))

    | index | meaning               | unit |
    |-------|-----------------------|------|
    | 0, 1  | agent position (x, y) | m    |
    | 2, 3  | agent velocity        | m/s  |

The flag is fixed, so the position alone locates it; no flag-relative copy is added (it would
only count the position twice in the kernel's distance).

Reward per decision, in [0, 1], of the state at the end of the decision: dense and geodesic,

    r = ½ rewards.tolerance(g, bounds=(0, 0), margin=2.0, sigmoid="gaussian", value_at_margin=0.1)
      + ½ rewards.tolerance(g, bounds=(0, 0), margin=0.25, sigmoid="gaussian", value_at_margin=0.1)

with g the *geodesic* distance (m) from the agent's centre to the flag disk: the length of the
shortest collision-free path of the body, 0 inside the disk. So r = 1 inside the flag. The wide
term (margin 2 m, the arena's side) is never 0 in the arena, so it guides from everywhere; the
narrow term (margin 0.25 m) makes *entering* the flag worth half the reward, because with the
wide term alone, which is flat near the flag, a greedy policy parked short of it at almost no
loss and never arrived (SPL 0; docs/field_notes.md). The Euclidean distance would reward walking
into the trap (its inner corner is 0.55 m from the flag); the geodesic one falls along the
corridor and rises into the trap. ``g`` is looked up in a distance field built once per process
(:class:`GeodesicField`: Dijkstra on a 1 cm grid of the free space from the flag disk, checked
against the planner by ``tests/test_navigation.py``), a few float operations per decision.
``info`` carries ``geodesic_distance`` = g and ``reward_flag`` (1.0 when the centre is in the
flag disk).
No termination on arrival, so no reward to lose by arriving: r is largest (1) in the flag and
only there, and since r falls with g, a policy that goes to the flag along a shortest path at
full speed and then stays maximises every decision's reward at once — the best policy for every
discount. (With termination on arrival, a positive per-step reward would make lingering next
to the flag outscore entering it.) A uniform random policy rarely reaches the flag, and its
return, that of wandering near the start, is far below the oracle's (``tests/test_navigation.py``
checks the gap; the measured returns are in docs/field_notes.md).

Start: uniform in the start square, velocity 0, drawn from the env's seeded generator
(``reset(options={"start": (x, y)})`` places it explicitly).
Episode end: never terminated (arriving at the flag does not end the episode: the agent should
stay in it, earning 1 per decision); truncated after 150 decisions by Gymnasium's TimeLimit from
the registration (:class:`NavigationTask` caps its decisions itself).

``info`` at every step: ``is_success`` (the flag has been reached at some physics step of this
episode — True from the first arrival on, even if the agent leaves again), ``path_length``
(length of the path the agent's centre travelled, summed over physics steps, up to the physics
step of the first arrival and frozen from then on), ``shortest_path_length`` (the planner's
shortest path from this episode's start to the flag disk), ``reward_flag``, ``geodesic_distance``.
Score: SPL = S · l / max(p, l) (Anderson et al. 2018), :func:`spl`, from the last ``info``: the
path to the first arrival, as when arrival ended the episode.

Planner: an exact visibility graph on the configuration space (:class:`VisibilityGraphPlanner`;
it, the arena, the geodesic field and the operators are in ``tasks/navigation_geometry.py``,
re-exported here). Its length is a tight lower bound on any path the body can take. The shortest
path to the flag disk is the one to its centre minus its radius (the disk is convex and free).

Discrete set f_A⁺ (Ch. 7 baseline): the 12 clock directions 0°, 30°, …, 330° (from +x,
counter-clockwise) at full step r_max — Polar: (1, φ/π) with φ wrapped to [−π, π);
WaypointsK: every offset (cos φ, sin φ), i.e. K collinear waypoints, r_max in all.
Opaque primitives: max(32, 4 d_a) fixed vectors — f_A⁺'s 12 moves at full and at half step,
then uniform random vectors in the box — shuffled with a fixed seed, exposed as indices only.
Oracle (observation only): plans from the observed position with the planner's safe variant
(clearance 0.05 m, octagons circumscribed about the grown rectangles, so the body keeps 1 cm
off every obstacle), caches the plan while the agent stays where the last action should have
taken it, and emits the action that advances along the plan — Polar: straight to the next
waypoint (at most r_max); WaypointsK: K offsets along the plan, each as long as the box
allows and stopping at plan vertices. Once its centre is in the flag disk it stays there (the
zero move: Polar θ = (−1, 0), WaypointsK θ = 0).
Observation scales for the kernel: 0.1 m for positions (the corridor is 3 units wide), 0.5 m/s
for velocities (the agent is nearly at rest between decisions).

Version history:
    v0: initial version. Changed before release (no result was published against the old one):
        the reward was sparse — 1 on the decision entering the flag, which terminated the
        episode — and is now the dense geodesic tolerance above, with no termination on arrival
        (``is_success`` and ``path_length`` keep SPL's meaning).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np
from dm_control import mjcf
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

# The arena's geometry, the planner, the geodesic field and the action operators live in
# tasks/navigation_geometry.py; every public name of it is importable from here too.
from grl_bench.tasks.navigation_geometry import (  # noqa: F401  (re-exported)
    ARENA,
    BODY_RADIUS,
    CLOCK_DIRECTIONS,
    GEODESIC_CELL,
    R_MAX,
    WAYPOINT_COUNTS,
    GeodesicField,
    Operator,
    PolarOperator,
    VisibilityGraphPlanner,
    WaypointsOperator,
    clearance_to_rectangles,
    geodesic_field,
    grown_octagon,
    make_operator,
    obstacle_map,
    planner,
    shortest_path,
    shortest_path_to_flag,
)

from grl_bench.envs import ArenaLayout, LeanMujocoEnv, PrimitiveActions, Rect, TaskInfo  # noqa: F401  (Rect: re-exported)
from grl_bench.field.kernel import Array
from grl_bench.rewards import tolerance_gaussian

BODY_MASS = 1.0
BODY_HEIGHT = 0.04
TIMESTEP = 0.01
N_SUBSTEPS = 50
N_MOVE = 40
KP, KV = 900.0, 60.0
FORCE_LIMIT = 60.0
MAX_DECISIONS = 150
ORACLE_CLEARANCE = 0.05
ORACLE_REPLAN_DISTANCE = 0.05
ORACLE_WAYPOINT_TOLERANCE = 0.01
REWARD_MARGINS = (2.0, 0.25)
REWARD_VALUE_AT_MARGIN = 0.1


# --------------------------------------------------------------------------- start, reward and score
# Written once: NavigationTask (dm_control) and NavigationEnv (the lean loop) both call these.


def sample_start(rng: np.random.Generator | np.random.RandomState, layout: ArenaLayout = ARENA) -> Array:
    """A start position uniform in the start square."""
    return np.asarray(layout.start_centre) + rng.uniform(-layout.start_half_size, layout.start_half_size, 2)


def initialize_episode(physics: NavigationPhysics, random: np.random.Generator | np.random.RandomState,
                       start: Array | None = None) -> Array:
    """The start state (module docstring): the agent at ``start`` (drawn with :func:`sample_start`
    from ``random`` when None), at rest, its servos holding it there. Returns the start.

    Writes positions, velocities and controls only; the caller resets the rest of the state
    before (``mj_resetData``, or dm_control's ``reset_context``) and runs ``mj_forward`` after.
    """
    if start is None:
        start = sample_start(random)
    data = physics.data
    data.qpos[:2] = start
    data.qvel[:] = 0.0
    data.ctrl[:] = start
    return start


def geodesic_reward(distance: float) -> float:
    """The reward of a geodesic distance to the flag disk: the mean of ``tolerance(d, bounds=(0, 0),
    margin=m, sigmoid="gaussian", value_at_margin=REWARD_VALUE_AT_MARGIN)`` over m in REWARD_MARGINS."""
    return 0.5 * (tolerance_gaussian(distance, 0.0, 0.0, REWARD_MARGINS[0], REWARD_VALUE_AT_MARGIN)
                  + tolerance_gaussian(distance, 0.0, 0.0, REWARD_MARGINS[1], REWARD_VALUE_AT_MARGIN))


def reward(x: float, y: float, field: GeodesicField | None = None) -> tuple[float, float]:
    """(reward, geodesic distance g to the flag disk) of the agent's centre at (x, y): the
    :func:`geodesic_reward` of g from ``field`` (default :func:`geodesic_field`)."""
    g = (geodesic_field() if field is None else field).distance(x, y)
    return geodesic_reward(g), g


def spl(success: bool | Array, shortest: float | Array, taken: float | Array) -> float | Array:
    """Success weighted by path length, S · l / max(p, l) (Anderson et al. 2018), per episode.

    Scalars give a float, arrays an array; l = p = 0 with success counts as 1.
    """
    s = np.asarray(success, dtype=np.float64)
    l_ = np.asarray(shortest, dtype=np.float64)
    p = np.asarray(taken, dtype=np.float64)
    denom = np.maximum(p, l_)
    out = np.where(denom > 0, s * l_ / np.where(denom > 0, denom, 1.0), s)
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------- model


def make_model(layout: ArenaLayout = ARENA) -> mjcf.RootElement:
    """The MJCF model of the arena and the agent, built with PyMJCF."""
    root = mjcf.RootElement(model="navigation")
    root.option.timestep = TIMESTEP
    root.option.integrator = "Euler"
    root.option.gravity = [0, 0, 0]
    root.default.geom.set_attributes(condim=1, friction=[0, 0, 0])
    root.visual.headlight.ambient = [0.4, 0.4, 0.4]
    wb = root.worldbody
    wb.add("light", name="light", pos=[0, 0, 3], dir=[0, 0, -1])
    b = layout.bounds
    wb.add("geom", name="floor", type="plane", size=[1.2, 1.2, 0.1], rgba=[0.85, 0.85, 0.8, 1],
           contype=0, conaffinity=0)
    h = 0.05
    for rect, rgba in [(w, [0.4, 0.4, 0.45, 1]) for w in layout.walls] + \
                      [(o, [0.55, 0.3, 0.25, 1]) for o in layout.obstacles]:
        (cx, cy), (hx, hy) = rect.centre, rect.half_size
        wb.add("geom", name=rect.name, type="box", pos=[cx, cy, h], size=[hx, hy, h], rgba=rgba)
    sx, sy = layout.start_centre
    wb.add("geom", name="start", type="box", pos=[sx, sy, 0.001],
           size=[layout.start_half_size, layout.start_half_size, 0.001], rgba=[0.3, 0.5, 0.9, 0.4],
           contype=0, conaffinity=0)
    fx, fy = layout.flag
    wb.add("geom", name="flag", type="cylinder", pos=[fx, fy, 0.002], size=[layout.flag_radius, 0.002],
           rgba=[0.2, 0.8, 0.3, 0.6], contype=0, conaffinity=0)
    wb.add("geom", name="flag_pole", type="capsule", fromto=[fx, fy, 0, fx, fy, 0.25], size=[0.008],
           rgba=[0.9, 0.2, 0.2, 1], contype=0, conaffinity=0)
    agent = wb.add("body", name="agent", pos=[0, 0, BODY_HEIGHT])
    agent.add("joint", name="slide_x", type="slide", axis=[1, 0, 0])
    agent.add("joint", name="slide_y", type="slide", axis=[0, 1, 0])
    agent.add("geom", name="agent", type="sphere", size=[layout.body_radius], mass=BODY_MASS,
              rgba=[0.95, 0.75, 0.2, 1])
    for axis in ("x", "y"):
        root.actuator.add("position", name=f"servo_{axis}", joint=f"slide_{axis}", kp=KP, kv=KV,
                          ctrllimited=False, forcelimited=True, forcerange=[-FORCE_LIMIT, FORCE_LIMIT])
    span = max(b.x_max - b.x_min, b.y_max - b.y_min) / 2 + 0.1
    wb.add("camera", name="top", pos=[0.5 * (b.x_min + b.x_max), 0.5 * (b.y_min + b.y_max),
                                      span / math.tan(math.radians(22.5))], fovy=45)
    return root


class NavigationPhysics(dm_mujoco.Physics):
    """Physics of the arena: named geometry queries only."""

    def body_position(self) -> Array:
        """The agent's (x, y)."""
        return self.data.qpos[:2].copy()

    def body_velocity(self) -> Array:
        """The agent's (ẋ, ẏ)."""
        return self.data.qvel[:2].copy()

    def flag_position(self) -> Array:
        """The flag centre (x, y), read from the flag geom."""
        return self.named.model.geom_pos["flag", :2].copy()

    def body_to_flag_distance(self) -> float:
        """Distance from the agent's centre to the flag centre."""
        return float(np.linalg.norm(self.flag_position() - self.data.qpos[:2]))


def make_physics() -> NavigationPhysics:
    """A Physics of the arena."""
    root = make_model()
    return NavigationPhysics.from_xml_string(root.to_xml_string(), assets=root.get_assets())


# --------------------------------------------------------------------------- the opaque primitive set
# (the action operators are in tasks/navigation_geometry.py)


def primitive_vectors(op: Operator) -> Array:
    """The opaque primitive set's vectors (fixed seed)."""
    rng = np.random.default_rng(2000 + op.action_dim)
    n = max(32, 4 * op.action_dim)
    base_vecs = op.structured_primitives()
    extra = rng.uniform(-1.0, 1.0, (n - len(base_vecs), op.action_dim))
    vecs = np.concatenate([base_vecs, extra])
    return vecs[rng.permutation(n)]


# --------------------------------------------------------------------------- servo execution


def reference_controls(polyline: Array) -> Array:
    """Servo set-points (N_SUBSTEPS × 2) that move the reference along ``polyline``.

    Arc length s(τ) = L (3τ² − 2τ³), τ = i/N_MOVE for steps i < N_MOVE, then the end is held. A position servo
    with kv exerts kp (u − q) − kv q̇; the set-point u = ref + (kv/kp) reḟ turns that into
    PD tracking with velocity feed-forward, kp (ref − q) + kv (reḟ − q̇).
    """
    seg = np.diff(polyline, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    keep = seg_len > 1e-12
    end = polyline[-1]
    u = np.empty((N_SUBSTEPS, 2))
    u[N_MOVE:] = end
    if not keep.any():
        u[:N_MOVE] = polyline[0]
        return u
    seg, seg_len = seg[keep], seg_len[keep]
    pts = np.concatenate([polyline[:1], polyline[:1] + np.cumsum(seg, axis=0)])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    total = cum[-1]
    tau = np.arange(N_MOVE) / N_MOVE  # set-point of the state at the start of each step
    s = total * (3 * tau**2 - 2 * tau**3)
    duration = N_MOVE * TIMESTEP
    s_dot = total * 6 * tau * (1 - tau) / duration
    s_ddot = total * 6 * (1 - 2 * tau) / duration**2
    ref = np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], axis=1)
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    tangent = seg[idx] / seg_len[idx, None]
    u[:N_MOVE] = ref + ((KV * s_dot + BODY_MASS * s_ddot) / KP)[:, None] * tangent
    return u


def execute_decision(model: mujoco.MjModel, data: mujoco.MjData, controls: Array,
                     flag: tuple[float, float], flag_radius: float, watch: bool = True) -> tuple[float, float | None]:
    """Step the physics through all of one decision's set-points with ``mujoco.mj_step``.

    Returns (length of the path the centre travelled in the decision, the length travelled up
    to the end of the first physics step whose end state has the centre in the flag disk —
    ``None`` if no step did, or if ``watch`` is false).
    """
    qpos = data.qpos
    ctrl = data.ctrl
    fx, fy = flag
    r2 = flag_radius * flag_radius
    x, y = float(qpos[0]), float(qpos[1])
    length = 0.0
    entry = None
    for ux, uy in controls.tolist():
        ctrl[0] = ux
        ctrl[1] = uy
        mujoco.mj_step(model, data)
        nx, ny = float(qpos[0]), float(qpos[1])
        length += math.hypot(nx - x, ny - y)
        x, y = nx, ny
        if watch and (x - fx) ** 2 + (y - fy) ** 2 <= r2:
            entry = length
            watch = False
    mujoco.mj_forward(model, data)
    return length, entry


# --------------------------------------------------------------------------- dm_control task


class NavigationTask(base.Task):
    """dm_control Task of the family: one ``before_step`` runs one decision's servo steps.

    Use it with ``control.Environment(..., n_sub_steps=0, legacy_step=False)`` (as
    :func:`dm_control_environment` does): the operator runs the physics inside ``before_step``,
    so the Environment's own ``physics.step(0)`` adds nothing. Decisions are capped here (the
    only episode end: arriving at the flag does not end it).
    """

    def __init__(self, operator: Operator, max_decisions: int = MAX_DECISIONS,
                 random: int | np.random.RandomState | None = None) -> None:
        super().__init__(random=random)
        self.operator = operator
        self.max_decisions = max_decisions
        self._decisions = 0
        self._field = geodesic_field()

    def initialize_episode(self, physics: NavigationPhysics) -> None:
        """Random start in the start square, at rest (:func:`initialize_episode`)."""
        initialize_episode(physics, self.random)
        self._decisions = 0
        super().initialize_episode(physics)

    def action_spec(self, physics: NavigationPhysics) -> specs.BoundedArray:
        """θ ∈ [−1, 1]^d_a (not the actuators: the operator maps θ to set-points)."""
        return specs.BoundedArray((self.operator.action_dim,), np.float64, -1.0, 1.0, name="theta")

    def before_step(self, action: Array, physics: NavigationPhysics) -> None:
        """Run the action operator: one decision of servo steps."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        polyline = self.operator.path(physics.body_position(), a)
        execute_decision(physics.model.ptr, physics.data.ptr, reference_controls(polyline),
                         ARENA.flag, ARENA.flag_radius, watch=False)
        self._decisions += 1

    def get_observation(self, physics: NavigationPhysics) -> OrderedDict[str, Array]:
        """Position and velocity."""
        return OrderedDict(position=physics.body_position(), velocity=physics.body_velocity())

    def get_reward(self, physics: NavigationPhysics) -> float:
        """The geodesic reward of the agent's position (:func:`reward`; 1 inside the flag)."""
        x, y = physics.body_position()
        return reward(float(x), float(y), self._field)[0]

    def get_termination(self, physics: NavigationPhysics) -> float | None:
        """1 (truncation) at the decision cap, else None — never terminal."""
        if self._decisions >= self.max_decisions:
            return 1.0
        return None


def dm_control_environment(operator: str = "polar", k: int | None = None,
                           seed: int | None = None) -> control.Environment:
    """The same task as a dm_control ``control.Environment`` (one step = one decision)."""
    return control.Environment(make_physics(), NavigationTask(make_operator(operator, k), random=seed),
                               n_sub_steps=0, legacy_step=False)


# --------------------------------------------------------------------------- oracle


class PlannerOracle:
    """Follows the planner's path from the observed position (observation → action).

    The plan (clearance 0.05 m, circumscribed octagons) is cached and reused while the agent is within 5 cm of where
    the previous action should have taken it; otherwise (a new episode, a collision) it replans.
    Inside the flag disk it stays: the operator's zero move.
    """

    def __init__(self, operator: Operator, clearance: float = ORACLE_CLEARANCE) -> None:
        self.operator = operator
        self.clearance = clearance
        self._plan: Array | None = None
        self._expected: Array | None = None

    def __call__(self, obs: Array) -> Array:
        """The action that advances along the plan from ``obs[:2]``."""
        pos = np.asarray(obs, dtype=np.float64)[:2]
        if float(np.linalg.norm(pos - ARENA.flag)) <= ARENA.flag_radius:
            self._plan = self._expected = None
            return self.operator.zero_move()
        if (self._plan is None or self._expected is None
                or float(np.linalg.norm(pos - self._expected)) > ORACLE_REPLAN_DISTANCE):
            waypoints, _ = shortest_path(pos, ARENA.flag, self.clearance, circumscribed=True)
            self._plan = waypoints[1:]
        remaining = self._plan
        while len(remaining) > 1 and float(np.linalg.norm(remaining[0] - pos)) <= ORACLE_WAYPOINT_TOLERANCE:
            remaining = remaining[1:]
        plan = np.concatenate([pos[None], remaining])
        action, end, used = self.operator.action_along(plan)
        self._plan = remaining[used:] if used < len(remaining) else remaining[-1:]
        self._expected = end
        return action


# --------------------------------------------------------------------------- gymnasium env


class NavigationEnv(LeanMujocoEnv):
    """Gymnasium env of the family: a lean loop over the dm_control Physics (spec: module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 2}
    CAMERA = "top"
    FRAME = (320, 320)

    def __init__(self, operator: str = "polar", k: int | None = None, render_mode: str | None = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not one of (None, 'rgb_array')")
        self.operator = make_operator(operator, k)
        self._attach(make_physics(), render_mode, ["agent"])
        self._agent_id = self._pose_ids[0]
        self._field = geodesic_field()
        self._path_length = 0.0
        self._shortest = 0.0
        self._success = False
        d_a = self.operator.action_dim
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (4,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (d_a,), np.float64)
        self.task_info = TaskInfo(
            obs_scale=np.array([0.1, 0.1, 0.5, 0.5]),
            discrete_actions=self.operator.discrete_actions(),
            primitives=PrimitiveActions(primitive_vectors(self.operator)),
            oracle=PlannerOracle(self.operator),
            score="spl",
            arena=ARENA,
        )

    def _obs(self) -> Array:
        d = self._data
        return np.array([d.qpos[0], d.qpos[1], d.qvel[0], d.qvel[1]])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Array, dict]:
        """Random start in the start square (or ``options["start"]``), at rest."""
        super().reset(seed=seed)
        start = None
        if options is not None and "start" in options:
            start = np.asarray(options["start"], dtype=np.float64).reshape(2)
            if not planner().is_free(start):
                raise ValueError(f"start {start.tolist()} is not free space of the arena")
        mujoco.mj_resetData(self._model, self._data)
        start = initialize_episode(self.physics, self.np_random, start)
        mujoco.mj_forward(self._model, self._data)
        self._path_length = 0.0
        self._shortest = shortest_path_to_flag(start)
        distance = self._field.distance(float(start[0]), float(start[1]))
        self._success = distance == 0.0  # a start placed in the flag has arrived
        return self._obs(), self._info(distance)

    def _info(self, distance: float) -> dict[str, Any]:
        return {"is_success": self._success, "path_length": self._path_length,
                "shortest_path_length": self._shortest, "reward_flag": float(distance == 0.0),
                "geodesic_distance": distance}

    def step(self, action: Array) -> tuple[Array, float, bool, bool, dict]:
        """One decision: the operator's motion, 50 physics steps; never terminal (see the module docstring)."""
        a = np.asarray(action, dtype=np.float64).reshape(self.operator.action_dim)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action {a.tolist()} is not finite")
        a = np.clip(a, -1.0, 1.0)
        qpos = self._data.qpos
        polyline = self.operator.path(qpos[:2].copy(), a)
        length, entry = execute_decision(self._model, self._data, reference_controls(polyline),
                                         ARENA.flag, ARENA.flag_radius, watch=not self._success)
        if not self._success:  # path_length freezes at the first arrival
            if entry is None:
                self._path_length += length
            else:
                self._path_length += entry
                self._success = True
        r, distance = reward(float(qpos[0]), float(qpos[1]), self._field)
        return self._obs(), r, False, False, self._info(distance)

    def obstacle_map(self) -> ArenaLayout:
        """The arena's geometry (walls, obstacles, flag, start region, bounds)."""
        return ARENA

    def shortest_path(self, start: Sequence[float] | Array,
                      goal: Sequence[float] | Array) -> tuple[Array, float]:
        """The planner's (waypoints, length) for the agent from ``start`` to ``goal``."""
        return shortest_path(start, goal)

