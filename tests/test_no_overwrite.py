"""No run overwrites another (issue 25): result files are named by run and options, a file of
another run is never replaced without ``--overwrite``, and resume still finds results written
under the names used before the options digest."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from grl_bench.cli import main
from grl_bench.harness.bench import execute, is_done, legacy_result_path, plan, result_path
from grl_bench.harness.results import RunConfig, RunExistsError, load_result

TASK = "grl_bench/PointMass-d2-v0"
RUN = ["run", "--task", TASK, "--agent", "random", "--steps", "200", "--eval-every", "200",
       "--eval-episodes", "1", "--no-progress"]


def test_two_runs_with_other_options_write_two_files(tmp_path: Path) -> None:
    sarsa = [*RUN[:4], "rf_sarsa", *RUN[5:], "--out", str(tmp_path)]
    assert main(sarsa) == 0
    assert main([*sarsa, "-o", "gamma=0.9"]) == 0
    files = sorted(p.name for p in tmp_path.glob("*.json"))
    assert len(files) == 2 and files[0] == "grl_bench_PointMass-d2-v0__rf_sarsa__s0.json"
    tuned = load_result(tmp_path / files[1])
    assert tuned.config.agent_options == {"gamma": 0.9} and files[1] == f"{tuned.config.file_stem}.json"


def test_another_run_at_the_same_path_is_an_error_unless_overwrite(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*RUN, "--out", str(tmp_path)]) == 0
    path = tmp_path / "grl_bench_PointMass-d2-v0__random__s0.json"
    before = path.read_bytes()
    capsys.readouterr()
    assert main([*RUN[:6], "400", *RUN[7:], "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds another run (steps: 200 there, 400 here)" in err and "--overwrite" in err
    assert path.read_bytes() == before, "the first run's file is untouched"
    assert main([*RUN[:6], "400", *RUN[7:], "--out", str(tmp_path), "--overwrite"]) == 0
    assert load_result(path).config.steps == 400
    # the same run again replaces its own file without a flag
    assert main([*RUN[:6], "400", *RUN[7:], "--out", str(tmp_path)]) == 0


def test_bench_refuses_to_replace_other_runs_before_running_any(tmp_path: Path) -> None:
    cfgs = plan("smoke", families=["point_mass"], agents=["random"], seeds=[0], steps=200)
    assert execute(cfgs, tmp_path, workers=1, progress=False)["done"] == len(cfgs)
    longer = [dataclasses.replace(c, steps=400) for c in cfgs]
    with pytest.raises(RunExistsError, match=r"would replace results of other runs.*steps: 200 there, 400 here"):
        execute(longer, tmp_path, workers=1, progress=False)
    assert all(load_result(result_path(tmp_path, c)).config.steps == 200 for c in cfgs)
    assert execute(longer, tmp_path, workers=1, progress=False, overwrite=True)["done"] == len(cfgs)


def test_resume_finds_a_variant_written_under_its_legacy_name(tmp_path: Path) -> None:
    """A variant's result written as <options_tag>/<run_name>.json (before the digest) counts as done."""
    cfg = RunConfig(task=TASK, agent="rf_sarsa", seed=0, steps=200, eval_every=200, eval_episodes=1,
                    agent_options={"gamma": "0.9"})
    assert execute([cfg], tmp_path / "new", workers=1, progress=False)["done"] == 1
    legacy = legacy_result_path(tmp_path / "old", cfg)
    legacy.parent.mkdir(parents=True)
    shutil.copy(result_path(tmp_path / "new", cfg), legacy)
    assert legacy.name == f"{cfg.run_name}.json" and is_done(tmp_path / "old", cfg)
    assert execute([cfg], tmp_path / "old", workers=1, progress=False) == {"done": 0, "skipped": 1, "failed": 0}
    other = dataclasses.replace(cfg, agent_options={"gamma": "0.8"})
    assert not is_done(tmp_path / "old", other)
    assert json.loads(legacy.read_text())["config"]["agent_options"] == {"gamma": "0.9"}
