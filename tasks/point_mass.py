"""Point mass with d slide joints — dm_control's point mass generalised to d_a = d.

Ids: ``grl_bench/PointMass-d{2,4,8,16}-v0``.

The d slide joints are d/2 planar point masses ("lanes"), each dm_control's point
mass (mass 0.3 kg, joint damping 1, motor gear 0.1, joint range ±0.29 m, timestep
0.02 s, contacts off), side by side. One action coordinate drives one joint; the
target is a point in ℝ^d, so reaching it means placing every mass on its lane's
target at once. d = 2 is dm_control's point mass with a random target.

Observation (float64, shape (2d,))

    | index      | meaning                              | unit |
    |------------|--------------------------------------|------|
    | 0 .. d−1   | target − position, per joint         | m    |
    | d .. 2d−1  | joint velocity                       | m/s  |

Action (shape (d,), box [−1, 1]^d): motor control of each slide joint (force 0.1·a N).

Reward per control step, in [0, 1]:
``tolerance(‖target − q‖ / √(d/2), bounds=(0, 0.02), margin=0.2, sigmoid="gaussian")``
— dm_control's ``rewards.tolerance``; the distance is normalised by √(d/2) so that a
given per-lane accuracy earns the same reward at every d, and the margin shapes the
reward so the d_a axis measures action inference, not a needle-in-a-haystack search
(docs/design.md §9, lesson 4). dm_control's small control cost is left out (the reward is
a function of the distance alone); ``info`` carries the distance.

Start: positions uniform in [−0.25, 0.25]^d, velocities 0, target uniform in
[−0.2, 0.2]^d, all drawn from the env's seeded generator.
Episode end: never terminates; truncated after 1000 control steps (20 s), by Gymnasium's
TimeLimit from the registration.

Discrete set f_A⁺ (Ch. 7 baseline): {0} ∪ {±e_i}, 2d + 1 actions; for d = 2 also the
four diagonals (±1, ±1)/√2·√2 clipped to the box, i.e. 8 headings + zero.
Opaque primitives: max(16, 4d) fixed vectors (f_A⁺'s axis moves ±e_i and ±e_i/2, then
random unit directions), shuffled with a fixed seed, exposed as indices only.
Oracle: PD control a = clip(20 (target − q) − 2 q̇).
Observation scales for the kernel: 0.05 m for target − q, 0.05 m/s for velocities.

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

DIMS = (2, 4, 8, 16)
TARGET_SIZE = 0.02
MARGIN = 0.2
JOINT_RANGE = 0.29
LANE_SPACING = 0.7
KP, KD = 20.0, 2.0


def make_model(d: int) -> mjcf.RootElement:
    """The MJCF model of the d-joint point mass, built with PyMJCF."""
    if d not in DIMS:
        raise ValueError(f"d={d} is not one of {DIMS}")
    root = mjcf.RootElement(model=f"point_mass_d{d}")
    root.option.timestep = 0.02
    root.option.flag.contact = "disable"
    root.default.joint.set_attributes(type="slide", limited=True, range=[-JOINT_RANGE, JOINT_RANGE], damping=1)
    root.default.motor.set_attributes(gear=[0.1], ctrlrange=[-1, 1], ctrllimited=True)
    wb = root.worldbody
    wb.add("light", name="light", pos=[LANE_SPACING * (d // 2 - 1) / 2, 0, 2])
    for k in range(d // 2):
        x0 = LANE_SPACING * k
        wb.add("geom", name=f"ground{k}", type="plane", pos=[x0, 0, 0], size=[0.3, 0.3, 0.1], rgba=[0.3, 0.4, 0.5, 1])
        body = wb.add("body", name=f"mass{k}", pos=[x0, 0, 0.01])
        body.add("joint", name=f"slide{2 * k}", axis=[1, 0, 0])
        body.add("joint", name=f"slide{2 * k + 1}", axis=[0, 1, 0])
        body.add("geom", name=f"mass{k}", type="sphere", size=[0.01], mass=0.3, rgba=[0.7, 0.5, 0.3, 1])
        wb.add("geom", name=f"target{k}", type="sphere", pos=[x0, 0, 0.01], size=[TARGET_SIZE],
               rgba=[0.6, 0.3, 0.3, 0.5], contype=0, conaffinity=0)
    for i in range(d):
        root.actuator.add("motor", name=f"motor{i}", joint=f"slide{i}")
    root.worldbody.add("camera", name="fixed", pos=[LANE_SPACING * (d // 2 - 1) / 2, 0, 0.75 + 0.35 * (d // 2 - 1)])
    return root


class PointMassPhysics(dm_mujoco.Physics):
    """Physics of the d-joint point mass: named geometry queries only."""

    def set_target(self, target: Array) -> None:
        """Place the target geoms (for rendering) at ``target`` (shape (d,))."""
        d = target.shape[0]
        for k in range(d // 2):
            self.named.model.geom_pos[f"target{k}", :2] = [LANE_SPACING * k + target[2 * k], target[2 * k + 1]]

    def target(self) -> Array:
        """The target in joint coordinates, read back from the target geoms."""
        n = self.model.nu // 2
        pos = np.stack([self.named.model.geom_pos[f"target{k}", :2] for k in range(n)])
        pos[:, 0] -= LANE_SPACING * np.arange(n)
        return pos.reshape(-1)

    def mass_to_target(self) -> Array:
        """target − q, per joint."""
        return self.target() - self.data.qpos

    def mass_to_target_dist(self) -> float:
        """Normalised distance ‖target − q‖ / √(d/2)."""
        return float(np.linalg.norm(self.mass_to_target()) / np.sqrt(self.model.nu / 2))


# Written once: PointMassTask (dm_control) and PointMassEnv (the lean loop) both call these two.


def initialize_episode(physics: PointMassPhysics, random: np.random.Generator | np.random.RandomState) -> Array:
    """The start state (module docstring), drawn from ``random``: positions uniform in
    [−0.25, 0.25]^d, velocities 0, then the target uniform in [−0.2, 0.2]^d, placed in the
    target geoms. Returns the target.

    Writes positions, velocities and the target only; the caller resets the rest of the state
    before (``mj_resetData``, or dm_control's ``reset_context``) and runs ``mj_forward`` after.
    """
    d = physics.model.nu
    physics.data.qpos[:] = random.uniform(-0.25, 0.25, d)
    physics.data.qvel[:] = 0.0
    target = random.uniform(-0.2, 0.2, d)
    physics.set_target(target)
    return target


def reward(to_target: Array) -> tuple[float, float]:
    """(reward, normalised distance) of target − q (shape (d,)): the distance is
    ‖target − q‖ / √(d/2), the reward dm_control's ``tolerance`` of it (module docstring)."""
    dist = math.sqrt(float(to_target @ to_target)) / math.sqrt(to_target.shape[0] / 2)
    return tolerance_gaussian(dist, 0.0, TARGET_SIZE, MARGIN), dist


class PointMassTask(base.Task):
    """dm_control Task of the family (used by ``control.Environment`` and the perf benchmark)."""

    def initialize_episode(self, physics: PointMassPhysics) -> None:
        """Random start and target (:func:`initialize_episode`)."""
        initialize_episode(physics, self.random)
        super().initialize_episode(physics)

    def get_observation(self, physics: PointMassPhysics) -> dict[str, Array]:
        """target − q and q̇."""
        return {"to_target": physics.mass_to_target(), "velocity": physics.velocity().copy()}

    def get_reward(self, physics: PointMassPhysics) -> float:
        """Tolerance on the normalised distance (:func:`reward`)."""
        return reward(physics.mass_to_target())[0]


def make_physics(d: int) -> PointMassPhysics:
    """A Physics of the d-joint model."""
    root = make_model(d)
    return PointMassPhysics.from_xml_string(root.to_xml_string(), assets=root.get_assets())


def dm_control_environment(d: int, seed: int | None = None) -> control.Environment:
    """The same task as a dm_control ``control.Environment`` (1000 steps)."""
    return control.Environment(make_physics(d), PointMassTask(random=seed), time_limit=20.0)


def discrete_actions(d: int) -> Array:
    """f_A⁺: {0, ±e_i}, plus the diagonals when d = 2 (module docstring)."""
    eye = np.eye(d)
    acts = [np.zeros(d)] + [s * eye[i] for i in range(d) for s in (1.0, -1.0)]
    if d == 2:
        acts += [np.array([sx, sy]) for sx in (1.0, -1.0) for sy in (1.0, -1.0)]
    return np.array(acts)


PRIMITIVE_SEED = 1000
"""The primitive set of PointMass-d is ``primitive_vectors(d, PRIMITIVE_SEED + d)``."""


def oracle_policy(obs: Array) -> Array:
    """PD controller toward the target from the observation alone."""
    d = obs.shape[0] // 2
    return np.clip(KP * obs[:d] - KD * obs[d:], -1.0, 1.0)


class PointMassEnv(LeanMujocoEnv):
    """Gymnasium env of the family: a lean loop over the dm_control Physics (spec: module docstring)."""

    def __init__(self, d: int = 2, render_mode: str | None = None) -> None:
        if d not in DIMS:
            raise ValueError(f"d={d} is not one of {DIMS}")
        self.d = d
        self._attach(make_physics(d), render_mode, [f"mass{k}" for k in range(d // 2)])
        # views into MjData, cached: each attribute access builds a new array object
        self._ctrl, self._qpos, self._qvel = self._data.ctrl, self._data.qpos, self._data.qvel
        self._target = np.zeros(d)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (2 * d,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (d,), np.float64)
        self.task_info = TaskInfo(
            obs_scale=np.concatenate([np.full(d, 0.05), np.full(d, 0.05)]),
            discrete_actions=discrete_actions(d),
            primitives=PrimitiveActions(primitive_vectors(d, PRIMITIVE_SEED + d)),
            oracle=oracle_policy,
        )

    def _obs(self) -> Array:
        return np.concatenate([self._target - self._data.qpos, self._data.qvel])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Array, dict]:
        """Random start and target (module docstring)."""
        super().reset(seed=seed)
        mujoco.mj_resetData(self._model, self._data)
        self._target = initialize_episode(self.physics, self.np_random)
        mujoco.mj_forward(self._model, self._data)
        return self._obs(), {}

    def step(self, action: Array) -> tuple[Array, float, bool, bool, dict]:
        """One control step (one physics step of 0.02 s)."""
        self._ctrl[:] = action
        mujoco.mj_step(self._model, self._data)
        d = self.d
        obs = np.empty(2 * d)
        np.subtract(self._target, self._qpos, out=obs[:d])
        obs[d:] = self._qvel
        r, dist = reward(obs[:d])
        return obs, r, False, False, {"distance": dist}


