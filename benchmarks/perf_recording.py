"""Overhead of the rerun recorder: the same short default run with and without recording.

    MUJOCO_GL=egl .venv/bin/python benchmarks/perf_recording.py [--steps 3000] [--repeats 2]

The run is ``grl-bench demo``'s (grl_bench.cli.DEMO: task, agent, pinned hyperparameters, action
repeat, evaluation schedule; ``--steps`` defaults to its budget); the recorder has its defaults.

Both runs happen in this process, after a small warm-up of each (imports, the rendering
context), alternately ``--repeats`` times; the fastest of each is compared. Times are process
CPU times (all threads, so rerun's writer threads count against the recorder) on one BLAS
thread (docs/design.md §7: the budget is one core), which stay meaningful on a shared machine;
wall times are printed beside them. The time spent inside the recorder's callbacks is also
measured directly, a steadier estimate of the overhead than the difference of two noisy runs.
The target is a ratio ≤ 1.2. The script also checks that both runs give the same result.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import inspect  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from grl_bench.agent import agent_options  # noqa: E402
from grl_bench.cli import DEMO, demo_options  # noqa: E402
from grl_bench.harness.recording import RerunRecorder  # noqa: E402
from grl_bench.harness.runner import RunConfig, RunResult, run  # noqa: E402

SAME = ("curve", "train_returns", "td_error_abs_mean", "env_steps", "decisions", "episodes", "particles", "final")


class TimedRecorder(RerunRecorder):
    """A RerunRecorder that adds up the main thread's CPU time inside its callbacks."""

    inside = 0.0

    def _timed(self, fn: Any, *args: Any) -> None:
        t = time.thread_time()
        fn(*args)
        self.inside += time.thread_time() - t

    def on_decision(self, *args: Any) -> None:  # type: ignore[override]
        """Timed."""
        self._timed(super().on_decision, *args)

    def on_control_step(self, *args: Any) -> None:  # type: ignore[override]
        """Timed."""
        self._timed(super().on_control_step, *args)

    def on_episode_end(self, *args: Any) -> None:  # type: ignore[override]
        """Timed."""
        self._timed(super().on_episode_end, *args)

    def on_evaluation(self, *args: Any) -> None:  # type: ignore[override]
        """Timed."""
        self._timed(super().on_evaluation, *args)

    def close(self) -> None:
        """Timed."""
        self._timed(super().close)


def timed(cfg: RunConfig, record: Path | None, opts: dict[str, int]) -> tuple[float, float, float, dict]:
    """(CPU time, wall time, CPU time inside the recorder) of one run, and its result."""
    c0, t0 = time.process_time(), time.perf_counter()
    recorder = TimedRecorder(record, cfg.task, **opts) if record is not None else None
    result = run(cfg, recorder=recorder)
    return time.process_time() - c0, time.perf_counter() - t0, recorder.inside if recorder else 0.0, result


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print the ratio."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=DEMO["steps"])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--seed", type=int, default=DEMO["seed"])
    p.add_argument("--heatmap-every", type=int, default=None, help="default: the recorder's")
    p.add_argument("--grid", type=int, default=None, help="default: the recorder's")
    p.add_argument("--render-every", type=int, default=None, help="default: the recorder's")
    args = p.parse_args(argv)
    cfg = RunConfig(task=DEMO["task"], agent=DEMO["agent"], seed=args.seed, steps=args.steps,
                    action_repeat=DEMO["action_repeat"], eval_every=min(DEMO["eval_every"], args.steps),
                    eval_episodes=DEMO["eval_episodes"], agent_options=agent_options(DEMO["agent"], demo_options()))
    warm = RunConfig(task=cfg.task, agent=cfg.agent, steps=400, eval_every=400, eval_episodes=1, max_eval_steps=50)
    defaults = {k: v.default for k, v in inspect.signature(RerunRecorder).parameters.items()}
    opts = {k: getattr(args, k) if getattr(args, k) is not None else defaults[k]
            for k in ("heatmap_every", "grid", "render_every")}
    cpu: dict[bool, list[float]] = {False: [], True: []}
    wall: dict[bool, list[float]] = {False: [], True: []}
    inside: list[float] = []
    results: dict[bool, RunResult] = {}
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "perf.rrd"
        timed(warm, None, opts)
        timed(warm, rrd, opts)
        for _ in range(args.repeats):
            for recorded in (False, True):
                c, w, i, results[recorded] = timed(cfg, rrd if recorded else None, opts)
                cpu[recorded].append(c)
                wall[recorded].append(w)
                if recorded:
                    inside.append(i)
        size = rrd.stat().st_size
    same = all(getattr(results[False], k) == getattr(results[True], k) for k in SAME)
    base = min(cpu[False])
    ratio = min(cpu[True]) / base
    r = results[False]
    print(f"{cfg.task} {cfg.agent} steps={cfg.steps} decisions={r.decisions} particles={r.particles}")
    print(f"recorder: {opts}; .rrd {size / 1e6:.1f} MB")
    print(f"CPU s   unrecorded {[round(x, 2) for x in cpu[False]]}  recorded {[round(x, 2) for x in cpu[True]]}")
    print(f"wall s  unrecorded {[round(x, 2) for x in wall[False]]}  recorded {[round(x, 2) for x in wall[True]]}")
    print(f"inside the recorder's callbacks: {min(inside):.2f} s CPU = {min(inside) / base:.1%} of the unrecorded run")
    print(f"ratio recorded/unrecorded (CPU, fastest of {args.repeats}) = {ratio:.3f}  (target <= 1.2)"
          f"   same result: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
