"""The rerun recorder: a tiny recorded run read back with rerun.chunk.RrdReader."""

from __future__ import annotations

import os
import time
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import gymnasium
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from grl_bench import cli
from grl_bench.envs import ArenaLayout, PrimitiveActions, Rect, TaskInfo, make_env, task_registry
from grl_bench.field import ReinforcementField
from grl_bench.field.kernel import ARDRBFKernel
from grl_bench.field.langevin import LangevinChain
from grl_bench.harness.recording import (
    ARENA_ENTITY_PATHS,
    ENTITY_PATHS,
    TRAJECTORY_POINTS,
    RecordPathError,
    RerunRecorder,
    action_grid,
    action_slice_values,
    arena_layout,
    arena_slice_values,
    check_record_path,
    kinematic_chains,
    pose_reader,
    wall_boxes,
)
from grl_bench.harness.recording_views import WALL_HALF_HEIGHT
from grl_bench.harness.runner import RunConfig, run
from grl_bench.parts.langevin_policy import LangevinPolicy

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module", autouse=True)
def strict_rerun() -> Any:
    """Logging errors raise in these tests (rerun's strict mode), restored afterwards."""
    before = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(before)


TASK = "grl_bench/PointMass-d2-v0"
CFG = RunConfig(task=TASK, agent="continuous_rf_sarsa", seed=3, steps=1200, eval_every=600, eval_episodes=1,
                max_eval_steps=100)
HEATMAP_EVERY, GRID, RENDER_EVERY = 10, 8, 25
RESULT_KEYS = ("curve", "train_returns", "td_error_abs_mean", "env_steps", "decisions", "episodes", "particles",
               "final")


class SpyRecorder(RerunRecorder):
    """Also keeps, independently of the file, what should have been logged."""

    def __init__(self, *args: Any, produced: set[bytes], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.produced = produced
        self.agent: Any = None
        self.expected_heatmaps: dict[int, np.ndarray] = {}
        self.chain_decisions: list[int] = []
        self.taken: dict[int, np.ndarray] = {}

    def on_decision(self, env_steps, decision, env, agent, obs, action, stats):  # noqa: ANN001, ANN201
        super().on_decision(env_steps, decision, env, agent, obs, action, stats)
        self.agent = agent
        self.taken[decision] = np.asarray(action).copy()
        if decision % self.heatmap_every == 0:
            self.expected_heatmaps[decision] = action_slice_values(agent.critic.field, agent.features(obs), 2, GRID)
        if np.asarray(action).tobytes() in self.produced:
            self.chain_decisions.append(decision)


def read_rows(path: Path) -> dict[str, list[dict[str, Any]]]:
    """Temporal rows per entity path (without the leading /), sorted by (env_steps, row id)."""
    rows: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        batch = batch.drop_columns([n for n in batch.schema.names if n in ("log_time", "log_tick")])
        rows[chunk.entity_path.lstrip("/")].extend(batch.to_pylist())
    for r in rows.values():
        r.sort(key=lambda x: (x["env_steps"], x["rerun.controls.RowId"]))
    return rows


def depth_values(row: dict[str, Any], prefix: str = "DepthImage") -> np.ndarray:
    """The float32 image of a DepthImage row."""
    fmt = row[f"{prefix}:format"][0]
    return np.frombuffer(bytes(row[f"{prefix}:buffer"][0]), dtype=np.float32).reshape(fmt["height"], fmt["width"])


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    produced: set[bytes] = set()
    original = LangevinPolicy.sample

    def sample(self, phi_s, rng, greedy=False):  # noqa: ANN001, ANN202
        action, chain = original(self, phi_s, rng, greedy)
        if not greedy:
            produced.add(action.tobytes())
        return action, chain

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(LangevinPolicy, "sample", sample)
        recorder = SpyRecorder(path, TASK, heatmap_every=HEATMAP_EVERY, grid=GRID, render_every=RENDER_EVERY,
                               produced=produced)
        result = run(CFG, recorder=recorder)
    return SimpleNamespace(path=path, result=result, recorder=recorder, rows=read_rows(path))


def test_every_documented_entity_path_exists(recorded: SimpleNamespace) -> None:
    present = set(recorded.rows)
    expected = set(ENTITY_PATHS)
    if not recorded.recorder.counts["frames"]:  # no renderer on this machine: a notice instead
        assert "render" in recorded.recorder._notices
        expected.discard("camera/frame")
    for p in sorted(expected):
        assert p in present or any(q.startswith(p + "/") for q in present), p
    assert "world/bodies/mass0" in present
    assert not present & set(ARENA_ENTITY_PATHS)
    reader = RrdReader(recorded.path)
    (blueprint,) = reader.blueprints()
    origins = set()
    for chunk in reader.stream(store=blueprint):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            origins.update(o[0] for o in batch.column("ViewBlueprint:space_origin").to_pylist() if o)
    assert {"action", "world", "camera", "scalars/train/episode_return", "scalars/eval/normalised_score"} <= origins


def test_row_counts_match_the_run(recorded: SimpleNamespace) -> None:
    res, rows, rec = recorded.result, recorded.rows, recorded.recorder
    decisions, steps, episodes, evals = res.decisions, res.env_steps, res.episodes, len(res.curve)
    started = episodes + (steps % 1000 != 0)  # episodes are 1000 control steps
    assert episodes == 1 and started == 2
    assert len(rows["action/heatmap"]) == decisions // HEATMAP_EVERY + evals == rec.counts["heatmaps"]
    assert len(rows["action/particles"]) == len(rows["action/heatmap"])
    expected = list(range(HEATMAP_EVERY, decisions + 1, HEATMAP_EVERY)) + [c.decisions for c in res.curve]
    assert sorted(r["decision"] for r in rows["action/heatmap"]) == sorted(expected)
    assert [r["decision"] for r in rows["action/chains"]] == recorded.recorder.chain_decisions
    assert 0 < len(rec.chain_decisions) < decisions
    for p in ("action/chains/start", "action/chains/end", "scalars/train/langevin_acceptance"):
        assert len(rows[p]) == len(rows["action/chains"]), p
    for p in ("action/taken", "scalars/train/td_error", "scalars/train/particles"):
        assert [r["decision"] for r in rows[p]] == list(range(1, decisions + 1)), p
    assert [r["env_steps"] for r in rows["world/bodies/mass0"]] == list(range(1, steps + 1))
    assert len(rows["world/target"]) == started
    # per episode: an empty row at its start, a row per decision, its whole path at its end (or at close)
    assert len(rows["world/trajectory"]) == started + decisions + started
    assert len(rows["world/chain"] if "world/chain" in rows else []) == 0  # point masses: no chain
    assert len(rows["scalars/train/episode_return"]) == episodes
    assert len(rows["scalars/eval/mean_score"]) == len(rows["scalars/eval/normalised_score"]) == evals
    kernel = res.curve[-1].kernel  # the field's scale, in the result file and in the recording
    assert len(rows["scalars/field/lengthscale_state"]) == len(rows["scalars/field/prior_mean"]) == evals
    geo = float(np.exp(np.log(kernel["state_lengthscales"]).mean()))
    assert rows["scalars/field/lengthscale_state"][-1]["Scalars:scalars"][0] == pytest.approx(geo)
    assert rows["scalars/field/prior_mean"][-1]["Scalars:scalars"][0] == pytest.approx(kernel["prior_mean"])
    if rec.counts["frames"]:
        assert len(rows["camera/frame"]) == decisions // RENDER_EVERY
    else:
        assert "render" in rec._notices


def test_scalars_hold_the_run_values(recorded: SimpleNamespace) -> None:
    res, rows = recorded.result, recorded.rows
    ret = rows["scalars/train/episode_return"][0]["Scalars:scalars"][0]
    assert ret == pytest.approx(res.train_returns[0])
    norm = [r["Scalars:scalars"][0] for r in rows["scalars/eval/normalised_score"]]
    assert norm == pytest.approx([c.normalised_score for c in res.curve])
    assert rows["scalars/train/particles"][-1]["Scalars:scalars"][0] == res.particles


def test_heatmap_values_round_trip_exactly(recorded: SimpleNamespace) -> None:
    rows, rec = recorded.rows, recorded.recorder
    heat = rows["action/heatmap"]
    assert np.all(depth_values(heat[0]) == 0.0)  # the empty field at the first evaluation: m₀ = 0
    checked = 0
    for r in heat:
        d = r["decision"]
        if d in rec.expected_heatmaps and r["env_steps"] < recorded.result.env_steps:
            np.testing.assert_array_equal(depth_values(r), rec.expected_heatmaps[d])
            checked += 1
    assert checked >= recorded.result.decisions // HEATMAP_EVERY - 1
    # the final evaluation's heatmap, recomputed from the logged state and the final field
    last = heat[-1]
    obs = np.asarray(last["obs"])
    phi = rec.agent.features(obs)
    np.testing.assert_array_equal(np.asarray(last["phi"]), phi)
    img = depth_values(last)
    assert img.dtype == np.float32 and img.shape == (GRID, GRID)
    np.testing.assert_array_equal(img, action_slice_values(rec.agent.critic.field, phi, 2, GRID))
    assert img.std() > 0
    # pixel [i, j] is θ = (centre j, centre i)
    c = action_grid(GRID)
    z = np.concatenate([phi, [c[5], c[2]]])
    assert img[2, 5] == np.float32(rec.agent.critic.field.value(z)[0])


def test_chain_points_lie_in_the_action_box(recorded: SimpleNamespace) -> None:
    rows, rec = recorded.rows, recorded.recorder
    for r in rows["action/chains"]:
        pts = np.concatenate([np.asarray(s) for s in r["LineStrips2D:strips"]])
        assert pts.shape[1] == 2 and np.all(np.abs(pts) <= 1.0)
    for p in ("action/chains/start", "action/chains/end", "action/particles"):
        for r in rows[p]:
            assert np.all(np.abs(np.asarray(r["Points2D:positions"])) <= 1.0), p
    for r in rows["action/chains/end"]:  # the executed action is one of the chain ends
        ends = np.asarray(r["Points2D:positions"])
        assert np.any(np.all(np.isclose(ends, rec.taken[r["decision"]][None, :2], atol=1e-6), axis=1))


def test_rollout_poses_are_converted_to_xyzw(recorded: SimpleNamespace) -> None:
    rows = recorded.rows["world/bodies/mass0"]
    quat = np.array([r["Transform3D:quaternion"][0] for r in rows])
    np.testing.assert_allclose(quat, np.tile([0.0, 0.0, 0.0, 1.0], (len(rows), 1)))  # slide joints: identity
    xyz = np.array([r["Transform3D:translation"][0] for r in rows])
    assert np.all(np.abs(xyz[:, :2]) <= 0.3) and np.ptp(xyz[:, 0]) > 0
    end = [r for r in recorded.rows["world/trajectory"] if r["env_steps"] == 1000][-1]  # the first episode's end
    strip = np.asarray(end["LineStrips3D:strips"][0])
    assert strip.shape == (1000, 3)
    np.testing.assert_allclose(strip, xyz[:1000], rtol=1e-6)


def latest_at(rows: list[dict[str, Any]], t: int) -> dict[str, Any] | None:
    """The row the viewer shows at env_steps t (the last one at or before t), or None."""
    before = [r for r in rows if r["env_steps"] <= t]
    return before[-1] if before else None


def test_trajectory_holds_only_the_current_episode(recorded: SimpleNamespace) -> None:
    """world/trajectory is one entity overwritten during an episode: at any time it shows the
    path of the current episode so far (first control step to the latest decision), never an
    earlier episode's."""
    rows = recorded.rows["world/trajectory"]
    xyz = np.array([r["Transform3D:translation"][0] for r in recorded.rows["world/bodies/mass0"]])  # step t at t − 1
    starts = [1, 1001]  # episodes are 1000 control steps
    for t0 in starts:  # the first row of an episode clears the path
        assert [r for r in rows if r["env_steps"] == t0][0]["LineStrips3D:strips"] == []
    for row in rows:
        t, start = row["env_steps"], max(s for s in starts if s <= row["env_steps"])
        if not row["LineStrips3D:strips"]:
            assert t == start
            continue
        (strip,) = row["LineStrips3D:strips"]  # one body
        pts = np.asarray(strip)
        assert len(pts) <= min(t - start + 1, 1000 if t % 1000 == 0 else TRAJECTORY_POINTS + 1)
        # the episode's own positions, from its first control step to the row's
        own = xyz[start - 1:t]
        np.testing.assert_allclose(pts[0], own[0], rtol=1e-6)
        np.testing.assert_allclose(pts[-1], own[-1], rtol=1e-6)
        d = np.abs(pts[:, None, :] - own[None, :, :]).max(axis=2).min(axis=1)
        assert d.max() < 1e-6, "a point of another episode"
    # what the viewer shows at a time is the latest row: in the second episode, that episode only
    for t in (1001, 1005, 1100, recorded.result.env_steps):
        row = latest_at(rows, t)
        assert row is not None and row["env_steps"] >= 1001
    assert len(latest_at(rows, 1000)["LineStrips3D:strips"][0]) == 1000  # the first episode's whole path
    assert "arena/trajectory" not in recorded.rows  # no arena on the point mass


REACHER = "grl_bench/Reacher-3link-v0"


def test_reacher_chain_runs_from_the_base_through_the_joints_to_the_fingertip(tmp_path: Path) -> None:
    path = tmp_path / "reacher.rrd"
    cfg = RunConfig(task=REACHER, agent="random", seed=1, steps=48, eval_every=48, eval_episodes=1,
                    max_eval_steps=8)
    run(cfg, recorder=RerunRecorder(path, REACHER, heatmap_every=0, grid=4, render_every=0))
    rows = read_rows(path)
    chain = rows["world/chain"]
    assert [r["env_steps"] for r in chain] == list(range(1, 49))  # a row per control step
    links = [np.array([r["Transform3D:translation"][0] for r in rows[f"world/bodies/link{i}"]]) for i in range(3)]
    link_length = 0.21 / 3  # tasks/reacher.py: ARM_LENGTH / n
    moved = 0.0
    for k, r in enumerate(chain):
        (strip,) = r["LineStrips3D:strips"]  # one chain: base joint, the two other joints, the fingertip
        pts = np.asarray(strip)
        assert pts.shape == (4, 3)
        np.testing.assert_allclose(pts[:3], [links[i][k] for i in range(3)], rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), link_length, rtol=1e-4)
        moved = max(moved, float(np.linalg.norm(pts[-1] - np.asarray(chain[0]["LineStrips3D:strips"][0])[-1])))
    assert moved > 1e-3, "the arm moved"
    floor = rows["world/floor"][0]
    np.testing.assert_allclose(floor["Boxes3D:half_sizes"], [[0.3, 0.3, 0.001]], atol=1e-6)
    assert "world/walls" not in rows  # the reacher's scene has no walls


def test_kinematic_chains_follow_the_body_tree() -> None:
    reacher = make_env(REACHER).unwrapped
    chains = kinematic_chains(reacher)
    assert chains is not None and chains.bodies == ((0, 1, 2),)
    assert chains.tips == (reacher.physics.model.name2id("fingertip", "site"),)
    assert kinematic_chains(make_env("grl_bench/PointMass-d4-v0").unwrapped) is None  # two masses, each on the world
    assert kinematic_chains(StubArenaEnv()) is None  # no MuJoCo model


def testpose_reader_gives_body_poses() -> None:
    env = make_env(TASK)
    env.reset(seed=1)
    read = pose_reader(env.unwrapped)
    for _ in range(5):
        env.step(np.array([0.7, -0.4]))
        _, xpos, xquat = env.unwrapped.body_poses()
        pos, quat = read()
        np.testing.assert_array_equal(pos, xpos)
        np.testing.assert_array_equal(quat, xquat)
    env.close()


def test_recording_does_not_change_the_run(recorded: SimpleNamespace) -> None:
    plain = run(CFG)
    for k in RESULT_KEYS:
        assert getattr(recorded.result, k) == getattr(plain, k), k


def test_field_less_agent_records_rollouts_only(tmp_path: Path) -> None:
    path = tmp_path / "random.rrd"
    cfg = RunConfig(task=TASK, agent="random", steps=64, eval_every=64, eval_episodes=1, max_eval_steps=16)
    run(cfg, recorder=RerunRecorder(path, TASK, heatmap_every=2, grid=4, render_every=0))
    rows = read_rows(path)
    assert len(rows["world/bodies/mass0"]) == 64
    assert not any(p.startswith("action/heatmap") or p.startswith("action/chains") for p in rows)


def test_check_record_path(tmp_path: Path) -> None:
    good = tmp_path / "new" / "dir" / "run.rrd"
    assert check_record_path(good) == good and not good.exists() and good.parent.is_dir()
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    bad = [tmp_path / "run.txt", Path("/proc/x.rrd"), blocker / "sub" / "run.rrd", tmp_path]
    for p in bad:
        with pytest.raises(RecordPathError, match="error: ") as exc:
            check_record_path(p)
        assert isinstance(exc.value, ValueError) and isinstance(exc.value, SystemExit)
        assert str(p) in str(exc.value)


@pytest.mark.parametrize("bad", ["/proc/x.rrd", "run.mp4"])
def test_cli_fails_before_the_run(tmp_path: Path, bad: str) -> None:
    out = tmp_path / "out"
    t0 = time.perf_counter()
    with pytest.raises(SystemExit, match="recording"):
        cli.main(["run", "--task", TASK, "--agent", "continuous_rf_sarsa", "--steps", "1000000", "--out", str(out),
                  "--record", bad, "--no-progress"])
    assert time.perf_counter() - t0 < 10.0
    assert not list(out.glob("*.json"))


# ---------------------------------------------------------------------------- navigation (stub)
STUB_ARENA = ArenaLayout(
    bounds=Rect("floor", x_min=-1.0, x_max=1.0, y_min=-1.0, y_max=1.0),
    walls=(),
    obstacles=(Rect("a", x_min=-0.5, x_max=-0.2, y_min=-0.5, y_max=0.5),
               Rect("b", x_min=0.3, x_max=0.6, y_min=0.1, y_max=0.4)),
    flag=(0.8, 0.8), flag_radius=0.1, start_centre=(-0.7, -0.7), start_half_size=0.1, body_radius=0.04,
)


class StubArenaEnv:
    """A navigation-like env whose TaskInfo carries an arena layout."""

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self) -> None:
        self.unwrapped = self
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (4,), np.float64)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float64)
        self.task_info = TaskInfo(obs_scale=np.array([0.5, 0.5, 1.0, 1.0]),
                                  discrete_actions=np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]),
                                  primitives=PrimitiveActions(np.eye(2)), oracle=None, score="spl",
                                  arena=STUB_ARENA)
        self.pos = np.array([0.2, -0.3])

    def body_poses(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        return ["agent"], np.array([[*self.pos, 0.05]]), np.array([[1.0, 0.0, 0.0, 0.0]])

    def render(self) -> None:
        return None


def test_arena_layout_is_the_task_infos() -> None:
    env = StubArenaEnv()
    lay = arena_layout(env)
    assert lay is STUB_ARENA and lay.position_obs_indices == (0, 1)
    assert arena_layout(SimpleNamespace()) is None, "no task_info"
    assert arena_layout(make_env(TASK)) is None, "a task without an arena"
    with pytest.raises(ValueError, match="flag_radius"):
        ArenaLayout(STUB_ARENA.bounds, (), (), (0.0, 0.0), 0.0, (0.0, 0.0), 0.1, 0.04)
    with pytest.raises(ValueError, match="x_min > x_max"):
        Rect("bad", x_min=1.0, x_max=0.0, y_min=0.0, y_max=1.0)


def test_navigation_arena_views(tmp_path: Path) -> None:
    env = StubArenaEnv()
    layout = arena_layout(env)
    assert layout is not None and layout.bounds == Rect("floor", -1.0, 1.0, -1.0, 1.0) and layout.flag_radius == 0.1
    field = ReinforcementField(ARDRBFKernel.from_lengthscales(np.full(6, 0.7), 1.0), state_dim=4, capacity=50)
    rng = np.random.default_rng(0)
    for _ in range(20):
        field.insert(rng.uniform(-1, 1, 6), float(rng.uniform(0, 1)))
    chain = LangevinChain(points=rng.uniform(-1, 1, (4, 3, 2)), values=np.zeros((4, 3)), acceptance=0.5)
    agent = SimpleNamespace(critic=SimpleNamespace(field=field), last_chain=chain, particle_count=field.size,
                            features=lambda o: np.asarray(o, dtype=np.float64) / env.task_info.obs_scale)
    path = tmp_path / "nav.rrd"
    rec = RerunRecorder(path, "grl_bench/Navigation-stub", heatmap_every=1, grid=6, render_every=1)
    rec.on_evaluation(0, env, agent, 0.0, None)
    obs = np.array([0.2, -0.3, 0.6, 1.1])
    rec.on_control_step(1, env)
    rec.on_decision(1, 1, env, agent, obs, chain.points[-1, 0].copy(), {"td_error": 0.5})
    rec.on_control_step(2, env)
    rec.on_decision(2, 2, env, agent, obs, chain.points[-1, 2].copy(), {"td_error": 0.25})
    rec.on_episode_end(2, 1.5)
    rec.close()
    rows = read_rows(path)
    for p in ARENA_ENTITY_PATHS:
        assert p in rows, p
    assert len(rows["action/chains"]) == 2  # both actions are points of the agent's chain
    value = rows["arena/value"]
    assert len(value) == 3 and "scalars/eval/normalised_score" not in rows
    expected = arena_slice_values(field, agent.features, obs, layout, env.task_info.discrete_actions, 6)
    np.testing.assert_array_equal(depth_values(value[-1]), expected)
    boxes = rows["arena/obstacles"][0]
    np.testing.assert_allclose(np.asarray(boxes["Boxes2D:half_sizes"]) * 2, [[0.3, 1.0], [0.3, 0.3]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(rows["arena/flag"][0]["Points2D:positions"]), [[0.8, 0.8]])
    particles = np.asarray(rows["arena/particles"][-1]["Points2D:positions"])
    np.testing.assert_allclose(particles, field.memory.Z[:, :2] * 0.5, rtol=1e-6)
    # no MuJoCo model: the 3-D walls are the layout's rectangles, extruded to 2 × WALL_HALF_HEIGHT
    (walls,) = rows["world/walls"]
    h = WALL_HALF_HEIGHT
    np.testing.assert_allclose(walls["Boxes3D:centers"], [[-0.35, 0.0, h], [0.45, 0.25, h]], atol=1e-6)
    np.testing.assert_allclose(walls["Boxes3D:half_sizes"], [[0.15, 0.5, h], [0.15, 0.15, h]], atol=1e-6)
    assert "world/floor" not in rows and "world/chain" not in rows
    # the arena's path is the 3-D path's (x, y), in the same rows: cleared, then per decision, then the end
    paths = [r["LineStrips2D:strips"] for r in rows["arena/trajectory"]]
    assert paths[0] == [] and [len(p[0]) for p in paths[1:]] == [1, 2, 2]
    np.testing.assert_allclose(paths[-1][0], [[0.2, -0.3], [0.2, -0.3]], atol=1e-6)
    assert "camera/frame" not in rows and "render" in rec._notices


def test_arena_values_factorise_like_the_field() -> None:
    field = ReinforcementField(ARDRBFKernel.from_lengthscales(np.array([0.3, 0.5, 1.0, 2.0, 0.4, 0.6]), 2.0),
                               state_dim=4, capacity=80, prior_mean=0.1)
    rng = np.random.default_rng(1)
    for _ in range(60):
        field.insert(rng.uniform(-1, 1, 6), float(rng.uniform(0, 1)))
    env = StubArenaEnv()
    layout = arena_layout(env)
    assert layout is not None
    features = lambda o: np.asarray(o, dtype=np.float64) / env.task_info.obs_scale  # noqa: E731
    obs = np.array([0.1, 0.2, -0.3, 0.4])
    acts = env.task_info.discrete_actions
    got = arena_slice_values(field, features, obs, layout, acts, 5)
    xs, ys = (np.linspace(-0.8, 0.8, 5),) * 2
    brute = np.zeros((5, 5))
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            phi = features(np.array([x, y, obs[2], obs[3]]))
            brute[i, j] = max(field.value(np.concatenate([phi, a]))[0] for a in acts)
    np.testing.assert_allclose(got, brute.astype(np.float32), rtol=1e-6, atol=1e-7)


NAV = "grl_bench/Navigation-Polar-v0"


@pytest.mark.skipif(NAV not in task_registry(), reason="no navigation task registered")
def test_navigation_run_records_the_arena(tmp_path: Path) -> None:
    path = tmp_path / "nav.rrd"
    cfg = RunConfig(task=NAV, agent="continuous_rf_sarsa", seed=0, steps=160, eval_every=160, eval_episodes=1,
                    max_eval_steps=10)
    captured: dict[str, Any] = {}

    class Keep(RerunRecorder):
        def on_evaluation(self, env_steps, env, agent, mean_score, normalised):  # noqa: ANN001, ANN201
            super().on_evaluation(env_steps, env, agent, mean_score, normalised)
            captured["agent"], captured["env"] = agent, env

    result = run(cfg, recorder=Keep(path, NAV, heatmap_every=40, grid=8, render_every=0))
    rows = read_rows(path)
    for p in ARENA_ENTITY_PATHS + ("action/heatmap", "action/chains", "world/bodies/agent", "world/target"):
        assert p in rows, p
    assert len(rows["arena/value"]) == result.decisions // 40 + len(result.curve)
    assert len(rows["world/bodies/agent"]) == result.env_steps  # one control step per decision here
    layout = arena_layout(captured["env"])
    assert layout is not None and layout.bounds == Rect("floor", -1.0, 1.0, -1.0, 1.0)
    boxes = rows["arena/obstacles"][0]
    assert len(boxes["Boxes2D:half_sizes"]) == len(layout.rectangles()) >= 4
    np.testing.assert_allclose(rows["arena/flag"][0]["Points2D:positions"], [layout.flag])
    np.testing.assert_allclose(np.asarray(rows["world/target"][0]["Points3D:positions"])[0, :2], layout.flag)
    agent = captured["agent"]
    last = rows["arena/value"][-1]
    expected = arena_slice_values(agent.critic.field, agent.features, np.asarray(last["obs"]), layout,
                                  captured["env"].unwrapped.task_info.discrete_actions, 8)
    np.testing.assert_array_equal(depth_values(last), expected)
    assert rows["arena/trajectory"][0]["LineStrips2D:strips"] == []  # the episode's start clears the path
    xy = np.asarray(rows["arena/trajectory"][-1]["LineStrips2D:strips"][0])
    assert xy.shape[1] == 2 and np.all(np.abs(xy) <= 1.0)
    world = np.asarray(rows["world/trajectory"][-1]["LineStrips3D:strips"][0])
    np.testing.assert_allclose(xy, world[:, :2], rtol=1e-6)
    assert len(rows["world/walls"][0]["Boxes3D:centers"]) == len(layout.rectangles())


@pytest.mark.skipif(NAV not in task_registry(), reason="no navigation task registered")
def test_navigation_task_info_carries_the_arena_and_the_recorder_draws_it(tmp_path: Path) -> None:
    env = make_env(NAV)
    arena = env.unwrapped.task_info.arena
    assert isinstance(arena, ArenaLayout) and arena_layout(env) is arena
    assert arena.bounds == Rect("floor", -1.0, 1.0, -1.0, 1.0)
    assert arena.flag == (0.7, 0.7) and arena.flag_radius == 0.08 and arena.position_obs_indices == (0, 1)
    assert len(arena.walls) == 4 and {r.name for r in arena.obstacles} == {"trap_top", "trap_side", "shelf", "baffle"}
    path = tmp_path / "arena.rrd"
    rec = RerunRecorder(path, NAV, heatmap_every=0, render_every=0)
    env.reset(seed=0)
    rec.on_control_step(1, env)
    rec.on_episode_end(1, 0.0)
    rec.close()
    rows = read_rows(path)
    corners = np.asarray(rows["arena/bounds"][0]["LineStrips2D:strips"][0])
    np.testing.assert_allclose(corners, [[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]])
    boxes = rows["arena/obstacles"][0]
    rects = arena.rectangles()
    np.testing.assert_allclose(boxes["Boxes2D:centers"], [r.centre for r in rects], atol=1e-6)
    np.testing.assert_allclose(boxes["Boxes2D:half_sizes"], [r.half_size for r in rects], atol=1e-6)
    flag = rows["arena/flag"][0]
    np.testing.assert_allclose(flag["Points2D:positions"], [[0.7, 0.7]], atol=1e-6)
    np.testing.assert_allclose(flag["Points2D:radii"], [0.08], atol=1e-6)
    # the 3-D view's walls: the model's colliding world boxes, i.e. the arena's walls and obstacles
    # (not the start square, a marker), 0.1 m high, in the model's colours
    (walls,) = rows["world/walls"]
    centres, half = np.asarray(walls["Boxes3D:centers"]), np.asarray(walls["Boxes3D:half_sizes"])
    np.testing.assert_allclose(centres[:, :2], [r.centre for r in rects], atol=1e-6)
    np.testing.assert_allclose(half[:, :2], [r.half_size for r in rects], atol=1e-6)
    np.testing.assert_allclose(centres[:, 2], 0.05, atol=1e-6)
    np.testing.assert_allclose(half[:, 2], 0.05, atol=1e-6)
    model = env.unwrapped.physics.model
    expected = wall_boxes(env.unwrapped)
    assert expected is not None
    np.testing.assert_array_equal(np.asarray(walls["Boxes3D:colors"], dtype=np.uint32),
                                  [int.from_bytes(bytes(c), "big") for c in expected.colors])
    assert model.name2id("start", "geom") not in [model.name2id(r.name, "geom") for r in rects]
    (floor,) = rows["world/floor"]
    np.testing.assert_allclose(floor["Boxes3D:half_sizes"], [[1.2, 1.2, 0.001]], atol=1e-6)
    assert "world/chain" not in rows  # one body on the world: no chain


def test_a_panel_appears_only_for_a_quantity_the_agent_reports(recorded: SimpleNamespace, tmp_path: Path) -> None:
    """The TD-learning agent of the module's run gets every panel; the field policy gradient (no TD
    error) gets no "td error" panel, and ``random`` (no field) none of the field's panels."""
    from grl_bench.harness.recording import SERIES

    assert set(SERIES) | {"field"} == recorded.recorder.series
    seen = {}
    for agent in ("field_policy_gradient", "random"):
        recorder = RerunRecorder(tmp_path / f"{agent}.rrd", TASK, heatmap_every=0, grid=4, render_every=0)
        run(RunConfig(task=TASK, agent=agent, steps=160, eval_every=160, eval_episodes=1, max_eval_steps=16),
            recorder=recorder)
        seen[agent] = recorder.series
    assert "train/td_error" not in seen["field_policy_gradient"] and "field" in seen["field_policy_gradient"]
    assert seen["random"] == {"train/episode_return", "eval/normalised_score", "eval/mean_score"}
