"""The command line and the public entry points: make_env's seed, --out errors, help texts, the demo."""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

import numpy as np
import pytest

import grl_bench
from grl_bench import cli
from grl_bench.agent import agent_class, parse_overrides
from grl_bench.config import flat_view, leaf_fields

os.environ.setdefault("MUJOCO_GL", "egl")

ROOT = Path(__file__).resolve().parents[1]
D2 = "grl_bench/PointMass-d2-v0"


# ----------------------------------------------------------------------------- make_env(seed=…)
@pytest.mark.parametrize("task_id", [D2, "grl_bench/Navigation-Polar-v0", "dm_control/point_mass-easy-v0"])
def test_make_env_seed_seeds_the_env_generators(task_id: str) -> None:
    a, b, c = (grl_bench.make_env(task_id, seed=s) for s in (3, 3, 4))
    starts_a = [a.reset()[0] for _ in range(3)]
    starts_b = [b.reset()[0] for _ in range(3)]
    for x, y in zip(starts_a, starts_b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(starts_a[0], c.reset()[0])
    np.testing.assert_array_equal(a.action_space.sample(), b.action_space.sample())
    # the Gymnasium convention: make_env(id, seed=s) is make_env(id) then reset(seed=s)
    d = grl_bench.make_env(task_id)
    d.reset(seed=3)
    np.testing.assert_array_equal(d.reset()[0], starts_a[0])
    assert isinstance(a.unwrapped.task_info, grl_bench.TaskInfo)


def test_make_env_rejects_a_bad_seed_by_name() -> None:
    with pytest.raises(ValueError, match="seed must be a non-negative int or None, got -1"):
        grl_bench.make_env(D2, seed=-1)
    with pytest.raises(ValueError, match="got 'x'"):
        grl_bench.make_env(D2, seed="x")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- run --out
def _run_args(out: Path) -> list[str]:
    return ["run", "--task", D2, "--agent", "random", "--steps", "20", "--eval-every", "20", "--eval-episodes", "1",
            "--out", str(out), "--no-progress"]


def test_run_out_an_existing_file_is_a_clear_error_and_the_file_is_kept(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "results.json"
    f.write_text("precious\n")
    assert cli.main(_run_args(f)) == 2
    err = capsys.readouterr().err
    assert f"--out {str(f)!r} is an existing file, not a directory" in err
    assert "Traceback" not in err
    assert f.read_text() == "precious\n"  # nothing already written is lost


def test_run_out_below_a_file_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    assert cli.main(_run_args(f / "sub")) == 2
    err = capsys.readouterr().err
    assert "cannot create the --out directory" in err and str(f / "sub") in err
    assert f.read_text() == "x"


def test_run_result_path_taken_by_a_directory_is_refused_before_training(tmp_path: Path,
                                                                         capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "grl_bench_PointMass-d2-v0__random__s0.json").mkdir()
    assert cli.main(_run_args(tmp_path)) == 2
    assert "is a directory; the result file cannot be written there" in capsys.readouterr().err


def test_run_of_an_agent_the_task_cannot_serve_is_one_error_line_and_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An external task has no oracle: the run names the task and what has one, without a traceback."""
    out = tmp_path / "out"
    assert cli.main(["run", "--task", "dm_control/point_mass-easy-v0", "--agent", "oracle", "--steps", "10",
                     "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: task dm_control/point_mass-easy-v0 has no oracle") and err.count("\n") == 1
    assert "navigation, point_mass, reacher" in err and "'random'" in err and err.count("point_mass-easy") == 1
    assert not any(out.rglob("*.json"))
    rrd = tmp_path / "kept.rrd"
    rrd.write_bytes(b"an earlier recording")
    assert cli.main(["run", "--task", "dm_control/point_mass-easy-v0", "--agent", "oracle", "--steps", "10",
                     "--out", str(out), "--no-progress", "--record", str(rrd)]) == 2
    assert rrd.read_bytes() == b"an earlier recording", "a refused run leaves an existing recording as it was"


def test_run_prints_the_score_at_the_start_and_at_the_end(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(_run_args(tmp_path)) == 0
    out = capsys.readouterr().out
    assert re.search(r"score at the start -?\d+\.\d{3} \(normalised -?\d+\.\d{3}\) -> at the end", out), out
    assert (tmp_path / "grl_bench_PointMass-d2-v0__random__s0.json").is_file()


# ----------------------------------------------------------------------------- help texts
def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("no subcommands")


def test_every_option_of_every_subcommand_has_help() -> None:
    subs = _subparsers(cli.build_parser())
    assert {"list", "describe", "run", "demo", "references", "bench", "leaderboard", "compare", "regress",
            "recommend"} <= set(subs)
    missing = [f"{name} {'/'.join(a.option_strings) or a.dest}"
               for name, sp in subs.items() for a in sp._actions
               if not isinstance(a, argparse._HelpAction) and not (a.help and a.help.strip())]
    assert not missing, f"options without help text: {missing}"


def test_run_help_lists_the_help_texts(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for words in ("task id", "agent name", "run seed", "budget in env (control) steps", "directory for the result",
                  "control steps each decision is held for", "episodes per evaluation", "agent hyperparameter",
                  "rerun recording", "no progress bar"):
        assert words in text, words


# ----------------------------------------------------------------------------- the demo
def test_demo_pins_every_hyperparameter_of_its_agent() -> None:
    """The demo passes explicit options, so a changed default cannot change it silently."""
    config_cls = agent_class(str(cli.DEMO["agent"])).Config
    values = {q.rsplit(".", 1)[-1]: v for q, v in flat_view(config_cls()).items()}  # every part's fields
    fields = set(values)
    assert len(fields) == len(leaf_fields(config_cls)), "two parts share a name: the demo must qualify it"
    pinned = set(cli.DEMO["options"])
    assert pinned <= fields, f"DEMO options the config does not have: {sorted(pinned - fields)}"
    assert fields <= pinned, (f"{config_cls.__name__} has fields the demo does not pin: {sorted(fields - pinned)}; "
                              "add them to grl_bench.cli.DEMO['options'] at the value the demo was measured with")
    cfg = parse_overrides(config_cls, cli.demo_options())  # the strings -o receives parse back to the values
    parsed = {q.rsplit(".", 1)[-1]: v for q, v in flat_view(cfg).items()}
    assert {k: parsed[k] for k in pinned} == cli.DEMO["options"]


def _readme_demo_paragraph() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"^`make demo` (.+?)\n\n", text, flags=re.M | re.S)
    assert m, "README has no paragraph starting with `make demo`"
    return " ".join(m.group(0).split())


def test_readme_states_the_demo_configuration() -> None:
    para = _readme_demo_paragraph()
    d = cli.DEMO
    for fact in (f"`{d['agent']}`", f"`{d['task']}`", f"seed {d['seed']}", f"{d['steps']} decisions",
                 f"an evaluation of {d['eval_episodes']} episodes every {d['eval_every']} decisions",
                 "results/demo/demo.rrd", "grl_bench.cli.DEMO"):
        assert fact in para, f"README's demo paragraph does not say {fact!r}: {para}"
    # the measured result quoted in the README clears the bar the issue set
    m = re.search(r"normalised score (?:from -?\d\.\d+ )?(?:at the start )?(?:to|→|->) (\d\.\d+)", para)
    assert m and float(m.group(1)) >= 0.5, para
    m = re.search(r"(\d+) s (?:of )?(?:wall|on one core)", para)
    assert m and int(m.group(1)) <= 150, para


def test_readme_names_the_result_file_the_demo_writes() -> None:
    """The README's sample output names the demo's result file, whose name carries the digest of
    its pinned options: a changed option must change the README too."""
    from grl_bench.agent import agent_options
    from grl_bench.harness.runner import RunConfig

    d = cli.DEMO
    cfg = RunConfig(task=str(d["task"]), agent=str(d["agent"]), seed=int(d["seed"]), steps=int(d["steps"]),
                    agent_options=agent_options(str(d["agent"]), cli.demo_options()))
    assert f"result: results/demo/{cfg.file_stem}.json" in (ROOT / "README.md").read_text(encoding="utf-8")


def test_demo_command_is_the_run_the_demo_makes(tmp_path: Path) -> None:
    """``grl-bench demo`` and its documented ``grl-bench run`` equivalent parse to the same run."""
    args = cli.build_parser().parse_args(cli.demo_command(str(tmp_path)))
    d = cli.DEMO
    assert (args.task, args.agent, args.seed, args.steps, args.action_repeat, args.eval_every,
            args.eval_episodes) == (d["task"], d["agent"], d["seed"], d["steps"], d["action_repeat"],
                                    d["eval_every"], d["eval_episodes"])
    assert args.option == cli.demo_options()
    assert args.record == str(tmp_path / "demo.rrd")
    demo = cli.build_parser().parse_args(["demo"])
    assert demo.steps == d["steps"] and demo.eval_episodes == d["eval_episodes"] and not demo.no_record


def test_shortened_demo_records_the_field_the_chains_and_the_rollout(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """The demo's own code path, shortened: 60 decisions, one evaluation episode."""
    from rerun.chunk import RrdReader

    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--steps", "60", "--eval-episodes", "1", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "score at the start" in printed and "-> at the end" in printed
    result = next(out.glob("*.json"))
    import json

    data = json.loads(result.read_text())
    assert data["config"]["agent"] == cli.DEMO["agent"] and data["config"]["task"] == cli.DEMO["task"]
    assert data["config"]["agent_options"] == cli.DEMO["options"]  # the typed values, parsed once
    paths = {chunk.entity_path.lstrip("/") for chunk in RrdReader(out / "demo.rrd").stream()}
    for p in ("arena/value", "action/heatmap", "action/chains", "action/taken", "world/bodies/agent",
              "world/trajectory", "scalars/eval/normalised_score"):
        assert p in paths, f"{p} not in the demo's recording ({sorted(paths)})"


def test_the_demo_prints_the_score_the_readme_quotes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The demo's whole run (3000 decisions, about 80 s on one core, without the recording, which
    changes no result): its printed final normalised score is the one the README quotes."""
    para = _readme_demo_paragraph()
    quoted = re.search(r"normalised score from -?\d\.\d+ at the start to (-?\d\.\d+) at the end", para)
    assert quoted, para
    assert cli.main(["demo", "--out", str(tmp_path), "--no-record", "--no-progress"]) == 0
    printed = re.search(r"at the end \S+ \(normalised (-?\d\.\d+)\)", capsys.readouterr().out)
    assert printed and printed.group(1) == quoted.group(1), (printed and printed.group(0), quoted.group(1))


# ----------------------------------------------------------------------------- bad inputs: one line, no traceback
def _free_loopback_port() -> int:
    """A port of 127.0.0.1 where nothing listens (bound, then released)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _grl_bench(*argv: str, timeout: float = 60.0) -> tuple[int, str, str, float]:
    import subprocess
    import sys
    import time

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "grl_bench.cli", *argv], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    return proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - t0


def test_an_unreachable_ray_address_is_one_line_in_seconds_before_any_run(tmp_path: Path) -> None:
    address = f"127.0.0.1:{_free_loopback_port()}"
    rc, out, err, seconds = _grl_bench("bench", "--suite", "smoke", "--families", "point_mass", "--executor", "ray",
                                       "--ray-address", address, "--out", str(tmp_path / "r"), "--no-progress")
    assert rc in (1, 2) and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"--ray-address {address!r}: nothing answers at {address} (connection refused)" in err
    assert seconds < 30 and not out, "refused before the sweep starts"
    assert not list((tmp_path / "r").glob("*.json")), "no run started"


def test_a_ray_address_is_checked_in_process_too(tmp_path: Path) -> None:
    from grl_bench.harness.bench import check_ray_address, execute, plan

    with pytest.raises(ValueError, match=r"is not host:port"):
        check_ray_address("127.0.0.1")
    with pytest.raises(ValueError, match=r"nothing answers"):
        execute(plan("smoke", families=["point_mass"])[:1], tmp_path, executor="ray",
                ray_address=f"ray://127.0.0.1:{_free_loopback_port()}")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("command", ["leaderboard", "bench", "regress"])
def test_an_out_that_is_a_file_is_one_line_and_the_file_is_kept(command: str, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "pages.md"
    f.write_text("precious\n")
    argv = {"leaderboard": ["leaderboard", str(ROOT / "leaderboards" / "results" / "axis"), "--allow-dirty"],
            "bench": ["bench", "--suite", "smoke", "--families", "point_mass"],
            "regress": ["regress", "--baseline", str(tmp_path / "none.json")]}[command]
    assert cli.main([*argv, "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out {str(f)!r} is an existing file, not a directory" in err
    assert f.read_text() == "precious\n"


def test_leaderboard_out_a_file_from_the_shell_has_no_traceback(tmp_path: Path) -> None:
    f = tmp_path / "pages"
    f.write_text("x")
    rc, _, err, _ = _grl_bench("leaderboard", str(ROOT / "leaderboards" / "results" / "axis"), "--out", str(f),
                               "--allow-dirty")
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err and "is an existing file" in err


# ----------------------------------------------------------------------------- pages from a clean tree
def _git(repo: Path, *args: str) -> None:
    import subprocess

    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=repo, check=True,
                   capture_output=True)


def test_uncommitted_files_names_changed_tracked_and_new_untracked_files(tmp_path: Path) -> None:
    from grl_bench.harness.provenance import uncommitted_files

    repo = tmp_path / "repo"
    (repo / "grl_bench").mkdir(parents=True)
    (repo / "results").mkdir()
    for name in ("grl_bench/a.py", "grl_bench/b.py", "results/r.json", "README.md"):
        (repo / name).write_text("1\n")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "commit", "-q", "-m", "c")
    assert uncommitted_files(["grl_bench", "results"], root=repo) == []
    (repo / "grl_bench" / "a.py").write_text("2\n")
    (repo / "grl_bench" / "new.py").write_text("3\n")
    (repo / "results" / "new.json").write_text("{}\n")
    (repo / "README.md").write_text("2\n")
    (repo / "grl_bench" / "b.py").unlink()
    assert uncommitted_files(["grl_bench"], root=repo) == ["grl_bench/a.py", "grl_bench/b.py", "grl_bench/new.py"]
    assert uncommitted_files(["results"], untracked=False, root=repo) == [], "a new result is not a change"
    (repo / "results" / "r.json").write_text("{}\n")
    assert uncommitted_files(["results", tmp_path / "elsewhere"], untracked=False, root=repo) == ["results/r.json"]
    assert uncommitted_files(["grl_bench"], root=tmp_path / "not-a-repo") is None


def test_leaderboard_refuses_a_dirty_tree_unless_allowed_and_then_names_the_files(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import grl_bench.harness.provenance as provenance

    monkeypatch.setattr(provenance, "render_tree", lambda inputs: ("abc123+dirty", ["grl_bench/x.py", "tasks/y.py"]))
    argv = ["leaderboard", str(ROOT / "leaderboards" / "results" / "axis"), "--out", str(tmp_path / "p")]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "uncommitted changes" in err and "grl_bench/x.py, tasks/y.py" in err
    assert not (tmp_path / "p" / "summary.md").exists(), "nothing rendered"
    monkeypatch.setattr(provenance, "render_tree", lambda inputs: ("abc123", []))
    from grl_bench.harness import leaderboard

    seen: list[dict] = []
    monkeypatch.setattr(leaderboard, "render_leaderboards", lambda *a, **k: seen.append(a[2]) or [])
    assert cli.main(argv) == 0 and seen[-1]["commit"] == "abc123"
    assert seen[-1][cli.DIRTY_FILES_KEY].startswith("none")
    monkeypatch.setattr(provenance, "render_tree", lambda inputs: ("abc123+dirty", ["grl_bench/x.py"]))
    assert cli.main([*argv, "--allow-dirty"]) == 0
    assert seen[-1]["commit"] == "abc123+dirty" and seen[-1][cli.DIRTY_FILES_KEY] == "`grl_bench/x.py`"


def test_leaderboard_also_joins_another_results_directory(tmp_path: Path) -> None:
    """``--also DIR``: its runs join the pages (the §7 page beside the standard grid); a run present in
    both directories is skipped and reported, as a duplicate within one directory is."""
    import shutil

    axis = sorted((ROOT / "leaderboards" / "results" / "axis").glob("*.json"))
    sac = [p for p in axis if "__sac__" in p.name][:2]
    other = [p for p in axis if "__sac__" not in p.name and p.name != "sweep_sessions.json"][:2]
    for d, files in (("a", sac), ("b", other + sac[:1])):
        (tmp_path / d).mkdir()
        for f in files:
            shutil.copy(f, tmp_path / d / f.name)
    rc, out, err, _ = _grl_bench("leaderboard", str(tmp_path / "a"), "--also", str(tmp_path / "b"),
                                 "--out", str(tmp_path / "p"), "--allow-dirty")
    assert rc == 0, err
    pages = "".join(p.read_text() for p in (tmp_path / "p").glob("*.md"))
    from grl_bench.harness.results import load_result

    agents = {load_result(f).config.agent for f in sac + other}
    assert all(f"| {a} " in pages for a in agents) and f"also {tmp_path / 'b'}" in pages
    assert err.count("duplicate of") == 1
    rc, _, err, _ = _grl_bench("leaderboard", str(tmp_path / "a"), "--also", str(tmp_path / "nope"),
                               "--out", str(tmp_path / "q"))
    assert rc == 2 and "results directory" in err and "nope" in err
