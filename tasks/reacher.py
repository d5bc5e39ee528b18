"""Planar N-link reacher — dm_control's reacher generalised to d_a = N joints.

Ids: ``grl_bench/Reacher-{2,3,5,8}link-v0``.

A chain of N capsule links (radius 0.01 m, default density) of equal length L/N, with
a fixed total length L = 0.21 m, hangs from a base at the origin and moves in the
horizontal plane. Every joint is an unlimited hinge about z with dm_control's reacher
settings (damping 0.01, motor gear 0.05, ctrlrange [−1, 1], timestep 0.02 s, contacts
off), so one action coordinate is one joint's torque; a held torque settles to a joint
speed of about gear·a/damping (≤ 5 rad/s) within about one decision. A fingertip site
sits at the end of the last link; the target is a geom moved per episode. N = 2 is
dm_control's reacher (two equal links) with a 0.21 m arm instead of 0.24 m and an
unlimited wrist.

Observation (float64, shape (3N + 2,))

    | index        | meaning                                          | unit  |
    |--------------|--------------------------------------------------|-------|
    | 0 .. N−1     | cos q_j, joint angle q_j relative to its parent  | —     |
    | N .. 2N−1    | sin q_j                                          | —     |
    | 2N .. 3N−1   | joint velocity q̇_j                               | rad/s |
    | 3N, 3N+1     | target − fingertip, x and y                      | m     |

Action (shape (N,), box [−1, 1]^N): motor control of each hinge (torque 0.05·a N·m),
base joint first.

Reward per control step, in [0, 1]:
``tolerance(‖target − fingertip‖, bounds=(0, 0.02), margin=0.1, sigmoid="gaussian")``
— dm_control's ``rewards.tolerance``. The zone radius 0.02 m lies between reacher-hard's
and reacher-easy's (0.015 and 0.05 m, plus dm_control's 0.01 m finger radius). The
margin shapes the reward so that the d_a axis measures action inference, not a
needle-in-a-haystack search (docs/design.md §9, lesson 4): the reward is ≥ 0.1 within
0.12 m of the target, about half the workspace's radius, so a fingertip sweeping its
half of the workspace feels a gradient. It is not wider because a wider margin pays
for doing nothing: a random or motionless arm earns a larger share of the oracle's
return (measured: docs/agent_notes.md#reacher). No control cost; ``info`` carries the
distance.

Start: every joint angle uniform in [−π, π), velocities 0; target at a radius uniform
in [0.05, 0.19] m (the annulus of dm_control's reacher, its outer edge L − 0.02 so the
whole reward zone is within reach) and an angle uniform in [0, 2π), all drawn from the
env's seeded generator.
Episode end: never terminates; truncated after 1000 control steps (20 s), by Gymnasium's
TimeLimit from the registration. Default action repeat 4 (PlaNet's choice for
dm_control's reacher): 250 decisions of 0.08 s per episode.

Discrete set f_A⁺ (Ch. 7 baseline): {0} ∪ {±e_i}, 2N + 1 actions — hold still, or drive
one joint at full torque either way.
Opaque primitives: max(16, 4N) fixed vectors (±e_i and ±e_i/2, then random directions
scaled to the box), shuffled with a fixed seed, exposed as indices only.
Oracle: damped-least-squares IK on the fingertip Jacobian J(q) computed from the
observed angles, Δq = Jᵀ(JJᵀ + λ²I)⁻¹(target − fingertip) with λ = 0.05 m, then
a = clip(3 Δq − 0.05 q̇, −1, 1). The gains are stable with actions held for 1 to 4
control steps; from a random start it typically enters the zone within 50 control
steps (1 s) and stays there.
Observation scales for the kernel: each scale is the change that moves the fingertip by
about one zone radius (0.02 m) — 0.02 m for target − fingertip; 0.02 / r_j for cos q_j
and sin q_j, r_j = L (N − j)/N the distance from joint j to the stretched fingertip;
0.02 / (r_j · 0.08 s) for q̇_j, the speed that moves the fingertip 0.02 m in one
decision.

Version history:
    v0: initial version.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import mujoco
import numpy as np
from dm_control import mjcf
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base

from grl_bench.envs import LeanMujocoEnv, PrimitiveActions, TaskInfo, primitive_vectors
from grl_bench.field.kernel import Array
from grl_bench.rewards import tolerance_gaussian

LINKS = (2, 3, 5, 8)
ARM_LENGTH = 0.21
LINK_RADIUS = 0.01
TARGET_SIZE = 0.02
MARGIN = 0.1
TARGET_RADIUS = (0.05, ARM_LENGTH - TARGET_SIZE)
TIMESTEP = 0.02
ACTION_REPEAT = 4
DLS_DAMPING = 0.05
KP, KD = 3.0, 0.05


def _check_links(n: int) -> None:
    if n not in LINKS:
        raise ValueError(f"n={n} is not one of {LINKS}")


def make_model(n: int) -> mjcf.RootElement:
    """The MJCF model of the n-link reacher, built with PyMJCF.

    Its sensors lay out the observation: per joint the x axis of the link's frame in its
    parent's frame, (cos q_j, sin q_j, 0); the joint velocities; and the fingertip's
    position in the target geom's frame. That geom is turned half a turn about z, so
    the last sensor reads (target − fingertip, 0).
    """
    _check_links(n)
    link = ARM_LENGTH / n
    root = mjcf.RootElement(model=f"reacher_{n}link")
    root.option.timestep = TIMESTEP
    root.option.flag.contact = "disable"
    root.default.joint.set_attributes(type="hinge", axis=[0, 0, 1], damping=0.01)
    root.default.motor.set_attributes(gear=[0.05], ctrlrange=[-1, 1], ctrllimited=True)
    wb = root.worldbody
    wb.add("light", name="light", pos=[0, 0, 1])
    wb.add("camera", name="fixed", pos=[0, 0, 0.75])
    wb.add("geom", name="ground", type="plane", size=[0.3, 0.3, 0.1], rgba=[0.3, 0.4, 0.5, 1])
    wb.add("geom", name="root", type="cylinder", fromto=[0, 0, 0, 0, 0, 0.02], size=[0.011],
           rgba=[0.3, 0.3, 0.3, 1])
    parent = wb
    for i in range(n):
        body = parent.add("body", name=f"link{i}", pos=[0, 0, 0.01] if i == 0 else [link, 0, 0])
        body.add("joint", name=f"joint{i}")
        body.add("geom", name=f"link{i}", type="capsule", fromto=[0, 0, 0, link, 0, 0], size=[LINK_RADIUS],
                 rgba=[0.7, 0.5, 0.3, 1])
        parent = body
    parent.add("site", name="fingertip", type="sphere", pos=[link, 0, 0], size=[0.01], rgba=[0.3, 0.7, 0.3, 1])
    wb.add("geom", name="target", type="sphere", pos=[0, 0, 0.01], euler=[0, 0, 180], size=[TARGET_SIZE],
           rgba=[0.6, 0.3, 0.3, 0.5])
    for i in range(n):
        root.actuator.add("motor", name=f"motor{i}", joint=f"joint{i}")
    for i in range(n):
        ref = {} if i == 0 else {"reftype": "xbody", "refname": f"link{i - 1}"}
        root.sensor.add("framexaxis", name=f"joint{i}_axis", objtype="xbody", objname=f"link{i}", **ref)
    for i in range(n):
        root.sensor.add("jointvel", name=f"joint{i}_vel", joint=f"joint{i}")
    root.sensor.add("framepos", name="to_target", objtype="site", objname="fingertip", reftype="geom",
                    refname="target")
    return root


def observation_index(n: int) -> Array:
    """Where each observation entry sits in ``sensordata`` of the n-link model."""
    axes = 3 * np.arange(n)
    return np.concatenate([axes, axes + 1, 3 * n + np.arange(n), [4 * n, 4 * n + 1]]).astype(np.intp)


class ReacherPhysics(dm_mujoco.Physics):
    """Physics of the n-link reacher: named geometry queries only."""

    def set_target(self, target: Array) -> None:
        """Place the target geom at ``target`` (x, y)."""
        self.named.model.geom_pos["target", :2] = target

    def target(self) -> Array:
        """The target's (x, y)."""
        return self.named.model.geom_pos["target", :2].copy()

    def fingertip(self) -> Array:
        """The fingertip's (x, y)."""
        return self.named.data.site_xpos["fingertip", :2].copy()

    def finger_to_target(self) -> Array:
        """target − fingertip, in the plane."""
        return self.target() - self.fingertip()

    def finger_to_target_dist(self) -> float:
        """‖target − fingertip‖."""
        return float(np.linalg.norm(self.finger_to_target()))


# Written once: ReacherTask (dm_control) and ReacherEnv (the lean loop) both call these two.


def initialize_episode(physics: ReacherPhysics, random: np.random.Generator | np.random.RandomState) -> None:
    """The start state (module docstring), drawn from ``random``: joint angles uniform in
    [−π, π), velocities 0, then the target's radius uniform in TARGET_RADIUS and its angle
    uniform in [0, 2π), placed in the target geom.

    Writes positions, velocities and the target only; the caller resets the rest of the state
    before (``mj_resetData``, or dm_control's ``reset_context``) and runs ``mj_forward`` after.
    """
    n = physics.model.nu
    physics.data.qpos[:] = random.uniform(-np.pi, np.pi, n)
    physics.data.qvel[:] = 0.0
    radius = random.uniform(*TARGET_RADIUS)
    physics.set_target(target_position(radius, random.uniform(0, 2 * np.pi)))


def reward(dx: float, dy: float) -> tuple[float, float]:
    """(reward, distance) of target − fingertip = (dx, dy): dm_control's ``tolerance`` of the
    distance ‖target − fingertip‖ (module docstring)."""
    dist = math.hypot(dx, dy)
    return tolerance_gaussian(dist, 0.0, TARGET_SIZE, MARGIN), dist


class ReacherTask(base.Task):
    """dm_control Task of the family (used by ``control.Environment`` and the perf benchmark)."""

    def initialize_episode(self, physics: ReacherPhysics) -> None:
        """Random joint angles and target (:func:`initialize_episode`)."""
        initialize_episode(physics, self.random)
        super().initialize_episode(physics)

    def get_observation(self, physics: ReacherPhysics) -> dict[str, Array]:
        """cos q, sin q, q̇ and target − fingertip (flattened in that order)."""
        qpos = physics.position()
        return {
            "joint_cos": np.cos(qpos),
            "joint_sin": np.sin(qpos),
            "velocity": physics.velocity().copy(),
            "to_target": physics.finger_to_target(),
        }

    def get_reward(self, physics: ReacherPhysics) -> float:
        """Tolerance on the fingertip-to-target distance (:func:`reward`)."""
        dx, dy = physics.finger_to_target()
        return reward(float(dx), float(dy))[0]


def target_position(radius: float, angle: float) -> Array:
    """The (x, y) of a target at polar (radius, angle) about the base."""
    return np.array([radius * math.cos(angle), radius * math.sin(angle)])


def make_physics(n: int) -> ReacherPhysics:
    """A Physics of the n-link model."""
    root = make_model(n)
    return ReacherPhysics.from_xml_string(root.to_xml_string(), assets=root.get_assets())


def dm_control_environment(n: int, seed: int | None = None) -> control.Environment:
    """The same task as a dm_control ``control.Environment`` (1000 steps)."""
    return control.Environment(make_physics(n), ReacherTask(random=seed), time_limit=1000 * TIMESTEP)


def discrete_actions(n: int) -> Array:
    """f_A⁺: {0, ±e_i} (module docstring)."""
    eye = np.eye(n)
    return np.array([np.zeros(n)] + [s * eye[i] for i in range(n) for s in (1.0, -1.0)])


PRIMITIVE_SEED = 2000
"""The primitive set of the n-link reacher is ``primitive_vectors(n, PRIMITIVE_SEED + n)``."""


def lever_arms(n: int) -> Array:
    """r_j = L (n − j)/n: distance from joint j to the fingertip of the stretched arm."""
    return ARM_LENGTH * (n - np.arange(n)) / n


def observation_scale(n: int) -> Array:
    """Per-dimension observation scales (module docstring)."""
    r = lever_arms(n)
    decision = ACTION_REPEAT * TIMESTEP
    return np.concatenate([TARGET_SIZE / r, TARGET_SIZE / r, TARGET_SIZE / (r * decision), np.full(2, TARGET_SIZE)])


def fingertip_jacobian(cos_q: Array, sin_q: Array) -> Array:
    """∂ fingertip / ∂q (shape (2, n)) from the joint angles' cos and sin."""
    n = cos_q.shape[0]
    phi = np.cumsum(np.arctan2(sin_q, cos_q))
    link = ARM_LENGTH / n
    # fingertip = Σ_k link·(cos φ_k, sin φ_k) with φ_k = Σ_{j≤k} q_j, so column j sums the links k ≥ j.
    jx = -link * np.cumsum(np.sin(phi)[::-1])[::-1]
    jy = link * np.cumsum(np.cos(phi)[::-1])[::-1]
    return np.stack([jx, jy])


def oracle_policy(obs: Array) -> Array:
    """Damped-least-squares IK plus velocity damping, from the observation alone."""
    n = (obs.shape[0] - 2) // 3
    jac = fingertip_jacobian(obs[:n], obs[n:2 * n])
    dq = jac.T @ np.linalg.solve(jac @ jac.T + DLS_DAMPING**2 * np.eye(2), obs[3 * n:])
    return np.clip(KP * dq - KD * obs[2 * n:3 * n], -1.0, 1.0)


class ReacherEnv(LeanMujocoEnv):
    """Gymnasium env of the family: a lean loop over the dm_control Physics (spec: module docstring)."""

    def __init__(self, n: int = 2, render_mode: str | None = None) -> None:
        _check_links(n)
        self.n = n
        self._attach(make_physics(n), render_mode, [f"link{i}" for i in range(n)])
        self._ctrl = self._data.ctrl
        self._sensordata = self._data.sensordata
        self._obs_index = observation_index(n)
        mujoco.mj_forward(self._model, self._data)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (3 * n + 2,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (n,), np.float64)
        self.task_info = TaskInfo(
            obs_scale=observation_scale(n),
            discrete_actions=discrete_actions(n),
            primitives=PrimitiveActions(primitive_vectors(n, PRIMITIVE_SEED + n)),
            oracle=oracle_policy,
            reward_dims=(3 * n, 3 * n + 1),  # target − fingertip: the reward is a function of it alone
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Array, dict]:
        """Random joint angles and target (module docstring)."""
        super().reset(seed=seed)
        mujoco.mj_resetData(self._model, self._data)
        initialize_episode(self.physics, self.np_random)
        mujoco.mj_forward(self._model, self._data)
        return self._sensordata[self._obs_index], {}

    def step(self, action: Array) -> tuple[Array, float, bool, bool, dict]:
        """One control step (one physics step of 0.02 s)."""
        self._ctrl[:] = action
        # mj_step split as dm_control's Physics.step does: finish this state's step, then
        # compute the new state's kinematics and sensors, which hold the observation.
        mujoco.mj_step2(self._model, self._data)
        mujoco.mj_step1(self._model, self._data)
        obs = self._sensordata[self._obs_index]
        r, dist = reward(obs[-2], obs[-1])
        return obs, r, False, False, {"distance": dist}


