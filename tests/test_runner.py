"""The runner: SARSA order, bookkeeping, seeding, atomic results, and the CLI's errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from grl_bench.agent import make_agent
from grl_bench.cli import main
from grl_bench.harness import runner
from grl_bench.harness.runner import RunConfig, load_result, run

TASK = "grl_bench/PointMass-d2-v0"


def _cfg(**kw: object) -> RunConfig:
    base = dict(task=TASK, agent="continuous_rf_sarsa", seed=0, steps=400, eval_every=200, eval_episodes=1,
                max_eval_steps=80)
    base.update(kw)
    return RunConfig(**base)  # type: ignore[arg-type]


def test_result_file_is_complete_and_valid(tmp_path: Path) -> None:
    res = run(_cfg(), out_dir=tmp_path)
    data = load_result(res.path)
    assert data.env_steps == 400
    assert data.decisions == 50, "400 control steps at the default action repeat 8"
    assert [c.env_steps for c in data.curve] == [0, 200, 400]
    assert data.config.action_repeat == 8
    assert data.particles > 0
    for key in ("numpy", "mujoco", "dm-control", "gymnasium", "grl-bench"):
        assert key in data.provenance.versions
    assert data.provenance.git_commit
    assert data.timings.per_decision_ms > 0
    assert not list(tmp_path.glob(".*.tmp")), "no temporary file left behind"


def test_same_seed_same_result_different_seed_differs() -> None:
    a, b, c = run(_cfg()), run(_cfg()), run(_cfg(seed=1))
    assert a.curve == b.curve and a.particles == b.particles
    assert a.curve != c.curve


def test_action_repeat_counts_decisions() -> None:
    res = run(_cfg(action_repeat=2, agent="random"))
    assert res.decisions == 200 and res.env_steps == 400


def test_sarsa_order_next_action_chosen_before_update(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []

    def spy_make_agent(name: str, env, seed: int = 0, overrides=None):  # noqa: ANN001, ANN202
        agent = make_agent("random", env, seed=seed)
        act, upd = agent.act, agent.update

        def a(obs, greedy=False):  # noqa: ANN001, ANN202
            if not greedy:
                calls.append("act")
            return act(obs, greedy)

        def u(obs, action, reward, next_obs, next_action, terminated, episode_end=False):  # noqa: ANN001, ANN202
            assert calls[-1] == "act", "a' must be chosen before the update"
            calls.append("update")
            return upd(obs, action, reward, next_obs, next_action, terminated, episode_end)

        agent.act, agent.update = a, u  # type: ignore[method-assign]
        return agent

    monkeypatch.setattr(runner, "make_agent", spy_make_agent)
    run(_cfg(steps=80))
    assert calls[:3] == ["act", "act", "update"]
    assert calls.count("update") == 10


def test_normalised_score_uses_references_of_the_runs_own_starts() -> None:
    res = run(_cfg(agent="oracle", steps=16, eval_every=16, max_eval_steps=None))
    lo, hi = runner.reference_pair(TASK, res.config.eval_episodes)  # type: ignore[attr-defined,misc]
    assert res.final.normalised_score == pytest.approx((res.final.mean_score - lo) / (hi - lo))
    # the oracle is scored on the starts its reference was measured on, so it scores 1
    assert res.final.normalised_score == pytest.approx(1.0, abs=0.02)


def test_load_result_rejects_foreign_files(tmp_path: Path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text(json.dumps({"hello": 1}))
    with pytest.raises(ValueError, match="not a grl-bench result"):
        load_result(bad)
    (tmp_path / "y.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable JSON"):
        load_result(tmp_path / "y.json")


def test_bad_config_values_are_clear_errors() -> None:
    with pytest.raises(ValueError, match="steps"):
        RunConfig(task=TASK, agent="random", steps=0)
    with pytest.raises(ValueError, match="action_repeat"):
        RunConfig(task=TASK, agent="random", action_repeat=0)


def test_cli_run_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["run", "--task", TASK, "--agent", "random", "--steps", "64", "--eval-every", "64",
               "--eval-episodes", "1", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0 and len(list(tmp_path.glob("*.json"))) == 1
    assert main(["run", "--task", TASK, "--agent", "nope", "--out", str(tmp_path)]) == 2
    assert "valid agents" in capsys.readouterr().err
    assert main(["run", "--task", "grl_bench/Nope-v0", "--agent", "random", "--out", str(tmp_path)]) == 2
    assert "valid ids" in capsys.readouterr().err
    assert main(["run", "--task", TASK, "--agent", "rf_sarsa", "-o", "gama=0.9", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "gama" in err and "gamma" in err
    assert main(["run", "--task", TASK, "--agent", "rf_sarsa", "-o", "tau=2", "--out", str(tmp_path)]) == 2
    assert "tau" in capsys.readouterr().err


def test_cli_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "grl_bench/PointMass-d16-v0" in out and "continuous_rf_sarsa" in out


def test_references_file_is_measured_with_provenance() -> None:
    from grl_bench.harness.references import load_references

    refs = load_references()
    entry = refs[TASK]
    assert entry["top_source"].startswith("oracle")
    assert entry["oracle"]["mean"] > entry["random"]["mean"]
    assert {"git_commit", "date", "episodes", "seed", "action_repeat"} <= set(entry)
    assert np.isfinite(entry["random"]["std"])


def test_every_reference_was_measured_at_its_tasks_default_action_repeat() -> None:
    """A reference measured at another action repeat normalises against the wrong random score
    (dm_control's reacher moved from repeat 8 to 4; its references were re-measured)."""
    from grl_bench.envs import task_registry, task_spec
    from grl_bench.harness.references import load_references

    listed = set(task_registry())
    for task_id, entry in load_references().items():
        if task_id in listed or task_id.startswith("dm_control/"):
            assert entry["action_repeat"] == task_spec(task_id).default_action_repeat, task_id


def test_nan_action_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def bad_agent(name: str, env, seed: int = 0, overrides=None):  # noqa: ANN001, ANN202
        agent = make_agent("random", env, seed=seed)
        agent.act = lambda obs, greedy=False: np.array([np.nan, 0.0])  # type: ignore[method-assign]
        return agent

    monkeypatch.setattr(runner, "make_agent", bad_agent)
    with pytest.raises(ValueError, match="returned action"):
        run(_cfg(steps=16))


def test_nan_observation_is_a_clear_error() -> None:
    import grl_bench

    agent = make_agent("continuous_rf_sarsa", grl_bench.make_env(TASK))
    with pytest.raises(ValueError, match="observation must be finite"):
        agent.act(np.array([np.nan, 0, 0, 0]))


def test_evaluation_schedule_does_not_change_training() -> None:
    a = run(_cfg(eval_every=100, steps=800))
    b = run(_cfg(eval_every=400, steps=800))
    assert a.train_returns == b.train_returns and a.particles == b.particles
    assert a.td_error_abs_mean == b.td_error_abs_mean
