"""Benchmark of the reacher family: a thin wrapper over its sweep spec (grl_bench/sweeps/reacher.json).

    python benchmarks/reacher.py --suite standard --out leaderboards/results/standard

is `grl-bench bench --families reacher ...`; every other flag of `grl-bench bench` passes through.
"""

import sys

from grl_bench.cli import bench_family

if __name__ == "__main__":
    sys.exit(bench_family("reacher"))
