"""The navigation family: the blocked straight line, the planner as a tight lower bound, the
geodesic reward and its distance field, the oracle's SPL and return, the action operators and
the info fields the SPL score is computed from."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import mujoco
import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph
from grl_bench.tasks import navigation as nav

from grl_bench.envs import task_registry

IDS = {
    "grl_bench/Navigation-Polar-v0": ("polar", None),
    "grl_bench/Navigation-Waypoints2-v0": ("waypoints", 2),
    "grl_bench/Navigation-Waypoints4-v0": ("waypoints", 4),
    "grl_bench/Navigation-Waypoints8-v0": ("waypoints", 8),
}
FLAG = np.asarray(nav.ARENA.flag)


def _rect_distance(points: np.ndarray) -> np.ndarray:
    """Distance from each point (n, 2) to the nearest wall or obstacle rectangle."""
    r = nav.ARENA.rectangle_array()
    p = np.atleast_2d(points)[:, None, :]
    dx = np.maximum(np.maximum(r[None, :, 0] - p[..., 0], p[..., 0] - r[None, :, 1]), 0.0)
    dy = np.maximum(np.maximum(r[None, :, 2] - p[..., 1], p[..., 1] - r[None, :, 3]), 0.0)
    return np.hypot(dx, dy).min(axis=1)


Policy = Callable[[np.ndarray], np.ndarray]


def _episode(env: nav.NavigationEnv, policy: Policy, seed: int | None = None,
             start: np.ndarray | None = None) -> tuple[dict, list[float], list[dict]]:
    """A full episode of MAX_DECISIONS decisions (the env never ends one itself): the last
    info, the rewards and every step's info."""
    options = None if start is None else {"start": start}
    obs, info = env.reset(seed=seed, options=options)
    rewards, infos = [], []
    for _ in range(nav.MAX_DECISIONS):
        obs, r, term, trunc, info = env.step(policy(obs))
        rewards.append(r)
        infos.append(info)
        assert not term and not trunc, "arrival does not end the episode; TimeLimit truncates"
    return info, rewards, infos


def _first_arrival(infos: list[dict]) -> int | None:
    return next((i for i, info in enumerate(infos) if info["is_success"]), None)


def _in_flag(point: np.ndarray) -> bool:
    return float(np.linalg.norm(np.asarray(point) - FLAG)) <= nav.ARENA.flag_radius


def _greedy(env: nav.NavigationEnv) -> Policy:
    """Full steps straight at the flag: greedy descent of the Euclidean distance."""
    def policy(obs: np.ndarray) -> np.ndarray:
        d = FLAG - obs[:2]
        phi = math.atan2(d[1], d[0])
        if isinstance(env.operator, nav.PolarOperator):
            return np.array([1.0, phi / math.pi])
        u = np.array([math.cos(phi), math.sin(phi)])
        return np.tile(u / np.abs(u).max(), env.operator.k)
    return policy


# ------------------------------------------------------------------------- registry
def test_ids_and_action_dimensions() -> None:
    reg = task_registry()
    for task_id, (op, k) in IDS.items():
        spec = reg[task_id]
        d_a = 2 if op == "polar" else 2 * k
        assert spec.action_dim == d_a and spec.kwargs == ({"operator": op} if k is None else {"operator": op, "k": k})
        assert spec.default_action_repeat == 1, "one env step is one decision"
        assert spec.max_episode_steps == nav.MAX_DECISIONS
        env = nav.NavigationEnv(**spec.kwargs)
        assert env.action_space.shape == (d_a,)
        assert env.task_info.score == "spl"
        assert env.task_info.discrete_actions.shape == (12, d_a)
        assert len(env.task_info.primitives) == max(32, 4 * d_a)


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="one of"):
        nav.NavigationEnv("waypoints", 3)
    with pytest.raises(ValueError, match="operator"):
        nav.NavigationEnv("spiral")
    env = nav.NavigationEnv("polar")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="not free"):
        env.reset(options={"start": (0.0, 0.3)})  # inside trap_top


# ------------------------------------------------------------------------- arena
def test_model_geoms_match_the_obstacle_map() -> None:
    env = nav.NavigationEnv("polar")
    named = env.physics.named.model
    for rect in nav.obstacle_map().rectangles():
        np.testing.assert_allclose(named.geom_pos[rect.name, :2], rect.centre)
        np.testing.assert_allclose(named.geom_size[rect.name, :2], rect.half_size)
    np.testing.assert_allclose(env.physics.flag_position(), FLAG)
    assert named.geom_size["flag", 0] == nav.ARENA.flag_radius


def test_one_arena_layout_from_the_geometry_module() -> None:
    from grl_bench.tasks import navigation_geometry as geometry

    from grl_bench import envs

    assert nav.ArenaLayout is envs.ArenaLayout and nav.Rect is envs.Rect, "the engine's one layout class"
    assert nav.ARENA is geometry.ARENA and nav.obstacle_map() is nav.ARENA
    for name in ("VisibilityGraphPlanner", "GeodesicField", "grown_octagon", "planner", "shortest_path",
                 "shortest_path_to_flag", "clearance_to_rectangles", "geodesic_field", "BODY_RADIUS"):
        assert getattr(nav, name) is getattr(geometry, name), name
    assert nav.NavigationEnv("polar").task_info.arena is nav.ARENA


def test_straight_line_from_start_to_flag_is_blocked() -> None:
    start = np.asarray(nav.ARENA.start_centre)
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    segment = start + t * (FLAG - start)
    assert np.any(_rect_distance(segment) == 0.0), "the segment passes through an obstacle"
    assert not nav.planner().segments_clear(start, FLAG)[0]
    corners = start + nav.ARENA.start_half_size * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])
    assert not np.any(nav.planner().segments_clear(corners, np.repeat(FLAG[None], 4, 0)))


@pytest.mark.parametrize("task_id", ["grl_bench/Navigation-Polar-v0", "grl_bench/Navigation-Waypoints4-v0"])
def test_greedy_straight_line_policy_fails(task_id: str) -> None:
    env = nav.NavigationEnv(*IDS[task_id])
    corner = np.array([0.35 - nav.BODY_RADIUS, 0.25 - nav.BODY_RADIUS])
    corner_reward = nav.geodesic_reward(nav.geodesic_field().distance(*corner))
    euclidean = float(np.linalg.norm(FLAG - corner)) - nav.ARENA.flag_radius
    assert corner_reward < 0.1 < 0.4 < nav.geodesic_reward(euclidean), "the trap is not rewarded as near"
    for seed in range(3):
        info, rewards, infos = _episode(env, _greedy(env), seed=seed)
        assert not info["is_success"] and not any(i["reward_flag"] for i in infos)
        pos = env.physics.body_position()
        # stuck in the trap's inner corner (trap_side's west face, trap_top's south face)
        np.testing.assert_allclose(pos, corner, atol=0.01)
        # walking into the trap lowers the reward: the corner is farther from the flag by the
        # only way out than the open floor the greedy policy crossed on its way in
        assert rewards[-1] == pytest.approx(corner_reward, abs=0.01) and rewards[-1] < max(rewards) - 0.025
        assert sum(rewards) < 0.2 * nav.MAX_DECISIONS


def test_walls_stop_the_body() -> None:
    env = nav.NavigationEnv("waypoints", 2)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    closest = np.inf
    for _ in range(150):  # bang-bang actions push into walls at full force
        obs, *_ = env.step(rng.choice([-1.0, 1.0], 4))
        closest = min(closest, float(_rect_distance(obs[:2])[0]))
    assert closest > nav.BODY_RADIUS - 0.003, "no tunnelling, contact penetration of millimetres"


# ------------------------------------------------------------------------- planner
def test_planner_is_a_tight_lower_bound_of_a_fine_grid_path() -> None:
    # 16-connected grid (king and knight moves) of 1 cm cells whose centres keep the body's
    # radius off every rectangle: its paths are (up to the cell size) feasible for the body and
    # at most 1/cos(atan(1/2)/2) ≈ 1.0275 times too long.
    h = 0.01
    xs = np.arange(-1.0 + h / 2, 1.0, h)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
    free = (_rect_distance(cells) >= nav.BODY_RADIUS).reshape(gx.shape)
    n = len(xs)
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    rows, cols, weights = [], [], []
    for di, dj in [(1, 0), (0, 1), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1)]:
        i2, j2 = ii + di, jj + dj
        ok = (i2 >= 0) & (i2 < n) & (j2 >= 0) & (j2 < n)
        a, b = (ii[ok], jj[ok]), (i2[ok], j2[ok])
        both = free[a] & free[b]
        rows.append((a[0] * n + a[1])[both])
        cols.append((b[0] * n + b[1])[both])
        weights.append(np.full(int(both.sum()), h * math.hypot(di, dj)))
    graph = scipy.sparse.coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                                    shape=(n * n, n * n)).tocsr()
    rng = np.random.default_rng(1)
    goal_cell = int(np.argmin(np.linalg.norm(cells - FLAG, axis=1)))
    dist = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=goal_cell)
    for _ in range(5):
        start = nav.sample_start(rng)
        cell = int(np.argmin(np.linalg.norm(cells - start, axis=1)))
        grid_len = dist[cell]
        _, length = nav.shortest_path(start, FLAG)
        assert length <= grid_len + h, "the planner's length is a lower bound"
        assert grid_len <= 1.0275 * length + 2 * h, "and a tight one"


def test_planner_paths_keep_their_clearance() -> None:
    rng = np.random.default_rng(2)
    for circumscribed, min_gap in [(False, nav.BODY_RADIUS / math.sqrt(2)), (True, nav.ORACLE_CLEARANCE)]:
        clearance = nav.ORACLE_CLEARANCE if circumscribed else nav.BODY_RADIUS
        for _ in range(5):
            start = nav.sample_start(rng)
            waypoints, length = nav.shortest_path(start, FLAG, clearance, circumscribed)
            np.testing.assert_allclose(waypoints[0], start)
            np.testing.assert_allclose(waypoints[-1], FLAG)
            assert length == pytest.approx(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())
            t = np.linspace(0, 1, 200)[:, None]
            samples = np.concatenate([a + t * (b - a) for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)])
            assert _rect_distance(samples).min() >= min_gap - 1e-9


def test_shortest_path_to_flag_region_subtracts_the_radius() -> None:
    start = np.array([0.7, 0.3])  # in sight of the flag
    assert nav.shortest_path_to_flag(start) == pytest.approx(0.4 - nav.ARENA.flag_radius)
    assert nav.shortest_path_to_flag(FLAG + 0.01) == 0.0


# ------------------------------------------------------------------------- geodesic reward
def test_geodesic_field_matches_the_planner() -> None:
    field = nav.geodesic_field()
    assert field is nav.geodesic_field(), "built once per process"
    assert np.all(np.isfinite(field.values)) and field.cell <= 0.02
    rng = np.random.default_rng(11)
    points = [p for p in rng.uniform(-1.0, 1.0, (600, 2)) if nav.planner().is_free(p)]
    assert len(points) >= 300
    geodesic = field.distances(np.array(points))
    planned = np.array([nav.shortest_path_to_flag(p) for p in points])
    # the planner is a tight lower bound (inscribed octagons), the grid path a slight overestimate
    assert np.all(geodesic >= planned - 2e-3)
    assert np.all(geodesic <= 1.02 * planned + 5e-3), np.max(geodesic - planned)
    assert np.mean(np.abs(geodesic - planned) / np.maximum(planned, 0.1)) < 0.01
    assert field.distance(*FLAG) == 0.0 and field.distance(*(FLAG + [0.0, 0.079])) == 0.0
    assert 0.0 < field.distance(*(FLAG + [0.0, 0.09])) == pytest.approx(0.01, abs=2e-3)


def test_reward_is_dense_geodesic_and_follows_the_corridor() -> None:
    field = nav.geodesic_field()
    assert nav.geodesic_reward(0.0) == 1.0
    wide, narrow = nav.REWARD_MARGINS
    # at the wide margin: ½·0.1 from the wide term, ½·(≈0) from the narrow one
    assert nav.geodesic_reward(wide) == pytest.approx(0.5 * nav.REWARD_VALUE_AT_MARGIN, abs=1e-12)
    assert nav.geodesic_reward(narrow) > 0.5 and nav.geodesic_reward(0.3) < 0.6, "entering the flag pays"
    # along the shortest path from the start the reward rises monotonically to 1
    waypoints, _ = nav.shortest_path(nav.ARENA.start_centre, FLAG)
    t = np.linspace(0.0, 1.0, 100)[:, None]
    samples = np.concatenate([a + t * (b - a) for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)])
    r = np.array([nav.geodesic_reward(d) for d in field.distances(samples)])
    assert np.all(np.diff(r) >= -1e-3) and r[-1] == 1.0
    # a start-region state earns a small but nonzero reward, the corridor more than the trap
    corners = nav.ARENA.start_centre + nav.ARENA.start_half_size * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])
    start_r = [nav.geodesic_reward(d) for d in field.distances(corners)]
    assert 0.015 < min(start_r) <= max(start_r) < 0.06
    corridor, trap = np.array([-0.5, 0.3]), np.array([0.3, 0.2])
    assert np.linalg.norm(corridor - FLAG) > np.linalg.norm(trap - FLAG)
    assert nav.geodesic_reward(field.distance(*corridor)) > nav.geodesic_reward(field.distance(*trap)) + 0.1


def test_reward_lookup_is_cheap_next_to_the_physics() -> None:
    env = nav.NavigationEnv("polar")
    env.reset(seed=0)
    model, data, field = env.physics.model.ptr, env.physics.data.ptr, nav.geodesic_field()

    def best_of(fn: Callable[[], None], n: int) -> float:
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            times.append((time.perf_counter() - t0) / n)
        return min(times)

    physics = best_of(lambda: mujoco.mj_step(model, data), 200) * nav.N_SUBSTEPS
    lookup = best_of(lambda: nav.geodesic_reward(field.distance(0.1234, -0.4321)), 200)
    assert lookup < 0.1 * physics, (lookup, physics)


def test_spl_by_hand() -> None:
    assert nav.spl(True, 2.0, 2.5) == pytest.approx(0.8)
    assert nav.spl(True, 2.0, 1.9) == pytest.approx(1.0), "a path shorter than l counts as l"
    assert nav.spl(False, 2.0, 2.0) == 0.0
    assert nav.spl(True, 0.0, 0.0) == 1.0
    np.testing.assert_allclose(nav.spl(np.array([1, 0, 1]), np.array([1.0, 1.0, 3.0]), np.array([2.0, 1.0, 4.0])),
                               [0.5, 0.0, 0.75])


# ------------------------------------------------------------------------- oracle and SPL
@pytest.mark.parametrize("task_id", sorted(IDS))
def test_oracle_spl_near_one_and_stays_in_the_flag(task_id: str) -> None:
    env = nav.NavigationEnv(*IDS[task_id])
    scores = []
    for seed in range(5):
        oracle = env.task_info.oracle
        obs, _ = env.reset(seed=seed)
        infos, rewards, positions = [], [], []
        for _ in range(nav.MAX_DECISIONS):
            obs, r, term, trunc, info = env.step(oracle(obs))
            infos.append(info)
            rewards.append(r)
            positions.append(obs[:2])
        first = _first_arrival(infos)
        assert first is not None and first < 15, "about 2.2 m at r_max = 0.25 m per decision"
        assert all(i["is_success"] for i in infos[first:]), "is_success stays True"
        assert all(i["path_length"] == infos[first]["path_length"] for i in infos[first:]), "frozen at arrival"
        assert all(_in_flag(p) for p in positions[first + 1:]), "the oracle stays in the flag"
        assert all(r == 1.0 for r in rewards[first + 1:])
        assert np.all(np.diff(rewards[:first + 1]) > 0), "the reward rises on the way"
        assert info["shortest_path_length"] <= info["path_length"], "the planner's path is never longer"
        scores.append(nav.spl(info["is_success"], info["shortest_path_length"], info["path_length"]))
    assert min(scores) >= 0.98, scores


@pytest.mark.parametrize("task_id", ["grl_bench/Navigation-Polar-v0", "grl_bench/Navigation-Waypoints8-v0"])
def test_oracle_return_far_above_random(task_id: str) -> None:
    env = nav.NavigationEnv(*IDS[task_id])
    returns: dict[str, list[float]] = {"oracle": [], "random": []}
    for seed in range(1000, 1020):
        for name in returns:
            env.action_space.seed(seed)
            policy = env.task_info.oracle if name == "oracle" else (lambda obs: env.action_space.sample())
            _, rewards, _ = _episode(env, policy, seed=seed)
            returns[name].append(sum(rewards))
    oracle, random = np.mean(returns["oracle"]), np.mean(returns["random"])
    assert oracle >= 0.95 * nav.MAX_DECISIONS
    assert 0.0 < random < 0.25 * oracle and max(returns["random"]) < min(returns["oracle"]) / 2


def test_oracle_from_anywhere() -> None:
    env = nav.NavigationEnv("polar")
    rng = np.random.default_rng(3)
    starts = [p for p in rng.uniform(-0.95, 0.95, (60, 2)) if nav.planner().is_free(p)][:15]
    for start in starts:  # inside the trap, the dead end under the shelf, beside walls, ...
        info, rewards, _ = _episode(env, env.task_info.oracle, start=start)
        assert info["is_success"] and rewards[-1] == 1.0
        assert nav.spl(True, info["shortest_path_length"], info["path_length"]) >= 0.9


def test_path_length_freezes_at_the_first_arrival() -> None:
    env = nav.NavigationEnv("polar")
    start = FLAG - [0.0, 0.14]  # 6 cm south of the disk; a full step north passes through it
    obs, info = env.reset(options={"start": start})
    assert not info["is_success"] and info["shortest_path_length"] == pytest.approx(0.06)
    obs, r, term, trunc, info = env.step(np.array([1.0, 0.5]))  # 0.25 m north
    assert obs[1] > FLAG[1] + nav.ARENA.flag_radius, "ended beyond the disk"
    assert info["is_success"] and not term and info["reward_flag"] == 0.0 and r < 1.0
    assert info["path_length"] == pytest.approx(0.06, abs=0.005), "the path up to the entering physics step"
    frozen = info["path_length"]
    assert nav.spl(True, info["shortest_path_length"], frozen) > 0.9
    for action in ([1.0, -0.5], [1.0, 1.0], [-1.0, 0.0]):  # south through the flag, west, stay
        obs, r, term, trunc, info = env.step(np.array(action))
        assert info["is_success"] and info["path_length"] == frozen and not term
    obs, info = env.reset(options={"start": FLAG})
    assert info["is_success"] and info["path_length"] == 0.0 and info["reward_flag"] == 1.0
    assert nav.spl(info["is_success"], info["shortest_path_length"], info["path_length"]) == 1.0


def test_spl_zero_for_a_policy_that_never_arrives() -> None:
    env = nav.NavigationEnv("polar")
    east_west = [np.array([0.0, 0.0]), np.array([0.0, 1.0])]  # Δr = r_max/2, east then west
    k = iter(range(10**6))
    info, rewards, _ = _episode(env, lambda obs: east_west[next(k) % 2], seed=0)
    assert len(rewards) == nav.MAX_DECISIONS and not info["is_success"]
    assert info["path_length"] == pytest.approx(nav.MAX_DECISIONS * nav.R_MAX / 2, rel=0.05)
    assert nav.spl(info["is_success"], info["shortest_path_length"], info["path_length"]) == 0.0


# ------------------------------------------------------------------------- operators
@pytest.mark.parametrize("task_id", sorted(IDS))
def test_discrete_set_moves_along_the_clock_directions(task_id: str) -> None:
    env = nav.NavigationEnv(*IDS[task_id])
    centre = np.array([-0.3, -0.3])  # open floor, > r_max from every obstacle
    for i, action in enumerate(env.task_info.discrete_actions):
        env.reset(options={"start": centre})
        obs, _, _, _, info = env.step(action)
        move = obs[:2] - centre
        assert np.linalg.norm(move) == pytest.approx(nav.R_MAX, abs=0.003)
        assert math.atan2(move[1], move[0]) % (2 * math.pi) == pytest.approx(math.radians(30 * i), abs=0.01)
        assert info["path_length"] == pytest.approx(nav.R_MAX, abs=0.005)
        assert np.linalg.norm(obs[2:]) < 0.02, "nearly at rest when the decision ends"


def test_waypoints_are_traversed_in_order() -> None:
    env = nav.NavigationEnv("waypoints", 4)
    start = np.array([-0.5, -0.5])
    action = np.array([1, 0, 1, 0, 0, 1, 0, 1], dtype=float)  # east, east, north, north
    env.reset(options={"start": start})
    trace = []
    controls = nav.reference_controls(env.operator.path(start, action))
    model, data = env.physics.model.ptr, env.physics.data.ptr
    for u in controls:
        data.ctrl[:] = u
        mujoco.mj_step(model, data)
        trace.append(data.qpos[:2].copy())
    trace = np.array(trace)
    corner = start + [2 * env.operator.step, 0.0]
    assert np.linalg.norm(trace - corner, axis=1).min() < 0.01, "passes the corner waypoint"
    np.testing.assert_allclose(trace[-1], start + 2 * env.operator.step, atol=0.003)
    assert np.all(np.diff(trace[:, 1])[: len(trace) // 3] < 1e-3), "east first"


def test_primitives_are_fixed_and_in_the_box() -> None:
    for op, k in IDS.values():
        a = nav.NavigationEnv(op, k).task_info.primitives
        b = nav.NavigationEnv(op, k).task_info.primitives
        vecs = np.stack([a.execute(i) for i in range(len(a))])
        np.testing.assert_array_equal(vecs, np.stack([b.execute(i) for i in range(len(b))]))
        assert np.all(np.abs(vecs) <= 1.0)
        assert len(np.unique(vecs.round(9), axis=0)) == len(vecs)


# ------------------------------------------------------------------------- env contract
@pytest.mark.parametrize("task_id", sorted(IDS))
def test_rewards_and_info_every_step(task_id: str) -> None:
    env = nav.NavigationEnv(*IDS[task_id])
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=4)
    assert info["path_length"] == 0.0 and not info["is_success"]
    assert info["shortest_path_length"] == pytest.approx(nav.shortest_path_to_flag(obs[:2]))
    previous, rewards = 0.0, []
    for _ in range(nav.MAX_DECISIONS):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        assert 0.0 < r <= 1.0 and not term and not trunc
        assert r == nav.geodesic_reward(info["geodesic_distance"])
        assert info["geodesic_distance"] == nav.geodesic_field().distance(*obs[:2])
        assert (r == 1.0) == (info["reward_flag"] == 1.0) == _in_flag(obs[:2])
        assert info["path_length"] >= previous
        previous = info["path_length"]
        rewards.append(r)
    assert previous > 0.0 and np.ptp(rewards) > 0.01, "dense: the reward varies off the flag"


def test_seeded_starts_and_shortest_paths() -> None:
    env = nav.NavigationEnv("polar")
    a = env.reset(seed=7)
    b = env.reset(seed=7)
    c = env.reset(seed=8)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and a[1]["shortest_path_length"] != c[1]["shortest_path_length"]
    assert np.all(np.abs(a[0][:2] - nav.ARENA.start_centre) <= nav.ARENA.start_half_size)


def test_dm_control_environment_matches_the_lean_env() -> None:
    dm_env = nav.dm_control_environment("waypoints", 2, seed=0)
    ts = dm_env.reset()
    env = nav.NavigationEnv("waypoints", 2)
    env.reset(options={"start": ts.observation["position"]})
    rng = np.random.default_rng(5)
    steps = 0
    while not ts.last():
        a = rng.uniform(-1, 1, 4)
        ts = dm_env.step(a)
        obs, r, *_ = env.step(a)
        np.testing.assert_allclose(ts.observation["position"], obs[:2])
        assert ts.reward == pytest.approx(r, rel=1e-9, abs=1e-12)
        steps += 1
    assert steps == nav.MAX_DECISIONS and ts.discount == 1.0
    # an oracle that arrives early still runs to the cap, earning 1 per decision in the flag
    dm_env = nav.dm_control_environment("polar", seed=1)
    ts = dm_env.reset()
    oracle = nav.PlannerOracle(nav.PolarOperator())
    rewards = []
    while not ts.last():
        ts = dm_env.step(oracle(np.concatenate([ts.observation["position"], ts.observation["velocity"]])))
        rewards.append(ts.reward)
    assert len(rewards) == nav.MAX_DECISIONS and ts.discount == 1.0 and rewards[-100:] == [1.0] * 100


def test_body_poses_and_render() -> None:
    env = nav.NavigationEnv("polar", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    names, xpos, xquat = env.body_poses()
    assert names == ["agent"]
    np.testing.assert_allclose(xpos[0, :2], obs[:2])
    np.testing.assert_allclose(xquat[0], [1, 0, 0, 0])
    obs, *_ = env.step(np.array([1.0, 0.5]))
    np.testing.assert_allclose(env.body_poses()[1][0, :2], obs[:2])
    try:
        frame = env.render()
    except Exception as exc:  # no OpenGL backend on this machine
        pytest.skip(f"rendering unavailable: {exc}")
    assert frame.shape == (320, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
