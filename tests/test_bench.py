"""The sweep harness: resume, SIGKILL safety, Ray = local, and the regression gate."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from bench_scripts import load_script

from grl_bench.agent import make_agent
from grl_bench.envs import make_env
from grl_bench.harness.bench import execute, options_tag, plan, result_path
from grl_bench.harness.references import normalise
from grl_bench.harness.regression import check_regression, final_scores, regress, suite_orderings, write_baseline
from grl_bench.harness.runner import RunConfig, load_result

TINY = dict(suite="smoke", families=["point_mass"], agents=["random", "continuous_rf_sarsa"], seeds=[0, 1], steps=400)


def _tiny() -> list:
    """Two agents × two seeds of the smoke suite, without its variants (the zero-gradient one)."""
    return [c for c in plan(**TINY) if not c.agent_options]  # type: ignore[arg-type]


def test_plan_expands_the_grid_and_rejects_bad_names() -> None:
    cfgs = _tiny()
    assert len(cfgs) == 4 and {c.agent for c in cfgs} == {"random", "continuous_rf_sarsa"}
    assert all(c.steps == 400 for c in cfgs)
    with pytest.raises(ValueError, match="valid: smoke, standard, v4, axis, axis_v4, section7, full"):
        plan("huge")
    with pytest.raises(ValueError, match="no sweep spec"):
        plan("smoke", families=["nope"])


def test_every_sweep_spec_names_real_tasks_agents_and_options() -> None:
    from grl_bench.agent import agent_class, agent_names, parse_overrides
    from grl_bench.envs import task_spec
    from grl_bench.harness.bench import SUITES

    entries = {(c.task, c.agent, tuple(sorted(c.agent_options.items()))) for suite in SUITES for c in plan(suite)}
    names = agent_names()
    for task in {t for t, _, _ in entries}:
        task_spec(task)
    for _, agent, options in entries:
        assert agent in names, agent
        parse_overrides(agent_class(agent).Config, [f"{k}={v}" for k, v in options])


def test_every_suite_a_spec_declares_can_be_planned() -> None:
    """A suite named in a spec but not in SUITES would be refused by ``bench --suite``."""
    from grl_bench.harness.bench import SUITES, load_sweep, sweep_families

    for fam in sweep_families():
        for suite in load_sweep(fam)["suites"]:
            assert suite in SUITES, f"{fam}.json declares suite {suite!r}, which bench refuses; valid: {SUITES}"
            assert plan(suite, families=[fam]), (fam, suite)
            spec = load_sweep(fam)["suites"][suite]
            if "low_budget" in spec:  # a point of every run's curve, below its budget
                low, every = int(spec["low_budget"]), int(spec.get("eval_every", spec["steps"]))
                assert 0 < low < int(spec["steps"]) and low % every == 0, (fam, suite, low, every)


@pytest.mark.parametrize("family", ["navigation", "point_mass", "reacher"])
def test_axis_v4_is_the_axis_suite_at_v4s_budget_on_the_tasks_v4_does_not_run(family: str) -> None:
    """The frozen commit of the v4 pages (7c3cf9d) has no axis_v4 suite: it runs the next axis page as
    ``bench --suite axis --tasks <axis_v4's> --steps <v4's budget>``. Those runs must be exactly
    axis_v4's, so that the page's results are runs of a suite the checks know."""
    from grl_bench.harness.bench import load_sweep

    suites = load_sweep(family)["suites"]
    tasks = [t for t in suites["axis"]["tasks"] if t not in suites["v4"]["tasks"]]
    assert suites["axis_v4"]["tasks"] == tasks and suites["axis_v4"].get("low_budget") == suites["v4"].get("low_budget")
    assert plan("axis_v4", families=[family]) == plan("axis", families=[family], tasks=tasks,
                                                      steps=suites["v4"]["steps"])


def test_second_run_of_a_sweep_does_no_work(tmp_path: Path) -> None:
    cfgs = _tiny()
    first = execute(cfgs, tmp_path, workers=1, progress=False)
    assert first == {"done": 4, "skipped": 0, "failed": 0}
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")}
    second = execute(cfgs, tmp_path, workers=1, progress=False)
    assert second == {"done": 0, "skipped": 4, "failed": 0}
    assert stamps == {p: p.stat().st_mtime_ns for p in tmp_path.glob("*.json")}


def test_a_result_made_at_other_agent_defaults_is_run_again(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    """A finished run whose recorded agent config differs from what its agent and options build now
    (a default changed since, e.g. a tuned one) is not reused: it is run again and replaced."""
    from grl_bench.harness.bench import same_defaults

    cfgs = _tiny()
    execute(cfgs, tmp_path, workers=1, progress=False)
    path = next(p for p in sorted(tmp_path.glob("*continuous_rf_sarsa*.json")))
    data = json.loads(path.read_text())
    assert same_defaults(load_result(path)) is None
    data["agent_config"]["critic"]["gamma"] = 0.5
    path.write_text(json.dumps(data))
    assert "critic.gamma" in (same_defaults(load_result(path)) or "")
    capsys.readouterr()
    again = execute(cfgs, tmp_path, workers=1, progress=False)
    assert again == {"done": 1, "skipped": 3, "failed": 0}
    assert "made at other agent defaults (critic.gamma differ" in capsys.readouterr().out
    assert json.loads(path.read_text())["agent_config"]["critic"]["gamma"] != 0.5


def test_the_session_log_times_the_sweep_and_is_not_a_result(tmp_path: Path) -> None:
    from grl_bench.harness.bench import SESSIONS_FILE, sweep_wall_time
    from grl_bench.harness.leaderboard import collect_results

    assert sweep_wall_time(tmp_path) is None
    t0 = time.time()
    execute(_tiny()[:2], tmp_path, workers=1, progress=False)
    elapsed = time.time() - t0
    execute(_tiny(), tmp_path, workers=2, progress=False)
    execute(_tiny(), tmp_path, workers=1, progress=False)  # nothing to do: no record
    records = json.loads((tmp_path / SESSIONS_FILE).read_text())
    assert [(r["workers"], r["runs_written"]) for r in records] == [(1, 2), (2, 2)]
    wall, workers = sweep_wall_time(tmp_path)
    assert 0 < records[0]["end"] - records[0]["start"] <= elapsed and wall >= records[0]["end"] - records[0]["start"]
    assert workers == [1, 2]
    runs, problems = collect_results(tmp_path)
    assert len(runs) == 4 and problems == []
    # sessions side by side count once: the union of their intervals
    log = [{"start": 0.0, "end": 100.0, "workers": 1, "runs_written": 3},
           {"start": 50.0, "end": 120.0, "workers": 1, "runs_written": 1},
           {"start": 60.0, "end": 90.0, "workers": 2, "runs_written": 1},
           {"start": 200.0, "end": 230.0, "workers": 2, "runs_written": 2},
           {"start": 300.0, "end": 900.0, "workers": 4, "runs_written": 0}]
    (tmp_path / SESSIONS_FILE).write_text(json.dumps(log))
    assert sweep_wall_time(tmp_path) == (150.0, [1, 2])


def test_a_run_from_changed_source_is_reported_and_not_written(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """A worker whose code differs from the driver's at the sweep's start writes nothing."""
    import grl_bench.harness.bench as bench_mod
    from grl_bench.harness.provenance import source_digest

    real = source_digest()
    assert len(real) == 16 and real == source_digest()
    cfgs = _tiny()[:2]
    monkeypatch.setattr(bench_mod, "source_digest", lambda: "0" * 16)  # the driver saw other code
    counts = execute(cfgs, tmp_path, workers=1, progress=False)
    assert counts == {"done": 0, "skipped": 0, "failed": 2}
    assert not list(tmp_path.glob("*.json"))
    monkeypatch.setattr(bench_mod, "source_digest", lambda: real)
    assert execute(cfgs, tmp_path, workers=1, progress=False)["done"] == 2
    assert all(load_result(result_path(tmp_path, c)).provenance.source_digest == real for c in cfgs)


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def test_sigkilled_sweep_resumes_with_exactly_one_valid_result_per_run(tmp_path: Path) -> None:
    args = [sys.executable, "-m", "grl_bench.cli", "bench", "--suite", "smoke", "--families", "point_mass",
            "--agents", "continuous_rf_sarsa", "--seeds", "0", "1", "2", "3", "--steps", "3000", "--workers", "1",
            "--out", str(tmp_path), "--no-progress"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not list(tmp_path.glob("*__s*.json")) and time.time() < deadline:
        time.sleep(0.2)
    assert list(tmp_path.glob("*__s*.json")), "the sweep produced a first result"
    workers = [c for c in _children(proc.pid) if b"grl_bench" in Path(f"/proc/{c}/cmdline").read_bytes()
               or b"multiprocessing" in Path(f"/proc/{c}/cmdline").read_bytes()]
    assert workers, "a worker process exists"
    for w in workers:
        os.kill(w, signal.SIGKILL)
    proc.wait(timeout=60)
    done_before = len(list(tmp_path.glob("*__s*.json")))
    assert done_before < 4, "the kill interrupted the sweep"
    cfgs = [c for c in plan("smoke", families=["point_mass"], agents=["continuous_rf_sarsa"], seeds=[0, 1, 2, 3],
                            steps=3000) if not c.agent_options]  # the variant runs after these (workers=1)
    counts = execute(cfgs, tmp_path, workers=1, progress=False)
    assert counts["skipped"] == done_before and counts["done"] == 4 - done_before
    files = sorted(tmp_path.glob("*__s*.json"))
    assert len(files) == 4
    for cfg in cfgs:
        assert load_result(result_path(tmp_path, cfg)).config.seed == cfg.seed
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")], "nothing half-written"


def test_ray_executor_equals_local_executor(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    cfgs = [c for c in plan(suite="smoke", families=["point_mass"], agents=["random", "continuous_rf_sarsa"],
                            seeds=[0], steps=300) if not c.agent_options]
    execute(cfgs, tmp_path / "local", workers=1, progress=False)
    counts = execute(cfgs, tmp_path / "ray", workers=2, executor="ray", progress=False)
    assert counts["done"] == 2
    for cfg in cfgs:
        a = load_result(result_path(tmp_path / "local", cfg))
        b = load_result(result_path(tmp_path / "ray", cfg))
        assert a.curve == b.curve and a.particles == b.particles


def test_regression_gate_passes_unchanged_and_fails_when_raised(tmp_path: Path) -> None:
    cfgs = _tiny()
    base = tmp_path / "regression.json"
    assert regress("smoke", base, tmp_path / "a", 1, True, "test --update", configs=cfgs) == 0
    assert json.loads(base.read_text())["entries"]
    assert regress("smoke", base, tmp_path / "b", 1, False, "test", configs=cfgs) == 0, "unchanged tree passes"
    data = json.loads(base.read_text())
    for e in data["entries"].values():
        e["mean"] += 10.0  # above anything the code can reach
    base.write_text(json.dumps(data))
    assert regress("smoke", base, tmp_path / "b", 1, False, "test", configs=cfgs) == 1


def test_an_ordering_fails_the_gate_when_reversed(tmp_path: Path) -> None:
    """A Langevin agent must not score below its own zero-gradient variant (issue 22): the gate
    fails when the order of the two flips, whatever the tolerance of each entry."""
    base = tmp_path / "b.json"
    scores = {"t|a": [0.6, 0.6], "t|a[gradient_scale=0]": [0.5, 0.5]}
    write_baseline(base, "smoke", scores, "cmd", [["t|a", "t|a[gradient_scale=0]"]])
    assert check_regression(base, scores)[0]
    ok, lines = check_regression(base, {"t|a": [0.58], "t|a[gradient_scale=0]": [0.59]})
    assert not ok and "REVERSED" in lines[-1]
    assert not check_regression(base, {"t|a": [0.6]})[0]  # the variant is missing


def test_the_smoke_suites_orderings_name_entries_of_the_suite() -> None:
    keys = {f"{c.task}|{c.agent}" + (f"[{options_tag(c.agent_options)}]" if c.agent_options else "")
            for c in plan("smoke")}
    for better, than in suite_orderings("smoke"):
        assert better in keys and than in keys


def test_check_regression_tolerance_from_seed_spread(tmp_path: Path) -> None:
    base = tmp_path / "b.json"
    write_baseline(base, "smoke", {"t|a": [0.5, 0.7]}, "cmd")  # mean 0.6, std 0.1 → tol 0.2
    assert check_regression(base, {"t|a": [0.41]})[0]
    ok, lines = check_regression(base, {"t|a": [0.39]})
    assert not ok and "FELL" in lines[-1]
    assert not check_regression(base, {})[0], "a missing entry fails"


def test_final_scores_reads_normalised_values(tmp_path: Path) -> None:
    cfgs = _tiny()[:1]
    execute(cfgs, tmp_path, workers=1, progress=False)
    scores = final_scores(tmp_path, cfgs)
    assert list(scores) == [f"{cfgs[0].task}|{cfgs[0].agent}"]


FAMILY_SCRIPT_TASKS = {"point_mass": "grl_bench/PointMass-d2-v0", "reacher": "grl_bench/Reacher-2link-v0",
                       "navigation": "grl_bench/Navigation-Polar-v0"}


@pytest.mark.parametrize("family", sorted(FAMILY_SCRIPT_TASKS))
def test_benchmark_script_runs_its_own_family_only(family: str, tmp_path: Path) -> None:
    """benchmarks/<family>.py runs a task of its family and rejects another family's task by name."""
    script = Path(__file__).parents[1] / "benchmarks" / f"{family}.py"
    common = ["--suite", "standard", "--agents", "random", "--seeds", "0", "--steps", "200", "--workers", "1",
              "--no-progress"]
    own = FAMILY_SCRIPT_TASKS[family]
    done = subprocess.run([sys.executable, str(script), "--tasks", own, "--out", str(tmp_path / "a"), *common],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    (result,) = (tmp_path / "a").glob("*__s0.json")
    assert json.loads(result.read_text())["task"]["id"] == own
    other = next(t for f, t in FAMILY_SCRIPT_TASKS.items() if f != family)
    bad = subprocess.run([sys.executable, str(script), "--tasks", other, "--out", str(tmp_path / "b"), *common],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and other in bad.stderr
    assert not (tmp_path / "b").exists() or not list((tmp_path / "b").glob("*.json"))


def test_bench_family_adds_defaults_only_where_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    import grl_bench.cli as cli

    seen: list[list[str]] = []
    monkeypatch.setattr(cli, "main", lambda argv: seen.append(argv) or 0)
    cli.bench_family("reacher", [])
    cli.bench_family("reacher", ["--suite=full", "--out", "o"])
    assert seen[0] == ["bench", "--families", "reacher", "--suite", "standard", "--out", "results/bench"]
    assert seen[1] == ["bench", "--families", "reacher", "--suite=full", "--out", "o"]


def test_a_variant_is_its_own_entry_with_its_own_result_directory(tmp_path: Path) -> None:
    """An agent listed plainly and as a variant gives two configs per seed, two result paths,
    two regression keys; a filter by agent name keeps both; a malformed entry is rejected."""
    from grl_bench.harness.bench import _agent_entries, options_tag, result_path
    from grl_bench.harness.results import options_digest

    variant = {"agent": "staged_hybrid", "options": {"lengthscale_rule": "sqrt_dim"}}
    spec = {"agents": ["random", "staged_hybrid", variant], "agent_options": {"random": {}}}
    entries = _agent_entries(spec, None)
    assert entries == [("random", {}), ("staged_hybrid", {}), ("staged_hybrid", {"lengthscale_rule": "sqrt_dim"})]
    assert _agent_entries(spec, ["staged_hybrid", "sac"]) == [*entries[1:], ("sac", {})]
    plain = RunConfig(task="grl_bench/PointMass-d2-v0", agent="staged_hybrid", seed=0)
    tuned = dataclasses.replace(plain, agent_options={"lengthscale_rule": "sqrt_dim", "tau": 0.3})
    assert options_tag(tuned.agent_options) == "lengthscale_rule=sqrt_dim+tau=0.3"
    assert result_path(tmp_path, plain) == tmp_path / f"{plain.run_name}.json"
    assert result_path(tmp_path, tuned) == tmp_path / "lengthscale_rule=sqrt_dim+tau=0.3" / f"{tuned.file_stem}.json"
    assert tuned.file_stem == f"{plain.run_name}__o{options_digest(tuned.agent_options)}" != plain.file_stem
    with pytest.raises(ValueError, match="neither an agent name"):
        _agent_entries({"agents": [{"name": "staged_hybrid"}]}, None)


def test_a_variant_runs_resumes_and_scores_under_its_own_key(tmp_path: Path) -> None:
    from grl_bench.harness.regression import final_scores

    base = RunConfig(task="grl_bench/PointMass-d2-v0", agent="continuous_rf_sarsa", seed=0, steps=200,
                     eval_every=200, eval_episodes=1, max_eval_steps=20)
    cfgs = [base, dataclasses.replace(base, agent_options={"lengthscale_rule": "sqrt_dim"})]
    assert execute(cfgs, tmp_path, workers=1, progress=False)["done"] == 2
    assert execute(cfgs, tmp_path, workers=1, progress=False) == {"done": 0, "skipped": 2, "failed": 0}
    assert set(final_scores(tmp_path, cfgs)) == {
        "grl_bench/PointMass-d2-v0|continuous_rf_sarsa",
        "grl_bench/PointMass-d2-v0|continuous_rf_sarsa[lengthscale_rule=sqrt_dim]"}
    assert load_result(result_path(tmp_path, cfgs[1])).agent_config["critic"]["lengthscale_rule"] == "sqrt_dim"


def test_diagnose_actions_reports_saturation(capsys: pytest.CaptureFixture[str]) -> None:
    """benchmarks/diagnose_actions.py: a row per eighth of the run; uniform random actions have
    about 5 % of their coordinates within 5 % of the box edge."""
    mod = load_script("diagnose_actions")
    mod.main(["--task", "grl_bench/PointMass-d2-v0", "--agent", "random", "--steps", "800", "--eval-every", "800",
              "--every", "1"])
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("| ") and not ln.startswith("| from")]
    assert out.startswith("greedy evaluations") and len(rows) == 8
    saturated = [float(r.split("|")[3]) for r in rows]
    assert 0.01 < float(np.mean(saturated)) < 0.12, saturated  # uniform actions: 5 % of each coordinate
    assert all(0.0 <= float(r.split("|")[4]) <= 1.0 for r in rows)  # joints at a limit: a fraction


def test_successor_reward_fit_is_exact_on_a_reward_in_the_features_span() -> None:
    """benchmarks/successor_reward_fit.py's reward_fit: R² = 1 when the rewards are a combination of
    the features (ridge λ tiny), below 1 for rewards the features cannot carry; a table row per evaluation."""
    from grl_bench.agents.successor_field import SuccessorFeatureCritic, SuccessorFieldConfig

    mod = load_script("successor_reward_fit")
    rng = np.random.default_rng(0)
    cfg = SuccessorFieldConfig.build(n_features=6, feature_scale="fixed", feature_lengthscale=0.5, reward_ridge=1e-9,
                                     replay_per_step=0, ard_every=0, reward_refit_every=1)
    critic = SuccessorFeatureCritic(2, 1, cfg, rng)
    S = rng.uniform(-2, 2, (200, 2))
    for s in S[:6]:
        critic.features.grow(s)
    w_true = rng.normal(size=critic.features.dim)
    for s in S:
        critic.observe_reward(s, float(critic.features(s)[0] @ w_true))
    critic.refit_reward()
    fit = mod.reward_fit(critic)
    assert fit["r2"] > 0.999 and fit["centres"] == critic.features.count and 0.0 < fit["best_activation"] <= 1.0
    critic.rewards[: critic.reward_size] = rng.normal(size=critic.reward_size)  # noise: nothing to fit
    critic.refit_reward()
    assert mod.reward_fit(critic)["r2"] < 0.2


def test_successor_reward_fit_prints_a_row_per_evaluation(capsys: pytest.CaptureFixture[str]) -> None:
    mod = load_script("successor_reward_fit")
    mod.main(["--task", "grl_bench/PointMass-d2-v0", "--steps", "400", "--eval-every", "200",
              "-o", "feature_scale=fixed", "-o", "reward_feature=true"])
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| ") and not ln.startswith("| env")]
    assert [int(r.split("|")[1]) for r in rows] == [0, 200, 400]
    last = [c.strip() for c in rows[-1].split("|")]
    assert int(last[5]) > 0 and 0.0 < float(last[4]) <= 1.0  # centres grew; a state's best activation
    assert float(last[3]) > 0.99  # the reward itself is a feature: the fit is exact


def test_joints_at_limit_counts_the_joints_held_at_their_range_ends() -> None:
    """benchmarks/diagnose_actions.py's joints_at_limit on the point mass: 0 at the centre, the
    pinned fraction when some joints sit at their stops, None when no joint has a range (navigation)."""
    mod = load_script("diagnose_actions")
    env = make_env("grl_bench/PointMass-d4-v0")
    env.reset(seed=0)
    physics = env.unwrapped.physics
    physics.data.qpos[:] = 0.0
    assert mod.joints_at_limit(env) == 0.0
    physics.data.qpos[:] = [0.29, -0.285, 0.2, 0.0]  # range ±0.29: two of four within 5 % of an end
    assert mod.joints_at_limit(env) == 0.5
    assert mod.joints_at_limit(make_env("grl_bench/Navigation-Polar-v0")) is None  # its slides are unlimited


def test_rounded_oracle_sends_the_primitive_nearest_to_the_oracles_action(monkeypatch: pytest.MonkeyPatch) -> None:
    """benchmarks/primitive_ceiling.py: every action is a row of the task's primitive set, the one
    nearest (Euclidean, not max-norm) to the oracle's action; the reference scores above random on
    PointMass-d2 and is normalised over the starts it played."""
    mod = load_script("primitive_ceiling")
    env = make_env("grl_bench/PointMass-d4-v0")
    rounded, oracle = mod.RoundedOracle(env), make_agent("oracle", env)
    vectors = mod.primitive_vectors_of(env)
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        a = rounded.act(obs, greedy=True)
        dist = ((vectors - oracle.act(obs, greedy=True)) ** 2).sum(1)
        assert any(np.array_equal(a, v) for v in vectors)
        assert dist[np.all(vectors == a, axis=1)][0] == dist.min()
        obs, *_ = env.step(a)
    # the oracle at 0 and two primitives: Euclidean nearest (0.8, 0), max-norm nearest (0.6, 0.6)
    monkeypatch.setattr(type(oracle), "act", lambda self, obs, greedy=False: np.zeros(2))
    env2 = make_env("grl_bench/PointMass-d2-v0")
    small = mod.RoundedOracle(env2)
    small.vectors = np.array([[0.6, 0.6], [0.8, 0.0]])
    assert np.array_equal(small.act(env2.reset(seed=0)[0]), [0.8, 0.0])
    monkeypatch.undo()
    r = mod.ceiling("grl_bench/PointMass-d2-v0", episodes=2)
    assert r["reference_random"] < r["rounded_oracle"] and r["primitives"] == 16 and r["episodes"] == 2
    assert r["rounded_oracle_normalised"] == normalise("grl_bench/PointMass-d2-v0", r["rounded_oracle"], 2)


def test_ablate_runs_each_variant_into_its_own_directory_resumes_and_rejects_bad_variants(tmp_path: Path) -> None:
    """benchmarks/ablate.py: one result per (variant, seed), the variant's overrides in its agent
    config, nothing re-run on a second call, and a malformed variant named in the error."""
    script = Path(__file__).parents[1] / "benchmarks" / "ablate.py"
    common = ["--tasks", "grl_bench/PointMass-d2-v0", "--agents", "continuous_rf_sarsa", "--seeds", "0",
              "--steps", "200", "--eval-every", "200", "--out", str(tmp_path), "--workers", "2",
              "--variant", "plain:", "--variant", "elite:elite_starts=2,ucb_bonus=1.5"]
    first = subprocess.run([sys.executable, str(script), *common], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert first.stdout.startswith("2 runs to do")
    plain = json.loads(next((tmp_path / "plain").glob("*.json")).read_text())
    elite = json.loads(next((tmp_path / "elite").glob("*.json")).read_text())
    plain_lv, elite_lv = plain["agent_config"]["langevin"], elite["agent_config"]["langevin"]
    assert (plain_lv["elite_starts"], plain_lv["ucb_bonus"]) == (0, 0.0)
    assert (elite_lv["elite_starts"], elite_lv["ucb_bonus"]) == (2, 1.5)
    assert "| PointMass-d2-v0 | continuous_rf_sarsa |" in first.stdout
    table = [ln for ln in first.stdout.splitlines() if ln.startswith("|")]
    assert len({ln.count("|") for ln in table}) == 1, table  # header, rule and rows have equal columns
    again = subprocess.run([sys.executable, str(script), *common], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and again.stdout.startswith("0 runs to do")
    bad = subprocess.run([sys.executable, str(script), *common[:-4], "--variant", "no colon"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "'no colon'" in bad.stderr


def test_memory_horizon_script_reports_a_short_horizon_for_a_small_full_memory(tmp_path: Path) -> None:
    """benchmarks/memory_horizon.py: a 5-particle memory that keeps inserting is full, and its
    oldest particle is younger than the run; an agent without a particle critic gets dashes."""
    script = Path(__file__).parents[1] / "benchmarks" / "memory_horizon.py"
    common = ["--tasks", "grl_bench/PointMass-d2-v0", "--steps", "400", "--workers", "1"]
    variant = "small:capacity=5,tau=1.0,tau_rule=fixed,eviction=lru"
    done = subprocess.run([sys.executable, str(script), *common, "--agents", "continuous_rf_sarsa",
                           "--variant", variant, "--out", str(tmp_path / "h.md")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    page = (tmp_path / "h.md").read_text()
    assert f"--variant {variant}" in page and "at commit " in page
    row = next(ln for ln in done.stdout.splitlines() if ln.startswith("| PointMass-d2-v0"))
    assert row in page
    cells = [c.strip() for c in row.strip("|").split("|")]
    decisions, particles, horizon = int(cells[4]), int(cells[5]), int(cells[6])
    assert decisions == 50 and particles == 5
    assert 1 <= horizon < decisions, row
    assert float(cells[7]) >= 1.0  # τ = 1: every update (replayed ones too) inserts
    plain = subprocess.run([sys.executable, str(script), *common, "--agents", "random"], capture_output=True,
                           text=True, timeout=300)
    assert plain.returncode == 0 and "| random | defaults | 0 | 50 | — | — | — |" in plain.stdout


def test_langevin_drift_reports_drift_and_noise_and_refuses_an_agent_without_chains() -> None:
    """benchmarks/langevin_drift.py: one row per evaluation after the start, the noise column is
    √(2ελ d_a) of the agent's defaults (d_a = 2); an agent without a Langevin step on a particle
    critic is refused."""
    from grl_bench.agents.continuous_rf_sarsa import ContinuousRFSarsa

    lang = ContinuousRFSarsa.Config.build().langevin
    script = Path(__file__).parents[1] / "benchmarks" / "langevin_drift.py"
    common = ["--task", "grl_bench/PointMass-d2-v0", "--steps", "800", "--eval-every", "400"]
    done = subprocess.run([sys.executable, str(script), *common, "--agent", "continuous_rf_sarsa"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = [ln.split("|")[1:-1] for ln in done.stdout.splitlines() if ln.startswith("| 400") or ln.startswith("| 800")]
    assert len(rows) == 2
    noise = np.sqrt(2 * lang.step_size * lang.temperature * 2)
    assert all(float(r[5]) == pytest.approx(noise, abs=1e-4) for r in rows), (rows, noise)
    assert all(float(r[3]) > 0 for r in rows)  # the field has a gradient once it has particles
    bad = subprocess.run([sys.executable, str(script), *common, "--agent", "random"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode != 0 and "'random'" in bad.stderr


def test_embedding_geometry_correlation_is_one_for_the_true_directions_and_near_zero_for_random() -> None:
    mod = load_script("embedding_geometry")
    rng = np.random.default_rng(0)
    vectors = rng.standard_normal((40, 3))
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)  # equal norms: ⟨a_i, a_j⟩ is monotone in −‖a_i − a_j‖
    assert mod.geometry_correlation(vectors, vectors) == pytest.approx(1.0)
    random = rng.standard_normal((40, 3))
    random /= np.linalg.norm(random, axis=1, keepdims=True)
    assert abs(mod.geometry_correlation(random, vectors)) < 0.15


# ---------------------------------------------------------------------- the gate re-runs what it judges (issue 40)
def _stamp(path: Path, commit: str, **final: float) -> None:
    """Rewrite a result file as if it had been made at ``commit`` (and with ``final`` scores)."""
    data = json.loads(path.read_text())
    data["git_commit"] = commit
    data["final"].update(final)
    path.write_text(json.dumps(data))


def test_the_gate_reruns_a_result_from_another_commit_instead_of_reading_it(tmp_path: Path,
                                                                            capsys: pytest.CaptureFixture[str]) -> None:
    from grl_bench.harness.provenance import git_commit

    cfgs = [c for c in _tiny() if c.agent == "random"]
    base, out = tmp_path / "regression.json", tmp_path / "regress"
    assert regress("smoke", base, out, 1, True, "test --update", configs=cfgs) == 0
    stale = result_path(out, cfgs[0])
    _stamp(stale, "0" * 40, normalised_score=-5.0)  # another commit, with a score that fails the gate
    capsys.readouterr()
    assert regress("smoke", base, out, 1, False, "test", configs=cfgs) == 0, "the stale score was not read"
    printed = capsys.readouterr().out
    assert "PASSED" in printed
    assert (f"1 finished result(s) in {out} not reused, run again: made at commit {'0' * 12}" in printed
            or "not reused, run again: the tree being judged has uncommitted changes" in printed)  # a dirty checkout
    rerun = load_result(stale)
    assert rerun.provenance.git_commit == git_commit() and rerun.final.normalised_score > -1.0


def test_the_gate_reuses_only_results_of_the_clean_commit_it_judges(tmp_path: Path) -> None:
    from grl_bench.harness.bench import split_done
    from grl_bench.harness.provenance import source_digest
    from grl_bench.harness.regression import gate_reuse

    cfgs = [c for c in _tiny() if c.agent == "random"]
    execute(cfgs, tmp_path, workers=1, progress=False)
    here, digest = "c" * 40, source_digest()
    for c in cfgs:
        _stamp(result_path(tmp_path, c), here)
    assert split_done(cfgs, tmp_path, gate_reuse(here, digest)) == ([], {}), "same clean commit and code: reused"
    assert split_done(cfgs, tmp_path) == ([], {}), "bench's resume rule is unchanged"
    _stamp(result_path(tmp_path, cfgs[1]), "d" * 40)
    todo, why = split_done(cfgs, tmp_path, gate_reuse(here, digest))
    assert todo == [cfgs[1]] and why == {f"made at commit {'d' * 12}, not {'c' * 12}": 1}
    todo, why = split_done(cfgs, tmp_path, gate_reuse(here + "+dirty", digest))
    assert todo == cfgs and why == {"the tree being judged has uncommitted changes": 2}, "a dirty tree never reuses"
    todo, why = split_done(cfgs[:1], tmp_path, gate_reuse(here, "f" * 16))
    assert todo == cfgs[:1] and "other code" in next(iter(why))
