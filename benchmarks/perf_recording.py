"""Overhead of the rerun recorder: the same short default run with and without recording.

    MUJOCO_GL=egl .venv/bin/python benchmarks/perf_recording.py [--steps 10000] [--repeats 2]

Both runs happen in this process, after a small warm-up of each (imports, the rendering
context); each is repeated ``--repeats`` times alternately and the fastest of each is compared.
The ratio is of process CPU time (all threads, so rerun's writer threads count against the
recorder), which stays meaningful on a shared machine; wall time is printed beside it. The
target is a ratio ≤ 1.2. The script also checks that the two runs give the same result.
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


def timed(cfg: RunConfig, record: Path | None, heatmap_every: int, grid: int,
          render_every: int) -> tuple[float, float, dict]:
    """(CPU time, wall time) of one run, including closing the recording, and its result."""
    c0, t0 = time.process_time(), time.perf_counter()
    recorder = None
    if record is not None:
        recorder = RerunRecorder(record, cfg.task, heatmap_every=heatmap_every, grid=grid, render_every=render_every)
    result = run(cfg, recorder=recorder)
    return time.process_time() - c0, time.perf_counter() - t0, result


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
        plain_t, rec_t, plain_w, rec_w = [], [], [], []
        plain = recorded = None
        for _ in range(args.repeats):
            c, w, plain = timed(cfg, None, *opts)
            plain_t.append(c)
            plain_w.append(w)
            c, w, recorded = timed(cfg, rrd, *opts)
            rec_t.append(c)
            rec_w.append(w)
        size = rrd.stat().st_size
    assert plain is not None and recorded is not None
    same = all(plain[k] == recorded[k] for k in SAME)
    ratio = min(rec_t) / min(plain_t)
    print(f"{cfg.task} {cfg.agent} steps={cfg.steps} decisions={plain['decisions']} particles={plain['particles']}")
    print(f"recorder: heatmap_every={args.heatmap_every} grid={args.grid} render_every={args.render_every}; "
          f".rrd {size / 1e6:.1f} MB")
    print(f"CPU:  unrecorded {min(plain_t):.2f} s   recorded {min(rec_t):.2f} s")
    print(f"wall: unrecorded {min(plain_w):.2f} s   recorded {min(rec_w):.2f} s   "
          f"(ratio {min(rec_w) / min(plain_w):.3f}; wall time is noisy on a shared machine)")
    print(f"ratio recorded/unrecorded (CPU) = {ratio:.3f}  (target <= 1.2)   same result: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
