"""Reference scores for the normalised score (R − R_random)/(R_top − R_random).

R_random and R_oracle are *measured* by ``grl-bench references`` (never typed) with the
runner's own greedy evaluation at the task's default action repeat, **on the runs' own
episodes**: the fixed evaluation starts (grl_bench.harness.evaluation.EVAL_START_SEED + i,
i < ``starts``) that every run's evaluation episode i starts from. Each policy plays every start
``repeats`` times (a new policy seed each time); the file keeps the mean score of every start.

A run that evaluates n ≤ ``starts`` episodes is normalised against the mean of the first n
starts' references (:func:`reference_pair`), so the random policy's own runs score 0 up to the
noise of its actions, not of its starts (issue 24). For tasks without an oracle the top is the
published maximum (dm_control: 1000). The versioned file ``grl_bench/references.json`` says how
every entry was obtained (commit, date, seed, starts, repeats).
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
REFERENCES_SCHEMA = "grl-bench/references/v2"
READABLE_SCHEMAS = ("grl-bench/references/v1", REFERENCES_SCHEMA)
"""v1 entries have no per-start means: they normalise every run against their overall mean."""
PUBLISHED_MAX = {"dm_control": 1000.0}
STARTS = 10
"""Fixed evaluation starts measured per task: the most episodes any suite evaluates."""


@cache
def load_references(path: Path = REFERENCES_PATH) -> dict[str, Any]:
    """The stored references ({} when none were measured yet)."""
    if not path.exists():
        return {}
    data = json.loads(path.read_text())
    if data.get("schema") not in READABLE_SCHEMAS:
        raise ValueError(f"{path}: schema {data.get('schema')!r} is not one of {READABLE_SCHEMAS}")
    return data["tasks"]  # type: ignore[no-any-return]


def reference_pair(task_id: str, episodes: int | None = None) -> tuple[float, float] | None:
    """(R_random, R_top) for ``task_id`` or None when not measured.

    With ``episodes`` (a run's episodes per evaluation) and per-start references of at least as
    many starts: the means over the first ``episodes`` starts, the episodes that run plays.
    """
    ref = load_references().get(task_id)
    if ref is None or ref.get("top") is None:
        return None
    random, top = float(ref["random"]["mean"]), float(ref["top"])
    n = episodes or 0
    per_start = ref["random"].get("per_start")
    if per_start is not None and 0 < n <= len(per_start):
        random = float(np.mean(per_start[:n]))
        top_per_start = ref.get("top_per_start")
        if top_per_start is not None:
            top = float(np.mean(top_per_start[:n]))
    return random, top


def normalise(task_id: str, score: float, episodes: int | None = None) -> float | None:
    """(score − R_random)/(R_top − R_random) (:func:`reference_pair`), or None without references."""
    pair = reference_pair(task_id, episodes)
    if pair is None or pair[1] == pair[0]:
        return None
    return (score - pair[0]) / (pair[1] - pair[0])


def _per_start(name: str, env: Any, starts: int, repeats: int, repeat: int, seed: int) -> dict[str, Any]:
    """``name``'s scores on the fixed evaluation starts, ``repeats`` times: per-start means and spread."""
    from grl_bench.agent import make_agent
    from grl_bench.harness.evaluation import EVAL_START_SEED, evaluate

    scores, returns = [], []
    for r in range(repeats):
        agent = make_agent(name, env, seed=seed + r)
        ev = evaluate(agent, env, starts, repeat, EVAL_START_SEED)
        scores.append(ev["scores"])
        returns.append(ev["returns"])
    S, R = np.asarray(scores), np.asarray(returns)
    episode_means = S.mean(axis=1)  # one evaluation of ``starts`` episodes, per repeat
    return {"mean": float(S.mean()), "std": float(S.std()), "mean_return": float(R.mean()),
            "per_start": [float(x) for x in S.mean(axis=0)],
            "per_start_sd": [float(x) for x in S.std(axis=0, ddof=1)] if repeats > 1 else [0.0] * starts,
            "sd_of_an_evaluation": float(episode_means.std(ddof=1)) if repeats > 1 else 0.0,
            "repeats": repeats}


def measure_references(task_ids: list[str], repeats: int = 50, seed: int = 12345, starts: int = STARTS,
                       path: Path = REFERENCES_PATH) -> dict[str, Any]:
    """Measure random and oracle scores of ``task_ids`` on the fixed evaluation starts and merge them into ``path``.

    ``random`` plays each of the ``starts`` starts ``repeats`` times; ``oracle``, whose only
    randomness is its rounding, plays them twice. A random episode's score can be bimodal (a random
    walk that meets the target or not: on PointMass-d2 its sd is up to a quarter of the
    random→oracle range), so 50 repeats keep the standard error of the mean over the first five
    starts at about 0.015 of that range.
    """
    from grl_bench.envs import make_env, task_spec
    from grl_bench.harness.evaluation import EVAL_START_SEED

    existing = dict(load_references(path)) if path.exists() else {}
    for tid in task_ids:
        spec = task_spec(tid)
        env = make_env(tid)
        entry: dict[str, Any] = {"action_repeat": spec.default_action_repeat, "starts": starts,
                                 "start_seed": EVAL_START_SEED, "episodes": starts * repeats, "seed": seed,
                                 "git_commit": git_commit(), "date": utc_now()}
        entry["random"] = _per_start("random", env, starts, repeats, spec.default_action_repeat, seed)
        if env.unwrapped.task_info.oracle is not None:  # type: ignore[attr-defined]
            entry["oracle"] = _per_start("oracle", env, starts, 2, spec.default_action_repeat, seed)
        if "oracle" in entry:
            entry["top"], entry["top_source"] = entry["oracle"]["mean"], "oracle (measured)"
            entry["top_per_start"] = entry["oracle"]["per_start"]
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
