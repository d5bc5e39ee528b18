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
    assert {"list", "run", "demo", "references", "bench", "leaderboard", "regress", "recommend"} <= set(subs)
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
