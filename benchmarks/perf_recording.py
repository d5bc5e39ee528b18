"""Overhead of the rerun recorder: the same short default run with and without recording.

    MUJOCO_GL=egl .venv/bin/python benchmarks/perf_recording.py [--steps 10000] [--repeats 2]

Both runs happen in this process, after a small warm-up of each (imports, the rendering
context); each is repeated ``--repeats`` times alternately and the fastest of each is compared.
The target is a ratio ≤ 1.2. The script also checks that the two runs give the same result.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from grl_bench.recording import RerunRecorder  # noqa: E402
from grl_bench.runner import RunConfig, run  # noqa: E402

SAME = ("curve", "train_returns", "td_error_abs_mean", "env_steps", "decisions", "episodes", "particles", "final")


def timed(cfg: RunConfig, record: Path | None, heatmap_every: int, grid: int, render_every: int) -> tuple[float, dict]:
    """Wall time of one run (including closing the recording) and its result."""
    t0 = time.perf_counter()
    recorder = None
    if record is not None:
        recorder = RerunRecorder(record, cfg.task, heatmap_every=heatmap_every, grid=grid, render_every=render_every)
    result = run(cfg, recorder=recorder)
    return time.perf_counter() - t0, result


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print the ratio."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=10000)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--heatmap-every", type=int, default=50)
    p.add_argument("--grid", type=int, default=32)
    p.add_argument("--render-every", type=int, default=100)
    args = p.parse_args(argv)
    cfg = RunConfig(task="grl_bench/PointMass-d2-v0", agent="continuous_rf_sarsa", seed=args.seed, steps=args.steps,
                    eval_every=max(args.steps // 4, 1), eval_episodes=3)
    warm = RunConfig(task=cfg.task, agent=cfg.agent, steps=400, eval_every=400, eval_episodes=1, max_eval_steps=50)
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "perf.rrd"
        opts = (args.heatmap_every, args.grid, args.render_every)
        timed(warm, None, *opts)
        timed(warm, rrd, *opts)
        plain_t, rec_t = [], []
        plain = recorded = None
        for _ in range(args.repeats):
            t, plain = timed(cfg, None, *opts)
            plain_t.append(t)
            t, recorded = timed(cfg, rrd, *opts)
            rec_t.append(t)
        size = rrd.stat().st_size
    assert plain is not None and recorded is not None
    same = all(plain[k] == recorded[k] for k in SAME)
    ratio = min(rec_t) / min(plain_t)
    print(f"{cfg.task} {cfg.agent} steps={cfg.steps} decisions={plain['decisions']} particles={plain['particles']}")
    print(f"recorder: heatmap_every={args.heatmap_every} grid={args.grid} render_every={args.render_every}; "
          f".rrd {size / 1e6:.1f} MB")
    print(f"unrecorded {min(plain_t):.2f} s   recorded {min(rec_t):.2f} s   (runs: {plain_t}, {rec_t})")
    print(f"ratio recorded/unrecorded = {ratio:.3f}  (target <= 1.2)   same result: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
