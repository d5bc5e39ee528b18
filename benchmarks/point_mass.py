"""Benchmark of the point_mass family: a thin wrapper over its sweep spec (grl_bench/sweeps/point_mass.json).

    python benchmarks/point_mass.py --suite standard --out leaderboards/results/standard

is `grl-bench bench --families point_mass ...`; every other flag of `grl-bench bench` passes through.
"""

import sys

from grl_bench.cli import bench_family

if __name__ == "__main__":
    sys.exit(bench_family("point_mass"))
