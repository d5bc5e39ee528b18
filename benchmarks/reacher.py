"""Benchmark of the reacher family: a thin wrapper over its sweep spec (grl_bench/sweeps/reacher.json).

    python benchmarks/reacher.py --suite standard --out leaderboards/results/standard

is `grl-bench bench --families reacher ...`; every other flag of `grl-bench bench` passes through.
"""

import sys

from grl_bench.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--suite" not in args:
        args += ["--suite", "standard"]
    if "--out" not in args:
        args += ["--out", "results/bench"]
    sys.exit(main(["bench", "--families", "reacher", *args]))
