"""The suite's own task ids — the ``grl_bench.tasks`` entry points.

Kept apart from the env modules on purpose: registering the ids (which ``import
grl_bench`` does) must not import an env module, or importing ``tasks.navigation``
before ``grl_bench`` would be circular. The env modules check at import that their
constants agree with these (see ``tests/test_tasks.py``).
"""

from __future__ import annotations

from grl_bench.envs import TaskSpec

POINT_MASS_DIMS = (2, 4, 8, 16)
REACHER_LINKS = (2, 3, 5, 8)
REACHER_ACTION_REPEAT = 4
NAVIGATION_WAYPOINTS = (2, 4, 8)
NAVIGATION_MAX_DECISIONS = 150


def point_mass_specs() -> list[TaskSpec]:
    """``grl_bench/PointMass-d{2,4,8,16}-v0`` (tasks/point_mass.py)."""
    return [
        TaskSpec(id=f"grl_bench/PointMass-d{d}-v0", family="point_mass",
                 entry_point="grl_bench.tasks.point_mass:PointMassEnv",
                 action_dim=d, kwargs={"d": d}, max_episode_steps=1000, default_action_repeat=8,
                 tags=("benchmarking", "testing") if d == 2 else ("benchmarking",))
        for d in POINT_MASS_DIMS
    ]


def reacher_specs() -> list[TaskSpec]:
    """``grl_bench/Reacher-{2,3,5,8}link-v0`` (tasks/reacher.py)."""
    return [
        TaskSpec(id=f"grl_bench/Reacher-{n}link-v0", family="reacher", entry_point="grl_bench.tasks.reacher:ReacherEnv",
                 action_dim=n, kwargs={"n": n}, max_episode_steps=1000, default_action_repeat=REACHER_ACTION_REPEAT,
                 tags=("benchmarking", "testing") if n == 2 else ("benchmarking",))
        for n in REACHER_LINKS
    ]


def navigation_specs() -> list[TaskSpec]:
    """``grl_bench/Navigation-Polar-v0`` and ``-Waypoints{2,4,8}-v0`` (tasks/navigation.py)."""
    polar = TaskSpec(id="grl_bench/Navigation-Polar-v0", family="navigation",
                     entry_point="grl_bench.tasks.navigation:NavigationEnv", action_dim=2, kwargs={"operator": "polar"},
                     max_episode_steps=NAVIGATION_MAX_DECISIONS, default_action_repeat=1,
                     tags=("benchmarking", "testing"))
    waypoints = [
        TaskSpec(id=f"grl_bench/Navigation-Waypoints{k}-v0", family="navigation",
                 entry_point="grl_bench.tasks.navigation:NavigationEnv", action_dim=2 * k,
                 kwargs={"operator": "waypoints", "k": k}, max_episode_steps=NAVIGATION_MAX_DECISIONS,
                 default_action_repeat=1, tags=("benchmarking",))
        for k in NAVIGATION_WAYPOINTS
    ]
    return [polar, *waypoints]
