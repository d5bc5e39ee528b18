"""Benchmark of the external family: a thin wrapper over its sweep spec (grl_bench/sweeps/external.json).

    python benchmarks/external.py --suite standard --out leaderboards/results/standard

is `grl-bench bench --families external ...`; every other flag of `grl-bench bench` passes through.
"""

import sys

from grl_bench.cli import bench_family

if __name__ == "__main__":
    sys.exit(bench_family("external"))
