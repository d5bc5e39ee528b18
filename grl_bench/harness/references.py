"""Reference scores for the normalised score (R − R_random)/(R_top − R_random).

R_random and R_oracle are *measured* by ``grl-bench references`` (never typed) with the
runner's own greedy evaluation at the task's default action repeat, and stored in the
versioned file ``grl_bench/references.json`` together with how they were obtained.
For tasks without an oracle the top is the published maximum (dm_control: 1000).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench.harness.provenance import git_commit, utc_now
from grl_bench.io import atomic_write_json

REFERENCES_PATH = Path(__file__).parents[1] / "references.json"
REFERENCES_SCHEMA = "grl-bench/references/v1"
PUBLISHED_MAX = {"dm_control": 1000.0}


@cache
def load_references(path: Path = REFERENCES_PATH) -> dict[str, Any]:
    """The stored references ({} when none were measured yet)."""
    if not path.exists():
        return {}
    data = json.loads(path.read_text())
    if data.get("schema") != REFERENCES_SCHEMA:
        raise ValueError(f"{path}: schema {data.get('schema')!r} is not {REFERENCES_SCHEMA!r}")
    return data["tasks"]  # type: ignore[no-any-return]


def reference_pair(task_id: str) -> tuple[float, float] | None:
    """(R_random, R_top) for ``task_id`` or None when not measured."""
    ref = load_references().get(task_id)
    if ref is None or ref.get("top") is None:
        return None
    return float(ref["random"]["mean"]), float(ref["top"])


def normalise(task_id: str, score: float) -> float | None:
    """(score − R_random)/(R_top − R_random), or None without references."""
    pair = reference_pair(task_id)
    if pair is None or pair[1] == pair[0]:
        return None
    return (score - pair[0]) / (pair[1] - pair[0])


def measure_references(task_ids: list[str], episodes: int = 20, seed: int = 12345,
                       path: Path = REFERENCES_PATH) -> dict[str, Any]:
    """Measure random and oracle scores of ``task_ids`` and merge them into ``path``."""
    from grl_bench.agent import make_agent
    from grl_bench.envs import make_env, task_spec
    from grl_bench.harness.evaluation import evaluate

    existing = dict(load_references(path)) if path.exists() else {}
    for tid in task_ids:
        spec = task_spec(tid)
        env = make_env(tid)
        entry: dict[str, Any] = {"action_repeat": spec.default_action_repeat, "episodes": episodes, "seed": seed,
                                 "git_commit": git_commit(), "date": utc_now()}
        for name in ("random", "oracle"):
            if name == "oracle" and env.unwrapped.task_info.oracle is None:  # type: ignore[attr-defined]
                continue
            agent = make_agent(name, env, seed=seed)
            ev = evaluate(agent, env, episodes, spec.default_action_repeat, seed)
            entry[name] = {"mean": float(np.mean(ev["scores"])), "std": float(np.std(ev["scores"])),
                           "mean_return": float(np.mean(ev["returns"]))}
        if "oracle" in entry:
            entry["top"], entry["top_source"] = entry["oracle"]["mean"], "oracle (measured)"
        elif spec.reference_policy == "reward_threshold":
            import gymnasium

            entry["top"] = float(gymnasium.spec(tid).reward_threshold)  # type: ignore[arg-type]
            entry["top_source"] = "Gymnasium reward_threshold of the id (published)"
        else:
            source = tid.split("/")[0]
            top = PUBLISHED_MAX.get(source)
            entry["top"] = top
            entry["top_source"] = f"published maximum of {source}" if top is not None else "none (no oracle)"
        existing[tid] = entry
        env.close()
    atomic_write_json(path, {"schema": REFERENCES_SCHEMA, "tasks": dict(sorted(existing.items()))})
    load_references.cache_clear()
    return existing
