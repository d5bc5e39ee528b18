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
* **Seeds**: ``numpy.random.SeedSequence(seed).spawn(3)`` gives the train env and the agent
  their own streams (the third child, once the eval env's, is unused and kept so that the two
  streams stay what they were). The agent's generator is restored after each evaluation,
  so the evaluation schedule never changes the training run. Evaluation episode i resets with
  seed ``EVAL_START_SEED + i`` in every run, whatever its seed (the fixed evaluation starts of
  grl_bench.harness.evaluation), so checkpoints, seeds and agents are compared on the same start
  states, the ones the random and oracle references are measured on.
* **Score**: the episode return, or SPL for navigation (S · ℓ / max(p, ℓ) from the env's
  ``info``); normalised by the measured random/top references (grl_bench.harness.references).
  Evaluation itself (greedy episodes, the score, the action check) is grl_bench.harness.evaluation.
* **Result**: a :class:`~grl_bench.harness.results.RunResult` (schema ``grl-bench/run/v1``) stamped
  with a :class:`~grl_bench.harness.provenance.Provenance` whose source digest is taken when the run
  starts; written atomically as ``<out_dir>/<run_name>.json``.
* **Checkpoints** (``checkpoint=path``): at the first episode end after every
  ``checkpoint_every_s`` seconds the run's state is saved (grl_bench.harness.checkpoint), and a
  run started with a checkpoint of itself on the same code continues from it; the result is
  the uninterrupted run's in all but the timings, which add up the time of every part.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from grl_bench.agent import Agent, make_agent
from grl_bench.envs import make_env, task_info, task_spec
from grl_bench.harness.checkpoint import (
    Checkpoint,
    env_random_state,
    load_checkpoint,
    save_checkpoint,
    set_env_random_state,
)
from grl_bench.harness.evaluation import EVAL_START_SEED, checked_action, episode_score, evaluate  # noqa: F401  (episode_score re-exported)
from grl_bench.harness.provenance import Provenance, source_digest
from grl_bench.harness.references import normalise, reference_pair  # noqa: F401  (re-exported for tests)
from grl_bench.harness.results import (  # noqa: F401  (RESULT_SCHEMA, load_result re-exported)
    RESULT_SCHEMA,
    Evaluation,
    FinalScore,
    RunConfig,
    RunResult,
    TaskRef,
    Timings,
    agent_config_record,
    check_can_write,
    load_result,
)


class Recorder(Protocol):
    """What the runner tells a recorder (grl_bench.harness.recording implements it)."""

    def on_decision(self, env_steps: int, decision: int, env: Any, agent: Agent, obs: np.ndarray,
                    action: np.ndarray, stats: dict[str, float]) -> None: ...
    def on_control_step(self, env_steps: int, env: Any) -> None: ...
    def on_episode_end(self, env_steps: int, episode_return: float) -> None: ...
    def on_evaluation(self, env_steps: int, env: Any, agent: Agent, mean_score: float, normalised: float) -> None: ...
    def close(self) -> None: ...


class NullRecorder:
    """A :class:`Recorder` whose hooks do nothing: a probe subclasses it and overrides the hooks it
    reads (benchmarks/diagnose_actions.py, memory_horizon.py, …)."""

    def on_decision(self, env_steps: int, decision: int, env: Any, agent: Agent, obs: np.ndarray,
                    action: np.ndarray, stats: dict[str, float]) -> None:
        """Nothing."""

    def on_control_step(self, env_steps: int, env: Any) -> None:
        """Nothing."""

    def on_episode_end(self, env_steps: int, episode_return: float) -> None:
        """Nothing."""

    def on_evaluation(self, env_steps: int, env: Any, agent: Agent, mean_score: float, normalised: float) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


def run(cfg: RunConfig, out_dir: str | Path | None = None, recorder: Recorder | None = None,
        progress: bool = False, overwrite: bool = False, checkpoint: str | Path | None = None,
        checkpoint_every_s: float = 600.0) -> RunResult:
    """Train and evaluate one agent; returns the result (and writes ``<out_dir>/<file_stem>.json``
    if ``out_dir``, with the result's ``path`` set).

    A file of another run at that path is an error (:class:`RunExistsError`), checked before
    training and again at the write, unless ``overwrite``. With ``checkpoint`` (a file path) the
    run saves its state there every ``checkpoint_every_s`` seconds (at the next episode end) and
    continues from it if it holds this run on this code (module docstring); it is deleted when
    this call writes the result. A recorder's stream is not part of a checkpoint, so the two
    cannot be combined."""
    if checkpoint is not None and recorder is not None:
        raise ValueError("checkpoint and recorder cannot be combined: a recorder's stream is not checkpointed")
    if checkpoint_every_s < 0:
        raise ValueError(f"checkpoint_every_s must be >= 0, got {checkpoint_every_s}")
    checkpoint = Path(checkpoint) if checkpoint is not None else None
    target = Path(out_dir) / f"{cfg.file_stem}.json" if out_dir is not None else None
    if target is not None:
        check_can_write(target, cfg, overwrite)
    digest = source_digest()  # of the code as this run imports it
    resume = load_checkpoint(checkpoint, cfg, digest) if checkpoint is not None else None
    # the commit, versions and date as the run (first) started: a commit made while it runs is not its code
    provenance = resume.provenance if resume is not None else Provenance.capture(digest)
    spec = task_spec(cfg.task)
    repeat = cfg.action_repeat or spec.default_action_repeat
    # three children as before the fixed evaluation starts, so the train env and the agent keep their streams
    env_ss, _unused_eval_ss, agent_ss = np.random.SeedSequence(cfg.seed).spawn(3)
    env = make_env(cfg.task)
    eval_env = make_env(cfg.task)
    env_seed = int(env_ss.generate_state(1)[0])
    agent = make_agent(cfg.agent, env, seed=int(agent_ss.generate_state(1)[0]), overrides=cfg.agent_options)
    env.action_space.seed(env_seed)
    agent.set_budget(-(-cfg.steps // repeat))
    agent.set_action_repeat(repeat)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, desc=cfg.run_name, unit="step", dynamic_ncols=True, leave=False, disable=None)

    t_act = t_update = t_env = t_eval = 0.0
    t0 = last_checkpoint = time.perf_counter()
    curve: list[Evaluation] = []
    train_returns: list[float] = []
    td_errors: list[float] = []
    env_steps = decisions = episodes = 0
    next_eval = cfg.eval_every

    def do_eval() -> None:
        nonlocal t_eval
        te = time.perf_counter()
        ev = evaluate(agent, eval_env, cfg.eval_episodes, repeat, EVAL_START_SEED, cfg.max_eval_steps)
        mean_score = float(np.mean(ev["scores"]))
        norm = normalise(cfg.task, mean_score, episodes=cfg.eval_episodes)
        curve.append(Evaluation(env_steps=env_steps, decisions=decisions, eval_returns=tuple(ev["returns"]),
                                eval_scores=tuple(ev["scores"]), eval_successes=tuple(ev["successes"]),
                                mean_score=mean_score, normalised_score=norm, particles=agent.particle_count,
                                kernel=agent.kernel_summary()))
        if recorder is not None:
            recorder.on_evaluation(env_steps, eval_env, agent, mean_score, norm)
        t_eval += time.perf_counter() - te

    def write_checkpoint() -> None:
        seconds = {"total": time.perf_counter() - t0, "act": t_act, "update": t_update, "env": t_env, "eval": t_eval}
        save_checkpoint(checkpoint, Checkpoint(
            config=dataclasses.asdict(cfg), source_digest=digest, provenance=provenance, agent=agent.state_dict(),
            env_random=env_random_state(env), env_steps=env_steps, decisions=decisions, episodes=episodes,
            next_eval=next_eval, curve=list(curve), train_returns=list(train_returns), td_errors=list(td_errors),
            seconds=seconds))

    if resume is None:
        do_eval()
        obs, _ = env.reset(seed=env_seed)
    else:  # at the episode boundary where the checkpoint was taken (grl_bench.harness.checkpoint)
        env.reset(seed=env_seed)  # the run's first reset, then the generators as they were
        set_env_random_state(env, resume.env_random)
        agent.load_state_dict(resume.agent)
        env_steps, decisions, episodes = resume.env_steps, resume.decisions, resume.episodes
        next_eval = resume.next_eval
        curve, train_returns, td_errors = list(resume.curve), list(resume.train_returns), list(resume.td_errors)
        sec = resume.seconds
        t_act, t_update, t_env, t_eval = sec["act"], sec["update"], sec["env"], sec["eval"]
        t0 -= sec["total"]
        if bar is not None:
            bar.update(env_steps)
        obs, _ = env.reset()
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
            if (checkpoint is not None and env_steps < cfg.steps
                    and time.perf_counter() - last_checkpoint >= checkpoint_every_s):
                write_checkpoint()
                last_checkpoint = time.perf_counter()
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
    result = RunResult(
        config=dataclasses.replace(cfg, action_repeat=repeat),
        agent_config=agent_config_record(agent.config),
        task=TaskRef(id=spec.id, family=spec.family, action_dim=spec.action_dim, score=task_info(env).score),
        provenance=provenance,
        curve=tuple(curve),
        train_returns=tuple(train_returns),
        td_error_abs_mean=float(np.mean(np.abs(td_errors))) if td_errors else None,
        env_steps=env_steps,
        decisions=decisions,
        episodes=episodes,
        particles=agent.particle_count,
        final=FinalScore(mean_score=final.mean_score, normalised_score=final.normalised_score,
                         mean_return=float(np.mean(final.eval_returns))),
        timings=Timings(
            total_s=total, env_s=t_env, act_s=t_act, update_s=t_update, eval_s=t_eval,
            per_env_step_us=1e6 * (total - t_eval) / max(env_steps, 1),
            per_decision_ms=1e3 * (t_act + t_update) / max(decisions, 1),
        ),
    )
    if target is not None:
        result = result.write(target, overwrite)
        if checkpoint is not None:
            checkpoint.unlink(missing_ok=True)
    return result
