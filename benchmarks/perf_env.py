"""Env speed: each own family's Gymnasium env per physics step, against raw ``mujoco.mj_step``
on the same model and dm_control's ``control.Environment.step`` on the same physics, in one run.

Target (issue 3): the lean env ≤ 2× raw mj_step. Timings are quoted as ratios to the raw
step measured in the same process, because the machines are shared and noisy. Navigation
takes one decision (50 physics steps) per env step, so its numbers are per physics step
(env time / 50).

    python benchmarks/perf_env.py [--steps 5000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import grl_bench  # noqa: F401  (registers the ids; before numpy: its BLAS-thread, SIMD and MUJOCO_GL defaults)

# isort: split
import mujoco
import numpy as np
from grl_bench.tasks import navigation, point_mass, reacher

CASES = [
    ("PointMass-d2", lambda: point_mass.PointMassEnv(2), lambda s: point_mass.dm_control_environment(2, s), 1),
    ("PointMass-d16", lambda: point_mass.PointMassEnv(16), lambda s: point_mass.dm_control_environment(16, s), 1),
    ("Reacher-2link", lambda: reacher.ReacherEnv(2), lambda s: reacher.dm_control_environment(2, s), 1),
    ("Reacher-8link", lambda: reacher.ReacherEnv(8), lambda s: reacher.dm_control_environment(8, s), 1),
    ("Navigation-Polar", lambda: navigation.NavigationEnv("polar"),
     lambda s: navigation.dm_control_environment("polar", None, s), navigation.N_SUBSTEPS),
]


def _best(fn, repeats: int) -> float:  # noqa: ANN001
    return min(fn() for _ in range(repeats))


def _time_case(make, make_dm, substeps: int, steps: int, repeats: int) -> tuple[float, float, float]:  # noqa: ANN001
    """(raw, lean, dm_control) seconds per physics step for one task."""
    env = make()
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, env.action_space.shape[0]))
    n_env = max(steps // substeps, 10)
    model, data = env.unwrapped.physics.model.ptr, env.unwrapped.physics.data.ptr
    dm_env = make_dm(0)

    def raw() -> float:
        t = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        return (time.perf_counter() - t) / steps

    def lean() -> float:
        env.reset(seed=0)
        t = time.perf_counter()
        for i in range(n_env):
            env.step(actions[i])
        return (time.perf_counter() - t) / (n_env * substeps)

    def dm() -> float:
        dm_env.reset()
        t = time.perf_counter()
        for i in range(n_env):
            dm_env.step(actions[i])
        return (time.perf_counter() - t) / (n_env * substeps)

    return _best(raw, repeats), _best(lean, repeats), _best(dm, repeats)


def measure(steps: int, repeats: int) -> list[dict[str, float | str]]:
    """Seconds per physics step for raw mj_step, the lean env and dm_control's Environment."""
    rows: list[dict[str, float | str]] = []
    for name, make, make_dm, substeps in CASES:
        raw_s, lean_s, dm_s = _time_case(make, make_dm, substeps, steps, repeats)
        rows.append({"task": name, "raw_us": 1e6 * raw_s, "lean_us": 1e6 * lean_s, "dm_us": 1e6 * dm_s,
                     "lean_ratio": lean_s / raw_s, "dm_ratio": dm_s / raw_s})
    return rows


def main() -> None:
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    rows = measure(args.steps, args.repeats)
    print(f"{'task':18s} {'raw mj_step':>12s} {'lean env':>10s} {'dm_control':>11s} {'lean/raw':>9s} {'dm/raw':>7s}")
    for r in rows:
        print(f"{r['task']:18s} {r['raw_us']:10.2f}µs {r['lean_us']:8.2f}µs {r['dm_us']:9.2f}µs "
              f"{r['lean_ratio']:8.2f}× {r['dm_ratio']:6.1f}×")


if __name__ == "__main__":
    main()
