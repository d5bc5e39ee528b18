"""The run loop and its bookkeeping (docs/design.md §2). Agents never write results; this does.

Loop (SARSA order — a′ is chosen before the update)::

    s = reset(); a = act(s)
    repeat:
        hold a for ``action_repeat`` control steps (fewer if the episode ends) → s′, r̄
        a′ = act(s′)
        update(s, a, r̄, s′, a′, terminated, episode_end)
        s, a = s′, a′   (or reset at an episode's end)
        every ``eval_every`` env steps: greedy evaluation on a separately seeded env

Rules chosen here:

* **Decision reward** r̄ = mean of the control-step rewards over the held decision (in
  [0, 1] for own tasks); the *return* reported is the plain sum of control-step rewards.
* **Seeds**: ``numpy.random.SeedSequence(seed).spawn(3)`` gives the train env, the eval env
  and the agent their own streams. The agent's generator is restored after each evaluation,
  so the evaluation schedule never changes the training run. Evaluation episode i always resets with the same seed,
  so checkpoints are compared on the same start states.
* **Score**: the episode return, or SPL for navigation (S · ℓ / max(p, ℓ) from the env's
  ``info``); normalised by the measured random/top references (grl_bench.references).
"""

from __future__ import annotations

import dataclasses
import json
import platform
import subprocess
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from grl_bench.agent import Agent, make_agent
from grl_bench.envs import make_env, task_info, task_spec
from grl_bench.io import atomic_write_json
from grl_bench.references import normalise, reference_pair  # noqa: F401  (re-exported for tests)

RESULT_SCHEMA = "grl-bench/run/v1"


class Recorder(Protocol):
    """What the runner tells a recorder (grl_bench.recording implements it)."""

    def on_decision(self, env_steps: int, decision: int, env: Any, agent: Agent, obs: np.ndarray,
                    action: np.ndarray, stats: dict[str, float]) -> None: ...
    def on_control_step(self, env_steps: int, env: Any) -> None: ...
    def on_episode_end(self, env_steps: int, episode_return: float) -> None: ...
    def on_evaluation(self, env_steps: int, env: Any, agent: Agent, mean_score: float, normalised: float) -> None: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class RunConfig:
    """One run: task × agent × seed × budget."""

    task: str
    """Task id, e.g. grl_bench/PointMass-d2-v0."""
    agent: str
    """Agent name (``grl-bench list``)."""
    seed: int = 0
    """Run seed."""
    steps: int = 20000
    """Budget in env (control) steps."""
    action_repeat: int | None = None
    """Control steps per decision; None = the task's default."""
    eval_every: int = 5000
    """Env steps between greedy evaluations (also one at the start and one at the end)."""
    eval_episodes: int = 5
    """Episodes per evaluation."""
    max_eval_steps: int | None = None
    """Cap on control steps per eval episode (None = the task's episode length)."""
    agent_options: dict[str, Any] = field(default_factory=dict)
    """Hyperparameter overrides for the agent's Config."""

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")
        if self.action_repeat is not None and self.action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {self.action_repeat}")
        if self.eval_every < 1 or self.eval_episodes < 1:
            raise ValueError(f"eval_every and eval_episodes must be >= 1, got {self.eval_every}, {self.eval_episodes}")

    @property
    def run_name(self) -> str:
        """File stem: task, agent, seed (CleanRL-style)."""
        return f"{self.task.replace('/', '_')}__{self.agent}__s{self.seed}"


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on."""
    out = {"python": platform.python_version()}
    for pkg in ("grl-bench", "numpy", "scipy", "mujoco", "dm-control", "gymnasium", "rerun-sdk"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "missing"
    return out


def git_commit() -> str:
    """The commit of the source tree (``unknown`` outside a git checkout), ``+dirty`` if modified."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


SOURCE_PACKAGES = ("grl_bench", "tasks", "agents")
SOURCE_SUFFIXES = (".py", ".json", ".xml")


def source_digest() -> str:
    """SHA-256 (first 16 hex digits) of the code a run executes: every .py, .json and .xml file
    of the packages grl_bench, tasks and agents (hidden files and caches skipped), by relative
    path and content.

    Unlike :func:`git_commit` it changes with every uncommitted edit, so a sweep can tell that
    its source changed under it (a worker imports the tree as it is when the worker starts).
    """
    import hashlib
    import importlib.util

    h = hashlib.sha256()
    for pkg in SOURCE_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        if spec is None or not spec.submodule_search_locations:
            h.update(f"{pkg}: missing".encode())
            continue
        root = Path(next(iter(spec.submodule_search_locations)))
        files = (p for p in root.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file()
                 and not any(part.startswith((".", "__pycache__")) for part in p.relative_to(root).parts))
        for f in sorted(files):
            h.update(f"{pkg}/{f.relative_to(root).as_posix()}\0".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def episode_score(kind: str, episode_return: float, info: dict[str, Any]) -> float:
    """The per-episode score: the return, or SPL for ``kind == "spl"``."""
    if kind != "spl":
        return episode_return
    success = bool(info.get("is_success", False))
    shortest = float(info.get("shortest_path_length", 0.0))
    taken = float(info.get("path_length", 0.0))
    return float(success) * shortest / max(taken, shortest, 1e-12)


def checked_action(agent: Agent, action: np.ndarray, low: float, high: float) -> np.ndarray:
    """The agent's action as float64, or a ValueError naming the agent and the bad value."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (agent.action_dim,) or not np.all(np.isfinite(a)):
        raise ValueError(f"agent {agent.name!r} returned action {a!r}; "
                         f"need a finite vector of shape ({agent.action_dim},)")
    if np.any(a < low - 1e-9) or np.any(a > high + 1e-9):
        raise ValueError(f"agent {agent.name!r} returned action {a!r} outside the box [{low}, {high}]")
    return a


def evaluate(agent: Agent, env: Any, episodes: int, action_repeat: int, seed: int,
             max_steps: int | None = None) -> dict[str, list[float]]:
    """Greedy episodes on ``env``; returns per-episode returns, scores and successes."""
    kind = task_info(env).score
    returns, scores, successes = [], [], []
    # evaluation must not perturb training: restore the agent's generator afterwards
    rng_state = agent.rng.bit_generator.state
    try:
        _evaluate_episodes(agent, env, episodes, action_repeat, seed, max_steps, kind, returns, scores, successes)
    finally:
        agent.rng.bit_generator.state = rng_state
    return {"returns": returns, "scores": scores, "successes": successes}


def _evaluate_episodes(agent: Agent, env: Any, episodes: int, action_repeat: int, seed: int, max_steps: int | None,
                       kind: str, returns: list[float], scores: list[float], successes: list[float]) -> None:
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        ret, steps, done = 0.0, 0, False
        while not done:
            a = checked_action(agent, agent.act(obs, greedy=True), agent.info.action_low, agent.info.action_high)
            for _ in range(action_repeat):
                obs, r, term, trunc, info = env.step(a)
                ret += float(r)
                steps += 1
                done = term or trunc or (max_steps is not None and steps >= max_steps)
                if done:
                    break
        returns.append(ret)
        scores.append(episode_score(kind, ret, info))
        successes.append(float(bool(info.get("is_success", False))))


def run(cfg: RunConfig, out_dir: str | Path | None = None, recorder: Recorder | None = None,
        progress: bool = False) -> dict[str, Any]:
    """Train and evaluate one agent; returns the result dict (and writes it if ``out_dir``)."""
    digest = source_digest()  # of the code as this run imports it
    spec = task_spec(cfg.task)
    repeat = cfg.action_repeat or spec.default_action_repeat
    env_ss, eval_ss, agent_ss = np.random.SeedSequence(cfg.seed).spawn(3)
    env = make_env(cfg.task)
    eval_env = make_env(cfg.task)
    env_seed = int(env_ss.generate_state(1)[0])
    eval_seed = int(eval_ss.generate_state(1)[0])
    agent = make_agent(cfg.agent, env, seed=int(agent_ss.generate_state(1)[0]), overrides=cfg.agent_options)
    env.action_space.seed(env_seed)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, desc=cfg.run_name, unit="step", dynamic_ncols=True, leave=False, disable=None)

    t_act = t_update = t_env = t_eval = 0.0
    t0 = time.perf_counter()
    curve: list[dict[str, Any]] = []
    train_returns: list[float] = []
    td_errors: list[float] = []
    env_steps = decisions = episodes = 0

    def do_eval() -> None:
        nonlocal t_eval
        te = time.perf_counter()
        ev = evaluate(agent, eval_env, cfg.eval_episodes, repeat, eval_seed, cfg.max_eval_steps)
        mean_score = float(np.mean(ev["scores"]))
        norm = normalise(cfg.task, mean_score)
        curve.append({"env_steps": env_steps, "decisions": decisions, "eval_returns": ev["returns"],
                      "eval_scores": ev["scores"], "eval_successes": ev["successes"], "mean_score": mean_score,
                      "normalised_score": norm, "particles": agent.particle_count})
        if recorder is not None:
            recorder.on_evaluation(env_steps, eval_env, agent, mean_score, norm)
        t_eval += time.perf_counter() - te

    do_eval()
    next_eval = cfg.eval_every
    obs, _ = env.reset(seed=env_seed)
    ts = time.perf_counter()
    lo, hi = agent.info.action_low, agent.info.action_high
    action = checked_action(agent, agent.act(obs), lo, hi)
    t_act += time.perf_counter() - ts
    ep_return = 0.0
    while env_steps < cfg.steps:
        r_sum, k, term, trunc = 0.0, 0, False, False
        ts = time.perf_counter()
        while k < repeat:
            next_obs, r, term, trunc, info = env.step(action)
            r_sum += float(r)
            k += 1
            env_steps += 1
            if recorder is not None:
                recorder.on_control_step(env_steps, env)
            if term or trunc:
                break
        t_env += time.perf_counter() - ts
        ep_return += r_sum
        decisions += 1
        ts = time.perf_counter()
        next_action = checked_action(agent, agent.act(next_obs), lo, hi)
        t_act += time.perf_counter() - ts
        ts = time.perf_counter()
        stats = agent.update(obs, action, r_sum / k, next_obs, next_action, bool(term), bool(term or trunc))
        t_update += time.perf_counter() - ts
        if "td_error" in stats:
            td_errors.append(float(stats["td_error"]))
        if recorder is not None:
            recorder.on_decision(env_steps, decisions, env, agent, obs, action, stats)
        if bar is not None:
            bar.update(k)
        if term or trunc:
            agent.end_episode()
            train_returns.append(ep_return)
            episodes += 1
            if recorder is not None:
                recorder.on_episode_end(env_steps, ep_return)
            if bar is not None:
                bar.set_postfix(ret=f"{ep_return:.1f}", particles=agent.particle_count)
            ep_return = 0.0
            obs, _ = env.reset()
            ts = time.perf_counter()
            action = checked_action(agent, agent.act(obs), lo, hi)
            t_act += time.perf_counter() - ts
        else:
            obs, action = next_obs, next_action
        if env_steps >= next_eval and env_steps < cfg.steps:
            do_eval()
            next_eval += cfg.eval_every
    do_eval()
    total = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    if recorder is not None:
        recorder.close()
    env.close()
    eval_env.close()

    final = curve[-1]
    result: dict[str, Any] = {
        "schema": RESULT_SCHEMA,
        "run_name": cfg.run_name,
        "config": {**dataclasses.asdict(cfg), "action_repeat": repeat},
        "agent_config": dataclasses.asdict(agent.config),
        "task": {"id": spec.id, "family": spec.family, "action_dim": spec.action_dim, "score": task_info(env).score},
        "seed": cfg.seed,
        "versions": package_versions(),
        "git_commit": git_commit(),
        "source_digest": digest,
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "python": platform.python_version()},
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "curve": curve,
        "train_returns": train_returns,
        "td_error_abs_mean": float(np.mean(np.abs(td_errors))) if td_errors else None,
        "env_steps": env_steps,
        "decisions": decisions,
        "episodes": episodes,
        "particles": agent.particle_count,
        "final": {"mean_score": final["mean_score"], "normalised_score": final["normalised_score"],
                  "mean_return": float(np.mean(final["eval_returns"]))},
        "timings": {
            "total_s": total, "env_s": t_env, "act_s": t_act, "update_s": t_update, "eval_s": t_eval,
            "per_env_step_us": 1e6 * (total - t_eval) / max(env_steps, 1),
            "per_decision_ms": 1e3 * (t_act + t_update) / max(decisions, 1),
        },
    }
    if out_dir is not None:
        path = Path(out_dir) / f"{cfg.run_name}.json"
        atomic_write_json(path, result)
        result["path"] = str(path)
    return result


def load_result(path: str | Path) -> dict[str, Any]:
    """Read and validate a result file; ValueError naming what is wrong."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable JSON result ({exc})") from exc
    if not isinstance(data, dict) or data.get("schema") != RESULT_SCHEMA:
        schema = data.get("schema") if isinstance(data, dict) else None
        raise ValueError(f"{path}: not a grl-bench result (schema {schema!r})")
    for key in ("config", "curve", "final", "timings", "env_steps"):
        if key not in data:
            raise ValueError(f"{path}: result lacks {key!r}")
    return data
