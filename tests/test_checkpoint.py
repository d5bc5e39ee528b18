"""Mid-run checkpoints (grl_bench.harness.checkpoint): a run killed after a checkpoint and
started again continues to the same result as the uninterrupted run — on an own task and a
dm_control task, for a field agent and a deep-RL agent — stale checkpoints are not used, and
a sweep leaves no checkpoint behind."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from grl_bench.harness import checkpoint as ckpt_mod
from grl_bench.harness import runner
from grl_bench.harness.bench import execute
from grl_bench.harness.runner import NullRecorder, RunConfig, run

# Short episodes (a long action repeat) so that a few thousand env steps hold several episode
# ends, i.e. several checkpoints; evaluations every 1500 env steps fall inside episodes.
CASES = {
    "point_mass-rkhs_actor_critic": RunConfig(task="grl_bench/PointMass-d2-v0", agent="rkhs_actor_critic", seed=1,
                                              steps=4000, action_repeat=25, eval_every=1500, eval_episodes=2),
    "reacher_easy-field_policy_gradient": RunConfig(
        task="dm_control/reacher-easy-v0", agent="field_policy_gradient", seed=2, steps=4000, action_repeat=20,
        eval_every=1500, eval_episodes=1, max_eval_steps=400),
    "point_mass-sac": RunConfig(task="grl_bench/PointMass-d2-v0", agent="sac", seed=0, steps=4000, action_repeat=25,
                                eval_every=1500, eval_episodes=2,
                                agent_options={"batch_size": 16, "hidden_sizes": "32,32"}),
}


class Killed(Exception):
    """Stands for the end of a session: the process dies right after a checkpoint."""


def _comparable(res: Any) -> dict[str, Any]:
    """Everything of a result but the timings, the start date and the path it was written to."""
    d = dataclasses.asdict(res)
    d.pop("timings")
    d.pop("path", None)
    d["provenance"].pop("date")
    return d


def _kill_after(monkeypatch: pytest.MonkeyPatch, n: int) -> list[int]:
    """Make the n-th checkpoint the last thing the run does; returns the env steps saved."""
    saved: list[int] = []
    real = ckpt_mod.save_checkpoint

    def save_then_maybe_die(path: Path, ckpt: Any) -> None:
        real(path, ckpt)
        saved.append(ckpt.env_steps)
        if len(saved) == n:
            raise Killed(f"killed after the checkpoint at {ckpt.env_steps} env steps")

    monkeypatch.setattr(runner, "save_checkpoint", save_then_maybe_die)
    return saved


@pytest.mark.parametrize("case", list(CASES))
def test_a_killed_run_continues_to_the_uninterrupted_result(case: str, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = CASES[case]
    whole = run(cfg)
    path = tmp_path / "run.ckpt"
    saved = _kill_after(monkeypatch, 2)
    with pytest.raises(Killed):
        run(cfg, checkpoint=path, checkpoint_every_s=0.0)
    assert path.exists() and 0 < saved[-1] < cfg.steps
    monkeypatch.undo()

    loaded: list[int] = []
    real_load = ckpt_mod.load_checkpoint

    def load_and_note(p: Path, c: RunConfig, digest: str) -> Any:
        got = real_load(p, c, digest)
        loaded.append(-1 if got is None else got.env_steps)
        return got

    monkeypatch.setattr(runner, "load_checkpoint", load_and_note)
    resumed = run(cfg, out_dir=tmp_path, checkpoint=path, checkpoint_every_s=0.0)
    assert loaded == [saved[-1]], "the second start did not continue from the checkpoint"
    assert _comparable(resumed) == _comparable(whole)
    assert not path.exists(), "the checkpoint outlived the result it was for"
    assert resumed.timings.total_s > 0 and resumed.decisions == whole.decisions


def test_a_checkpoint_of_another_run_is_not_used(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    cfg = CASES["point_mass-rkhs_actor_critic"]
    other = dataclasses.replace(cfg, seed=cfg.seed + 1)
    path = tmp_path / "run.ckpt"
    _kill_after(monkeypatch, 1)
    with pytest.raises(Killed):
        run(other, checkpoint=path, checkpoint_every_s=0.0)
    monkeypatch.undo()
    res = run(cfg, checkpoint=path, checkpoint_every_s=1e9)
    assert "of another run configuration; starting the run afresh" in capsys.readouterr().err
    assert _comparable(res) == _comparable(run(cfg))
    # on other code (another source digest) it is not used either
    assert ckpt_mod.load_checkpoint(path, other, "0" * 16) is None
    assert "of other code" in capsys.readouterr().err


def test_checkpoints_refuse_a_recorder_and_a_negative_interval(tmp_path: Path) -> None:
    cfg = CASES["point_mass-rkhs_actor_critic"]
    with pytest.raises(ValueError, match="checkpoint and recorder cannot be combined"):
        run(cfg, checkpoint=tmp_path / "c.ckpt", recorder=NullRecorder())
    with pytest.raises(ValueError, match=r"checkpoint_every_s must be >= 0, got -1"):
        run(cfg, checkpoint=tmp_path / "c.ckpt", checkpoint_every_s=-1)
    with pytest.raises(ValueError, match=r"checkpoint_every_s must be >= 0, got -1"):
        execute([cfg], tmp_path, checkpoint_every_s=-1)


def test_a_sweep_checkpoints_and_leaves_no_checkpoint_behind(tmp_path: Path) -> None:
    """Through the local pool (spawned workers), checkpointing at every episode end."""
    cfg = dataclasses.replace(CASES["point_mass-rkhs_actor_critic"], agent="random")
    counts = execute([cfg], tmp_path, workers=1, progress=False, checkpoint_every_s=0.0)
    assert counts["done"] == 1
    assert (tmp_path / f"{cfg.file_stem}.json").exists()
    assert not list(tmp_path.rglob("*.ckpt")) and not list(tmp_path.rglob("*.tmp"))
