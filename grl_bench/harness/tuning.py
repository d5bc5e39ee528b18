"""``grl-bench tune``: one setting of an agent's hyperparameters for every task, found by Optuna on the
tuning split (issue 38; docs/design.md §12).

A **study** is a folder::

    <study>/journal.log   Optuna's JournalStorage, file backend (many processes on one file; not
                          SQLite, whose locking fails under parallel workers: optuna/optuna#4002)
    <study>/study.json    the study's settings (agent, tasks, seeds, budget, pruner, sampler seed,
                          search space, the agent's defaults, commit, source digest)
    <study>/runs/         every trial's runs: ordinary result files with provenance
                          (``<task>__<agent>__s<seed>__o<options digest>.json``)

or, with ``--storage URL`` (an RDB URL, for a cluster), the same folder with the trials in that
database instead of ``journal.log``.

**Trial 0** of a new study is the agent's hand defaults (:attr:`TuneSettings.from_defaults`).
**A trial** samples every searched hyperparameter from the agent's declared search space
(:func:`grl_bench.config.search_space`; a conditional one only while its condition holds) with the
TPE sampler (fixed seed, re-seeded with ``seed + number of trials`` before each ask, so a study's
proposals follow from its history; ``constant_liar`` so parallel trials do not collide), then runs
the agent with those options on every tuning task × seed (seed-major: seed 0 on every task, then
seed 1, …) with the ordinary runner. **The objective** is each run's score aggregated over those
runs: the IQM when there are at least 4, else the mean (grl_bench.harness.scoring). A run's score is
its final normalised score, or with ``score_tail`` k > 1 the mean of its last k greedy evaluations
(:func:`run_score`), which reads a curve that swings between evaluations as what it is rather than as
its last draw. **Pruning**
(median or successive halving) sees each run's greedy evaluations after the first: at step k (the
k-th evaluation of the trial, counted over its runs) the trial reports the mean of its finished runs'
final scores and the current run's latest evaluation, so two trials compare at the same task, seed and
point of training.

**Resume.** One ``tune`` command drives a study at a time (it holds ``<study>/driver.lock``); it
asks every trial and tells every outcome, and its workers only run trials. So a trial still
RUNNING when a command starts was cut off by a killed command: it is marked FAIL (user attr
``stale``) and its parameters are enqueued again, so the next trial runs them; the study stops when
its finished trials (COMPLETE, PRUNED, or FAIL by an error of the run, never stale) reach
``--trials``. A run finished before the kill is a valid result file of the same run, so the re-run
trial reads it instead of running it again (its evaluations are reported as if it had run).

**Workers.** ``--workers N`` runs N trials at once: the local executor in N spawned processes (one
BLAS thread each, grl_bench.harness.bench.local_pool) that open the same journal file; one worker
runs trials in the command's own process. ``--executor ray`` runs each trial as a Ray task
(grl_bench.harness.bench.ray_session); the Ray workers must reach the storage (a journal file on a
shared filesystem, or ``--storage`` with an RDB URL) and return their results, which the driver writes.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import os
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench.agent import agent_class, agent_options
from grl_bench.config import Choice, Hyperparameter, build, flat_view, search_space
from grl_bench.harness import scoring
from grl_bench.harness.bench import EXECUTORS, SINGLE_THREAD_ENV, check_ray_address, local_pool, ray_session
from grl_bench.harness.provenance import git_commit, source_digest, utc_now
from grl_bench.harness.references import reference_pair
from grl_bench.harness.results import RunConfig, RunResult, existing_result
from grl_bench.harness.splits import check_splits, check_tuning_tasks, run_settings
from grl_bench.io import atomic_write_json

TUNE_SCHEMA = "grl-bench/tune/v1"
STUDY_FILE = "study.json"
JOURNAL_FILE = "journal.log"
RUNS_DIR = "runs"
LOCK_FILE = "driver.lock"
PRUNERS: tuple[str, ...] = ("median", "halving", "none")
"""``median``: Optuna's MedianPruner (after 5 finished trials); ``halving``: SuccessiveHalvingPruner;
``none``: every trial runs to its end. Neither prunes a trial before the end of its seed-0 pass over
every task (:attr:`TuneSettings.pruner_warmup`)."""
SETTINGS_KEY = "grl_bench.settings"
"""The study's user attribute holding its :class:`TuneSettings` (the storage is the one truth)."""


def require_optuna() -> Any:
    """The optuna module (its logging at WARNING), or SystemExit with the install line when missing."""
    try:
        import optuna
    except ImportError:
        raise SystemExit("tune: needs optuna (pip install 'grl-bench[tune]')") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """What a study tunes and with what budget (all but ``trials`` fixed for the study's life)."""

    agent: str
    tasks: tuple[str, ...]
    """Tuning-split tasks (grl_bench.harness.splits)."""
    seeds: int
    """Seeds 0 … seeds − 1 per task."""
    steps: int
    """Env steps per run (capped at the task's budget in its sweep suite)."""
    trials: int
    """Finished trials the study ends with."""
    eval_every: int | None = None
    """Env steps between greedy evaluations (None: steps // 4)."""
    eval_episodes: int | None = None
    """Episodes per evaluation (None: the task's sweep suite's)."""
    pruner: str = "median"
    sampler_seed: int = 0
    from_defaults: bool = True
    """Trial 0 runs the agent's hand defaults (the searched options at their defaults), so the study
    measures the defaults on the tuning split beside every proposal, and TPE starts from them."""
    score_tail: int = 1
    """A run's score in the objective: the mean normalised score of its last ``score_tail`` greedy
    evaluations (1: the final one; :func:`run_score`). The v1 studies used 1; a tuned actor step whose
    greedy policy swings between evaluations won them and lost a test task
    (docs/results.md, "staged_hybrid on Navigation-Polar")."""

    IDENTITY = ("agent", "tasks", "seeds", "steps", "eval_every", "eval_episodes", "pruner", "sampler_seed",
                "from_defaults", "score_tail")
    """The fields a resumed study must share with the command that resumes it."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", tuple(dict.fromkeys(self.tasks)))
        for name in ("seeds", "steps", "trials", "score_tail"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("eval_every", "eval_episodes"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.pruner not in PRUNERS:
            raise ValueError(f"unknown pruner {self.pruner!r}; valid: {', '.join(PRUNERS)}")

    @property
    def pruner_warmup(self) -> int:
        """The report that ends seed 0's pass over every task (one report per greedy evaluation after
        a run's first): the pruner judges no trial before it has seen every task once, so a setting
        is not cut for the first task alone."""
        return sum(-(-c.steps // c.eval_every) for c in self.run_configs({}) if c.seed == 0)

    def run_configs(self, options: Mapping[str, Any]) -> list[RunConfig]:
        """The runs of one trial with agent ``options``, seed-major (module docstring)."""
        out = []
        for seed in range(self.seeds):
            for task in self.tasks:
                s = run_settings(task)
                steps = min(self.steps, s["steps"] or self.steps)
                every = min(self.eval_every or max(1, steps // 4), steps)
                out.append(RunConfig(task=task, agent=self.agent, seed=seed, steps=steps,
                                     action_repeat=s["action_repeat"], eval_every=every,
                                     eval_episodes=self.eval_episodes or s["eval_episodes"],
                                     max_eval_steps=s["max_eval_steps"], agent_options=dict(options)))
        return out


def check_settings(settings: TuneSettings) -> list[Hyperparameter]:
    """The agent's search space, after checking that ``settings`` may be tuned: the splits keep their
    rules, every task is a tuning task with references, the agent declares a search space; ValueError
    (one line) otherwise."""
    check_splits()
    check_tuning_tasks(settings.tasks)
    space = search_space(agent_class(settings.agent).Config)  # KeyError for an unknown agent
    if not space:
        raise ValueError(f"agent {settings.agent!r} declares no search space (param(..., search=...)); "
                         "nothing to tune")
    for t in settings.tasks:
        if reference_pair(t) is None:
            raise ValueError(f"task {t!r} has no references to normalise by; run grl-bench references --tasks {t}")
    return space


def run_score(result: RunResult, tail: int = 1) -> float:
    """A run's score in the objective: the mean normalised score of its last ``tail`` greedy
    evaluations (all of them when it made fewer; ``tail`` 1: the final evaluation's). ValueError when
    the run has no normalised score."""
    if tail < 1:
        raise ValueError(f"tail must be >= 1, got {tail}")
    scores = [ev.normalised_score for ev in result.curve[-tail:]] if tail > 1 else [result.final.normalised_score]
    if not scores or any(v is None for v in scores):
        raise ValueError(f"run {result.config.run_name} has no normalised score")
    return float(np.mean(scores))


def aggregate(finals: np.ndarray) -> float:
    """The objective over a (seeds × tasks) matrix of final normalised scores: IQM with ≥ 4 scores,
    else the mean (grl_bench.harness.scoring)."""
    finals = np.asarray(finals, dtype=float)
    return scoring.interquartile_mean(finals) if finals.size >= 4 else scoring.mean(finals)


def suggest(trial: Any, space: list[Hyperparameter], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """{-o name: value} of one trial: every unconditional dimension of ``space``, then every
    conditional one whose sibling (sampled, else at its default in ``defaults``, by qualified name)
    has the condition's value."""
    chosen: dict[str, Any] = {}
    options: dict[str, Any] = {}
    for h in sorted(space, key=lambda h: h.condition is not None):
        cond = h.condition
        if cond is not None and chosen.get(cond[0], defaults[cond[0]]) != cond[1]:
            continue
        s = h.search
        if isinstance(s, Choice):
            v = trial.suggest_categorical(h.option, list(s.values))
        elif s is not None and s.integer:
            v = trial.suggest_int(h.option, int(s.low), int(s.high), log=s.log)
        elif s is not None:
            v = trial.suggest_float(h.option, float(s.low), float(s.high), log=s.log)
        chosen[h.name] = options[h.option] = v
    return options


def default_params(space: list[Hyperparameter], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """{-o name: default} of the dimensions of ``space`` that are active at the defaults: the
    parameters of the hand-default trial (:attr:`TuneSettings.from_defaults`)."""
    optuna = require_optuna()
    return suggest(optuna.trial.FixedTrial({h.option: defaults[h.name] for h in space}), space, defaults)


# ---------------------------------------------------------------------- storage
def storage_spec(study_dir: Path, storage: str | None) -> str:
    """The storage of a study as workers open it: an RDB URL, or the journal file's absolute path."""
    return storage if storage else str((Path(study_dir) / JOURNAL_FILE).resolve())


def open_storage(spec: str) -> Any:
    """Optuna's storage for :func:`storage_spec`: RDBStorage for a URL, else JournalStorage on the file."""
    optuna = require_optuna()
    if "://" in spec:
        return optuna.storages.RDBStorage(spec)
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(spec))


def make_pruner(name: str, warmup: int = 2) -> Any:
    """The pruner named by :data:`PRUNERS`, pruning no trial before its report ``warmup``
    (:attr:`TuneSettings.pruner_warmup`: the end of seed 0's pass over every task)."""
    optuna = require_optuna()
    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=warmup)
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=max(warmup, 1))
    return optuna.pruners.NopPruner()


def study_name(agent: str) -> str:
    """The Optuna study name of an agent's study."""
    return f"grl-bench-tune-{agent}"


def _mask(url: str) -> str:
    """An RDB URL without its password, as study.json records it."""
    head, sep, rest = url.partition("://")
    if sep and "@" in rest:
        cred, _, host = rest.rpartition("@")
        return f"{head}://{cred.split(':', 1)[0]}:***@{host}"
    return url


# ---------------------------------------------------------------------- the worker
class _Reporter:
    """Reports a trial's intermediate objective after each greedy evaluation and prunes (module docstring)."""

    def __init__(self, trial: Any) -> None:
        self.trial = trial
        self.step = 0
        self.finals: list[float] = []

    def evaluation(self, env_steps: int, normalised: float | None) -> None:
        if env_steps == 0 or normalised is None:  # the untrained agent's evaluation says nothing
            return
        self.step += 1
        self.trial.report(float(np.mean([*self.finals, normalised])), self.step)
        if self.trial.should_prune():
            import optuna

            raise optuna.TrialPruned(f"pruned at evaluation {self.step}")


def _probe(reporter: _Reporter) -> Any:
    from grl_bench.harness.runner import NullRecorder

    class Probe(NullRecorder):
        def on_evaluation(self, env_steps: int, env: Any, agent: Any, mean_score: float,
                          normalised: float) -> None:
            reporter.evaluation(env_steps, normalised)

    return Probe()


def run_trial(storage: str, name: str, trial_id: int, configs: list[dict[str, Any]], runs_dir: str | None,
              pruner: str, warmup: int = 2, score_tail: int = 1) -> dict[str, Any]:
    """Worker body (in process, local pool, Ray): run one trial's runs, reporting to the study.

    Returns ``{"state": "complete" | "pruned", "value": objective or None, "results": [RunResult], "pid": …}``;
    the driver tells the study. A run whose valid result is already in ``runs_dir`` is read, not run
    again. With ``runs_dir`` each run's result is written there when it ends (None: the driver writes)."""
    for k, v in SINGLE_THREAD_ENV.items():
        os.environ.setdefault(k, v)
    optuna = require_optuna()
    from grl_bench.harness.runner import run

    study = optuna.load_study(study_name=name, storage=open_storage(storage), pruner=make_pruner(pruner, warmup))
    reporter = _Reporter(optuna.trial.Trial(study, trial_id))
    results: list[RunResult] = []
    try:
        for c in configs:
            cfg = RunConfig(**c)
            result = existing_result(Path(runs_dir) / f"{cfg.file_stem}.json", cfg) if runs_dir else None
            if result is not None:
                for ev in result.curve:
                    reporter.evaluation(ev.env_steps, ev.normalised_score)
            else:
                result = run(cfg, out_dir=runs_dir, recorder=_probe(reporter))
            reporter.finals.append(run_score(result, score_tail))
            results.append(result)
    except optuna.TrialPruned:
        return {"state": "pruned", "value": None, "results": results, "pid": os.getpid()}
    seeds = len({r.config.seed for r in results})
    finals = np.asarray(reporter.finals).reshape(seeds, -1)
    return {"state": "complete", "value": aggregate(finals), "results": results, "pid": os.getpid()}


class _InProcess:
    """A one-worker "pool" that runs each submitted call at once, in this process."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future[Any]:
        fut: cf.Future[Any] = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 — the driver tells the study the trial failed
            fut.set_exception(exc)
        return fut


@contextmanager
def _executor(executor: str, workers: int, ray_address: str | None) -> Iterator[Callable[..., cf.Future[Any]]]:
    """``submit(fn, *args) -> Future`` of the chosen executor."""
    if executor == "ray":
        with ray_session(workers, ray_address, command="tune") as ray:
            remote = ray.remote(num_cpus=1, max_retries=0)(run_trial)
            yield lambda fn, *args: remote.remote(*args).future()
    elif workers == 1:
        yield _InProcess().submit
    else:
        with local_pool(workers) as pool:
            yield pool.submit


# ---------------------------------------------------------------------- the driver
@contextmanager
def _driver_lock(study_dir: Path) -> Iterator[None]:
    """Hold ``<study>/driver.lock`` (this process id); ValueError when a live process holds it."""
    lock = Path(study_dir) / LOCK_FILE
    if lock.exists():
        try:
            pid = int(lock.read_text().strip() or 0)
            os.kill(pid, 0)
            alive = pid != os.getpid()
        except (ValueError, ProcessLookupError):
            alive = False
        except PermissionError:
            alive = True
        if alive:
            raise ValueError(f"the study in {study_dir} is being run by process {pid}; one tune command drives a "
                             "study at a time (add workers with --workers)")
    lock.write_text(str(os.getpid()))
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


IDENTITY_BEFORE = {"score_tail": 1}
"""The value of an identity field that a study's record predates (the v1 studies have no ``score_tail``)."""


def _settings_record(settings: TuneSettings, space: list[Hyperparameter]) -> dict[str, Any]:
    defaults = flat_view(build(agent_class(settings.agent).Config))
    return {"schema": TUNE_SCHEMA, **dataclasses.asdict(settings),
            "search_space": {h.option: h.search.text() for h in space if h.search is not None},
            "defaults": {h.option: defaults[h.name] for h in space},
            "git_commit": git_commit(), "source_digest": source_digest(), "created": utc_now()}


def open_study(settings: TuneSettings, study_dir: Path, storage: str | None, space: list[Hyperparameter]) -> Any:
    """The study of ``settings`` in ``study_dir``: created, or loaded when it exists with the same
    settings (ValueError naming the first difference, or a change of the code under it)."""
    optuna = require_optuna()
    record = _settings_record(settings, space)
    study = optuna.create_study(study_name=study_name(settings.agent), storage=open_storage(
        storage_spec(study_dir, storage)), direction="maximize", load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=settings.sampler_seed, constant_liar=True),
        pruner=make_pruner(settings.pruner, settings.pruner_warmup))
    old = study.user_attrs.get(SETTINGS_KEY)
    if old is not None:
        for key in (*TuneSettings.IDENTITY, "search_space"):
            mine = list(record[key]) if key == "tasks" else record[key]
            theirs = old.get(key, IDENTITY_BEFORE.get(key))
            if theirs != mine:
                raise ValueError(f"the study in {study_dir} was started with {key}={theirs!r}, not "
                                 f"{mine!r}; resume it with its settings or give another --study-dir")
        if old["source_digest"] != record["source_digest"]:
            raise ValueError(f"the study in {study_dir} ran on other code (source digest {old['source_digest']}, "
                             f"this tree {record['source_digest']}); one study runs on one code: give another "
                             "--study-dir")
        record = {**old, "trials": settings.trials}
    study.set_user_attr(SETTINGS_KEY, record)
    atomic_write_json(Path(study_dir) / STUDY_FILE, {
        **record, "study_name": study.study_name, "storage": _mask(storage) if storage else JOURNAL_FILE})
    return study


def recover_stale(study: Any) -> list[int]:
    """Mark every RUNNING trial (a killed command's: module docstring) FAIL with user attr ``stale``
    and enqueue its parameters again; returns the trials' numbers."""
    optuna = require_optuna()
    stale = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    for t in stale:
        study._storage.set_trial_user_attr(t._trial_id, "stale", True)
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
        study.enqueue_trial(t.params, user_attrs={"retry_of": t.number})
    return [t.number for t in stale]


def finished(study: Any) -> list[Any]:
    """The trials that count toward ``--trials``: COMPLETE, PRUNED, or FAIL by an error (not stale)."""
    optuna = require_optuna()
    S = optuna.trial.TrialState
    return [t for t in study.get_trials(deepcopy=False)
            if t.state in (S.COMPLETE, S.PRUNED) or (t.state == S.FAIL and not t.user_attrs.get("stale"))]


def tune(settings: TuneSettings, study_dir: str | Path, storage: str | None = None, workers: int = 1,
         executor: str = "local", ray_address: str | None = None,
         log: Callable[[str], None] = print) -> Any:
    """Run (or resume) the study of ``settings`` in ``study_dir`` until it has ``settings.trials``
    finished trials; returns the Optuna study. ValueError (one line) for bad settings, before any run."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; valid: {', '.join(EXECUTORS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if executor == "ray" and ray_address:
        check_ray_address(ray_address)
    space = check_settings(settings)
    optuna = require_optuna()
    study_dir = Path(study_dir)
    (study_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    defaults = flat_view(build(agent_class(settings.agent).Config))
    spec = storage_spec(study_dir, storage)
    runs_dir = None if executor == "ray" else str((study_dir / RUNS_DIR).resolve())
    with _driver_lock(study_dir):
        study = open_study(settings, study_dir, storage, space)
        for n in recover_stale(study):
            log(f"tune: trial {n} was cut off by a killed command; marked FAIL (stale), its parameters enqueued again")
        if settings.from_defaults and not study.trials:
            study.enqueue_trial(default_params(space, defaults), user_attrs={"hand_default": True})
        done = len(finished(study))
        log(f"tune: {settings.agent} on {', '.join(settings.tasks)} × {settings.seeds} seed(s), "
            f"{settings.steps} steps per run; {done} of {settings.trials} trials finished, {workers} {executor} "
            f"worker(s) → {study_dir}")
        pending: dict[cf.Future[Any], tuple[Any, list[RunConfig], float]] = {}
        with _executor(executor, workers, ray_address) as submit:
            while True:
                while len(pending) < workers and len(finished(study)) + len(pending) < settings.trials:
                    study.sampler = optuna.samplers.TPESampler(seed=settings.sampler_seed + len(study.trials),
                                                               constant_liar=True)
                    trial = study.ask()
                    configs = settings.run_configs(agent_options(settings.agent, suggest(trial, space, defaults)))
                    trial.set_user_attr("runs", [f"{RUNS_DIR}/{c.file_stem}.json" for c in configs])
                    t0 = time.perf_counter()  # before submit: one worker runs the trial inside it
                    fut = submit(run_trial, spec, study.study_name, trial._trial_id,
                                 [dataclasses.asdict(c) for c in configs], runs_dir, settings.pruner,
                                 settings.pruner_warmup, settings.score_tail)
                    pending[fut] = (trial, configs, t0)
                if not pending:
                    break
                ready, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for fut in ready:
                    trial, configs, t0 = pending.pop(fut)
                    _tell(study, trial, configs, fut, study_dir, time.perf_counter() - t0, log)
    best = study.best_trial if any(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials) else None
    log(f"tune: {len(finished(study))} trials finished"
        + (f"; best {best.value:.3f} (trial {best.number}): {options_text(best.params)}" if best else ""))
    return study


def _tell(study: Any, trial: Any, configs: list[RunConfig], fut: cf.Future[Any], study_dir: Path,
          seconds: float, log: Callable[[str], None]) -> None:
    """Write a finished trial's results the worker did not write, and tell the study its outcome."""
    optuna = require_optuna()
    S = optuna.trial.TrialState
    try:
        outcome = fut.result()
    except BrokenProcessPool:
        raise SystemExit("tune: a worker process died (killed?); rerun the same command to resume") from None
    except Exception as exc:  # noqa: BLE001 — a failing setting is a finished trial, not the end of the study
        trial.set_user_attr("error", f"{type(exc).__name__}: {exc}")
        study.tell(trial, state=S.FAIL)
        log(f"tune: trial {trial.number} FAILED in {seconds:.1f} s ({type(exc).__name__}: {exc})")
        return
    for result in outcome["results"]:
        path = study_dir / RUNS_DIR / f"{result.config.file_stem}.json"
        if existing_result(path, result.config) is None:
            result.write(path)
    trial.set_user_attr("seconds", seconds)
    trial.set_user_attr("worker_pid", outcome["pid"])
    if outcome["state"] == "pruned":
        study.tell(trial, state=S.PRUNED)
        log(f"tune: trial {trial.number} PRUNED after {len(outcome['results'])} of {len(configs)} runs "
            f"in {seconds:.1f} s: {_short(trial.params)}")
    else:
        study.tell(trial, outcome["value"])
        log(f"tune: trial {trial.number} COMPLETE {outcome['value']:.3f} in {seconds:.1f} s: {_short(trial.params)}")


def _short(params: Mapping[str, Any]) -> str:
    """A trial's parameters for a log line (floats to 4 significant digits)."""
    return " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(params.items()))


def options_text(params: Mapping[str, Any]) -> str:
    """``-o k=v`` options of a trial's parameters, as ``grl-bench run`` takes them."""
    from grl_bench.harness.results import option_text

    return " ".join(f"-o {k}={option_text(v)}" for k, v in sorted(params.items()))
