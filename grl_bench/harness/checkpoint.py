"""Mid-run checkpoints: a long run killed by a session's end continues where it stopped.

A checkpoint is taken at an **episode boundary** — after the agent's ``end_episode`` and before
the train env's next ``reset`` — because there the whole state of the run is small and explicit:

* the agent's :meth:`~grl_bench.agent.Agent.state_dict` (every agent's save → load → continue
  is exact, tests/agent_loop.py);
* the train env's reset generator (``env.unwrapped.np_random``: a ``numpy.random.Generator`` for
  the own tasks and Gymnasium's, the dm_control task's ``RandomState`` behind shimmy) and its
  action space's generator. Nothing else of the env outlives a reset: every reset starts from
  ``mj_resetData`` (own tasks) or dm_control's ``reset_context``;
* the runner's bookkeeping: counters, the evaluations so far, training returns, TD errors,
  the time spent so far, and the provenance taken when the run first started.

The evaluation env needs nothing: every evaluation episode resets with its own fixed seed.

A resumed run is therefore the same run: its result equals the uninterrupted run's in
everything but the timings (tests/test_checkpoint.py). A checkpoint is used only by the same
run (its :class:`~grl_bench.harness.results.RunConfig`) on the same code (its source digest);
any other checkpoint at that path is stale and is replaced. It is written atomically (a crash
mid-write keeps the previous one) and deleted once the run's result is written.
"""

from __future__ import annotations

import dataclasses
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench.harness.results import Evaluation, RunConfig
from grl_bench.io import atomic_write_bytes

CHECKPOINT_SCHEMA = "grl-bench/checkpoint/v1"
CHECKPOINT_SUFFIX = ".ckpt"


def checkpoint_path(result_path: Path) -> Path:
    """Where the checkpoint of the run whose result goes to ``result_path`` lives (beside it)."""
    return Path(result_path).with_suffix(CHECKPOINT_SUFFIX)


def _generator_state(rng: Any) -> Any:
    if isinstance(rng, np.random.Generator):
        return ("generator", rng.bit_generator.state)
    if isinstance(rng, np.random.RandomState):
        return ("random_state", rng.get_state())
    raise TypeError(f"cannot checkpoint a random generator of type {type(rng).__name__}")


def _set_generator_state(rng: Any, state: Any) -> None:
    kind, value = state
    if kind == "generator" and isinstance(rng, np.random.Generator):
        rng.bit_generator.state = value
    elif kind == "random_state" and isinstance(rng, np.random.RandomState):
        rng.set_state(value)
    else:
        raise TypeError(f"a {kind} state cannot be restored into a {type(rng).__name__}")


def env_random_state(env: Any) -> dict[str, Any]:
    """The train env's generators at an episode boundary (module docstring)."""
    return {"reset": _generator_state(env.unwrapped.np_random),
            "action_space": _generator_state(env.action_space.np_random)}


def set_env_random_state(env: Any, state: dict[str, Any]) -> None:
    """Inverse of :func:`env_random_state`, on an env made and reset as the run's first reset."""
    _set_generator_state(env.unwrapped.np_random, state["reset"])
    _set_generator_state(env.action_space.np_random, state["action_space"])


@dataclasses.dataclass
class Checkpoint:
    """The state of a run at an episode boundary (module docstring)."""

    config: dict[str, Any]
    source_digest: str
    provenance: Any
    agent: dict[str, Any]
    env_random: dict[str, Any]
    env_steps: int
    decisions: int
    episodes: int
    next_eval: int
    curve: list[Evaluation]
    train_returns: list[float]
    td_errors: list[float]
    seconds: dict[str, float]
    """``total``, ``act``, ``update``, ``env`` and ``eval``: the time spent so far."""
    schema: str = CHECKPOINT_SCHEMA


def save_checkpoint(path: Path, ckpt: Checkpoint) -> None:
    """Write ``ckpt`` to ``path`` atomically."""
    atomic_write_bytes(Path(path), pickle.dumps(ckpt, protocol=pickle.HIGHEST_PROTOCOL))


def load_checkpoint(path: Path, cfg: RunConfig, digest: str) -> Checkpoint | None:
    """The checkpoint at ``path`` if it is this run's on this code, else None (a note on stderr
    says why an existing file is not used; it is replaced at the run's first checkpoint)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        ckpt = pickle.loads(path.read_bytes())
    except Exception as exc:  # noqa: BLE001 — an unreadable checkpoint is only a lost head start
        print(f"checkpoint {path}: unreadable ({type(exc).__name__}: {exc}); starting the run afresh",
              file=sys.stderr)
        return None
    why = None
    if not isinstance(ckpt, Checkpoint) or ckpt.schema != CHECKPOINT_SCHEMA:
        why = "not a grl-bench checkpoint of this schema"
    elif ckpt.config != dataclasses.asdict(cfg):
        why = "of another run configuration"
    elif ckpt.source_digest != digest:
        why = f"of other code (source digest {ckpt.source_digest}, this code {digest})"
    if why is not None:
        print(f"checkpoint {path}: {why}; starting the run afresh", file=sys.stderr)
        return None
    return ckpt
