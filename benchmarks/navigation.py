"""Benchmark of the navigation family: a thin wrapper over its sweep spec (grl_bench/sweeps/navigation.json).

    python benchmarks/navigation.py --suite standard --out leaderboards/results/standard

is `grl-bench bench --families navigation ...`; every other flag of `grl-bench bench` passes through.
"""

import sys

from grl_bench.cli import bench_family

if __name__ == "__main__":
    sys.exit(bench_family("navigation"))
