"""Ablation of the kernel-scale rule (issue 12): ``lengthscale_rule=fixed`` against ``sqrt_dim``
(and ``sqrt_rest``).

The rules as variants of benchmarks/ablate.py: each run is one ``grl-bench run`` with
``-o lengthscale_rule=<rule>`` (the standard suite's evaluation schedule), written to
``<out>/<rule>/``; finished runs are skipped, so the script resumes. It prints, per task and
agent, the final normalised score per seed under each rule, their means, and the mean particle
count (a proxy for the insert rate).

    python benchmarks/lengthscale_rule.py --tasks grl_bench/PointMass-d2-v0 --steps 30000 \\
        --agents rkhs_actor_critic staged_hybrid --seeds 0 1 2 --out results/lengthscale_rule --workers 2
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ablate  # noqa: E402  (a sibling script, not a package)

from grl_bench.parts.critic import LENGTHSCALE_RULES  # noqa: E402

RULES = LENGTHSCALE_RULES


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ablate.add_sweep_arguments(ap, agents_help="field agents", out_help="output directory (one subdirectory per rule)")
    ap.add_argument("--rules", nargs="+", default=["fixed", "sqrt_dim"], choices=RULES, help="rules to run")
    args = ap.parse_args(argv)
    ablate.run_ablation(args, [ablate.Variant(rule, (f"lengthscale_rule={rule}",)) for rule in args.rules])


if __name__ == "__main__":
    main()
