"""The typed run result (grl_bench.harness.results) and the one place provenance is built
(grl_bench.harness.provenance)."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import pytest

from grl_bench.harness import leaderboard, provenance, results
from grl_bench.harness.results import RESULT_SCHEMA, RunConfig, RunResult, load_result

ROOT = Path(__file__).parents[1]
COMMITTED = sorted(p for d in ("results", "archive", "ablations") for p in (ROOT / "leaderboards" / d).rglob("*.json")
                   if p.name != "sweep_sessions.json")
"""Every committed result file: the leaderboards' (results/), the earlier suites' (archive/), the ablations'."""
ARCHIVED = sorted((ROOT / "leaderboards" / "archive" / "standard-v1-30k").glob("*.json"))
"""The first standard suite's files, written before runs recorded a source digest."""
TASK = "grl_bench/PointMass-d2-v0"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    from grl_bench.harness.runner import run

    out = tmp_path_factory.mktemp("run")
    return run(RunConfig(task=TASK, agent="continuous_rf_sarsa", seed=1, steps=96, eval_every=48, eval_episodes=1,
                         max_eval_steps=40), out_dir=out)


def _file_bytes(data: dict) -> str:
    return json.dumps(data, indent=1, sort_keys=True) + "\n"  # grl_bench.io.atomic_write_json's format


# ------------------------------------------------------------------ old files
def test_every_committed_result_file_loads_and_writes_back_byte_identically() -> None:
    assert len(COMMITTED) >= 200, "the committed results"
    for path in COMMITTED:
        result = load_result(path)
        assert result.path == str(path)
        assert _file_bytes(result.to_json()) == path.read_text(), path


def test_v1_file_without_source_digest_loads_with_none(fresh: RunResult) -> None:
    """Files written before runs recorded a digest (all committed ones) are still v1 results."""
    data = fresh.to_json()
    assert data["schema"] == RESULT_SCHEMA == "grl-bench/run/v1" and "source_digest" in data
    del data["source_digest"]
    old = RunResult.from_json(data)
    assert old.provenance.source_digest is None and "source_digest" not in old.to_json()
    assert len(ARCHIVED) == 225 and all(load_result(p).provenance.source_digest is None for p in ARCHIVED[:5])


def test_other_schemas_fail_with_a_message_naming_the_schema(tmp_path: Path, fresh: RunResult) -> None:
    newer = {**fresh.to_json(), "schema": "grl-bench/run/v2"}
    (tmp_path / "v2.json").write_text(json.dumps(newer))
    with pytest.raises(ValueError, match=r"v2\.json: result schema 'grl-bench/run/v2' .*reads 'grl-bench/run/v1'"):
        load_result(tmp_path / "v2.json")
    for foreign in ({"hello": 1}, {"schema": "grl-bench/references/v1", "tasks": {}}, [1, 2]):
        with pytest.raises(ValueError, match="not a grl-bench result"):
            RunResult.from_json(foreign)


# ------------------------------------------------------------------ new files
def test_the_runner_returns_the_record_it_wrote(fresh: RunResult) -> None:
    assert fresh.path is not None and Path(fresh.path).name == f"{fresh.run_name}.json"
    back = load_result(fresh.path)
    assert back == fresh, "the file holds exactly the returned record"
    assert json.loads(Path(fresh.path).read_text()) == fresh.to_json()
    assert fresh.config.action_repeat == 8, "the config as run: the task's default repeat resolved"
    assert fresh.seed == fresh.config.seed == 1 and fresh.run_name == fresh.config.run_name
    assert fresh.provenance.source_digest == provenance.source_digest()
    assert [e.env_steps for e in fresh.curve] == [0, 48, 96]
    assert fresh.final.mean_score == fresh.curve[-1].mean_score
    # the v1 layout: the same top-level keys the runner has always written
    assert set(fresh.to_json()) == {
        "schema", "run_name", "config", "agent_config", "task", "seed", "versions", "git_commit", "source_digest",
        "machine", "date", "curve", "train_returns", "td_error_abs_mean", "env_steps", "decisions", "episodes",
        "particles", "final", "timings"}
    assert set(json.loads(ARCHIVED[0].read_text())) == set(fresh.to_json()) - {"source_digest"}


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.pop("task"), "result lacks 'task'"),
    (lambda d: d["task"].pop("family"), "result lacks 'task.family'"),
    (lambda d: d["task"].update(action_dim=0), "task.action_dim must be an int >= 1, got 0"),
    (lambda d: d["config"].update(steps="many"), "config.steps must be an int >= 1, got 'many'"),
    (lambda d: d["config"].update(agent_options=[]), "config.agent_options must be an object"),
    (lambda d: d["curve"][1].update(mean_score=float("nan")), r"curve\[1\].mean_score is not finite"),
    (lambda d: d["curve"].__setitem__(0, 3), r"curve\[0\] is not an object"),
    (lambda d: d["final"].pop("mean_return"), "result lacks 'final.mean_return'"),
    (lambda d: d["timings"].update(total_s=None), "timings.total_s must be a number"),
    (lambda d: d.update(seed=7), "seed 7 does not match the config"),
    (lambda d: d["machine"].pop("python"), "result lacks 'machine.python'"),
])
def test_a_bad_field_is_named(fresh: RunResult, edit, message: str) -> None:  # noqa: ANN001
    data = copy.deepcopy(fresh.to_json())
    edit(data)
    with pytest.raises(ValueError, match=message):
        RunResult.from_json(data)


def test_records_are_frozen_and_unknown_keys_are_ignored(fresh: RunResult) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        fresh.env_steps = 0  # type: ignore[misc]
    assert RunResult.from_json({**fresh.to_json(), "path": "/somewhere", "extra": 1}) == fresh


# ------------------------------------------------------------------ readers
def test_leaderboard_reads_each_file_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh: RunResult) -> None:
    from grl_bench import cli

    res_dir = tmp_path / "results"
    for seed in range(3):
        cfg = dataclasses.replace(fresh.config, seed=seed)
        dataclasses.replace(fresh, config=cfg).write(res_dir / f"{cfg.run_name}.json")
    calls: list[str] = []
    real = RunResult.from_json.__func__  # type: ignore[attr-defined]

    def counting(cls, data, path=None):  # noqa: ANN001, ANN202
        calls.append(str(path))
        return real(cls, data, path)

    monkeypatch.setattr(RunResult, "from_json", classmethod(counting))
    leaderboard.render_leaderboards(res_dir, tmp_path / "a", {"commit": "c"}, published_scores=None, reps=50)
    assert sorted(calls) == sorted(str(p) for p in res_dir.glob("*.json")), "one parse per file"
    calls.clear()
    assert cli.main(["leaderboard", str(res_dir), "--out", str(tmp_path / "b"), "--published", "none.json",
                     "--allow-dirty"]) == 0  # tests run in dirty trees too
    assert len(calls) == 3, "the CLI's leaderboard also parses each file once"
    assert (tmp_path / "a" / "point_mass.md").read_text().count(TASK) > 1


def test_bench_and_leaderboard_read_the_record(tmp_path: Path, fresh: RunResult) -> None:
    from grl_bench.harness.bench import is_done, result_path
    from grl_bench.harness.regression import final_scores

    cfg = dataclasses.replace(fresh.config, action_repeat=None)
    fresh.write(result_path(tmp_path, cfg))
    assert not cfg.differences(load_result(result_path(tmp_path, cfg)).config) and is_done(tmp_path, cfg)
    assert cfg.differences(dataclasses.replace(cfg, steps=97)) == {
        "steps": (cfg.steps, 97)}
    assert not is_done(tmp_path, dataclasses.replace(cfg, steps=97))
    value = fresh.final.normalised_score if fresh.final.normalised_score is not None else fresh.final.mean_score
    assert final_scores(tmp_path, [cfg]) == {f"{TASK}|continuous_rf_sarsa": [value]}
    run = leaderboard.parse_run(fresh)
    assert (run.task, run.agent, run.seed, run.score, run.commit) == (
        TASK, "continuous_rf_sarsa", 1, fresh.final.mean_score, fresh.provenance.git_commit)
    assert run.machine == fresh.provenance.machine.label


# ------------------------------------------------------------------ provenance
def test_a_run_records_the_cpu_model_and_numpys_simd_and_old_files_still_load(tmp_path: Path) -> None:
    machine = provenance.Machine.current()
    assert machine.cpu and machine.cpu in machine.label
    simd = provenance.numpy_simd()
    assert simd.startswith("baseline ") and "; dispatch " in simd and f"numpy {simd}" in machine.label
    from numpy._core import _multiarray_umath as umath

    dispatched = simd.split("; dispatch ")[1].split()
    assert all(umath.__cpu_features__[t] for t in dispatched if t != "-"), "only targets this CPU supports"
    data = provenance.Provenance.capture().machine.to_json()
    assert data["cpu"] == machine.cpu and data["simd"] == simd
    old = provenance.Machine(platform="Linux-test", processor="x86_64", python="3.11.7")
    assert old.label == "Linux-test x86_64", "a result written before the CPU was recorded keeps its label"


def test_provenance_is_built_in_one_module() -> None:
    prov = provenance.Provenance.capture()
    assert prov.git_commit and prov.date and prov.source_digest == provenance.source_digest()
    assert len(prov.source_digest) == 16
    assert {"python", "grl-bench", "numpy", "mujoco", "dm-control", "gymnasium"} <= set(prov.versions)
    assert prov.machine == provenance.Machine.current() and prov.machine.processor in prov.machine.label
    assert provenance.Provenance.capture("abc").source_digest == "abc"
    # nobody else computes them: the harness modules import these names from grl_bench.harness.provenance
    harness = ROOT / "grl_bench" / "harness"
    modules = [*(harness / f"{m}.py" for m in ("runner", "bench", "references", "results")),
               ROOT / "grl_bench" / "cli.py"]
    for path in [*modules, *sorted((harness / "leaderboard").glob("*.py"))]:
        module = path.stem
        text = path.read_text()
        for name in ("def git_commit", "def package_versions", "def source_digest", "platform.platform()",
                     "datetime.now("):
            assert name not in text, (module, name)
    assert results.RESULT_SCHEMA == RESULT_SCHEMA


def test_source_digest_does_not_depend_on_the_working_directory(tmp_path: Path) -> None:
    """The packages are located as installed (grl_bench.tasks, grl_bench.agents), so a process started in
    an empty folder (no top-level ``tasks`` or ``agents`` importable) and one started at the repository
    root (both importable) hash the same files as this one."""
    import subprocess
    import sys

    code = "from grl_bench.harness.provenance import source_digest; print(source_digest())"
    digests = {subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True,
                              check=True).stdout.strip() for cwd in (tmp_path, Path(__file__).parents[1])}
    assert digests == {provenance.source_digest()}  # the repository root puts top-level tasks/ on sys.path
