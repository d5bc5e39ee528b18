"""What the single-run diagnostic scripts share (diagnose_actions.py, langevin_drift.py,
embedding_geometry.py): the arguments of one harness run and the RunConfig they make.

A sibling module of the scripts, not a package: each script puts its own directory on
``sys.path`` before importing it (so that it also imports when a test loads the script by path).
"""

from __future__ import annotations

import argparse
from typing import Any

from grl_bench.agent import agent_options
from grl_bench.harness.results import RunConfig


def add_run_arguments(ap: argparse.ArgumentParser, steps: int, agent: bool = True) -> None:
    """--task, --agent (unless ``agent`` is False), --seed, --steps, --eval-every and -o KEY=VALUE."""
    ap.add_argument("--task", required=True, help="task id")
    if agent:
        ap.add_argument("--agent", required=True, help="agent name")
    ap.add_argument("--seed", type=int, default=0, help="run seed")
    ap.add_argument("--steps", type=int, default=steps, help="budget in env steps")
    ap.add_argument("--eval-every", type=int, default=10000, help="env steps between evaluations")
    ap.add_argument("-o", "--option", action="append", default=[], metavar="KEY=VALUE", help="agent override")


def run_config(ap: argparse.ArgumentParser, args: argparse.Namespace, agent: str | None = None,
               **fields: Any) -> RunConfig:
    """The RunConfig of the parsed arguments (``agent`` when the script fixes it); a malformed -o
    option is a usage error naming it."""
    try:
        options = agent_options(agent or args.agent, args.option)
    except (KeyError, ValueError) as exc:
        ap.error(str(exc.args[0] if exc.args else exc))
    return RunConfig(task=args.task, agent=agent or args.agent, seed=args.seed, steps=args.steps,
                     eval_every=args.eval_every, agent_options=options, **fields)
