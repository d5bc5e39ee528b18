"""Sweeps as data, the local and Ray executors and resume (issue 5; the CI gate on them: grl_bench.harness.regression).

A *sweep spec* is a JSON file per task family in ``grl_bench/sweeps/`` (``point_mass.json``,
``reacher.json``, ``navigation.json``, ``external.json``) holding suites
(``smoke``/``standard``/``full``), each a grid tasks × agents × seeds × budget × action
repeat. :func:`plan` expands it into :class:`~grl_bench.harness.runner.RunConfig` s. An ``agents``
entry is an agent name or a *variant* ``{"agent": name, "options": {...}}`` (the same agent
with hyperparameter overrides; its results go to ``<out>/<options_tag>/``, and the
leaderboards show it as its own entry, ``name [k=v]``).

Execution rules:

* **One result file per run**, ``<out>/<file_stem>.json``, written atomically by the
  *driver* (workers return the result), so a killed worker never leaves a partial file and
  a cluster needs no shared filesystem.
* **Resume**: a run whose result file exists, validates, has the same config and was made at
  the current agent defaults (:func:`same_defaults`: the agent config it recorded is the one its
  agent and options build now) is never rerun; one made at other defaults is run again; an
  interrupted run (no valid file) continues from its checkpoint (below), or is rerun from scratch
  without one. Stale temporary files of a killed writer are removed at start.
* **Checkpoints** (local executor): every worker saves its run's state to
  ``<out>/<file_stem>.ckpt`` every ``checkpoint_every_s`` seconds (at an episode end,
  grl_bench.harness.checkpoint), so a run killed mid-way (a session's end) continues from there
  when the same sweep is rerun on the same code; the driver deletes it once the result is
  written. The Ray executor's workers may have no shared filesystem, so they do not checkpoint.
* **Local executor**: a process pool (spawn) with one BLAS/OpenMP thread per worker, set
  in the environment before the workers import numpy.
* **Ray executor**: ``ray.init(address=...)`` joins an existing cluster (or starts a local
  instance when no address is given) and runs the same :func:`run_one` as a remote task
  with ``num_cpus=1`` and the same one-thread environment. A given address is checked first
  (:func:`check_ray_address`: a TCP connection within :data:`RAY_CONNECT_TIMEOUT_S` seconds),
  before any run, because Ray itself waits for minutes on an address where nothing listens.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import socket
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from grl_bench import NUMPY_SIMD_OFF
from grl_bench.agent import agent_class, agent_options
from grl_bench.config import build
from grl_bench.harness.checkpoint import CHECKPOINT_SUFFIX, checkpoint_path
from grl_bench.harness.provenance import git_commit, source_digest
from grl_bench.harness.results import (
    RunConfig,
    RunExistsError,
    RunResult,
    agent_config_record,
    check_can_write,
    existing_result,
    load_result,
    option_text,
)
from grl_bench.io import atomic_write_json

SWEEPS_DIR = Path(__file__).parents[1] / "sweeps"
SUITES = ("smoke", "standard", "v4", "axis", "axis_v4", "section7", "full")
"""smoke: CI's regression gate; standard: issue 24's v3 grid (d_a in {2, 8} of every own family,
all five solutions of Ch. 7a, staged_hybrid, sac, random and oracle; its pages are archived in
leaderboards/archive/standard-v3-100k), and on the external family the committed external page's
runs; v4: the committed standard pages since 2026-12-25 (issue 39), the same grid at the calibrated
budgets (point mass 100k env steps, reacher 300k, navigation 30k decisions; the reacher and
navigation with the old budget as their ``low_budget``), and on the external family the next
external page, eight tasks up to d_a 12; axis: every d_a of each own family, for the committed axis
page (run with ``--agents sac <the best field agent of the standard pages>``); axis_v4: the next
axis page, the axis tasks v4 does not run, at v4's budgets; section7: rf_sarsa and the §7 agents on
the standard grid at v4's budgets, a page of their own (issue 24 item 5: too costly per decision for
the standard grid's wall-time budget); full: every id, every agent, 10 seeds (a cluster)."""
EXECUTORS = ("local", "ray")
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                     "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1", "MUJOCO_GL": "egl",
                     "NPY_DISABLE_CPU_FEATURES": NUMPY_SIMD_OFF}
SESSIONS_FILE = "sweep_sessions.json"
"""Per results directory: one record per ``execute`` call that wrote a result (start, last
finished run, workers, executor, commit, runs written and failed), rewritten after every
finished run, so a killed sweep keeps its record up to its last result. The leaderboards
sum its wall times."""


RAY_CONNECT_TIMEOUT_S = 3.0
"""Seconds :func:`check_ray_address` waits for the cluster's address to accept a connection."""


def check_ray_address(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """ValueError naming ``address`` unless something accepts a TCP connection there within
    ``timeout_s`` (``host:port``, ``ray://host:port`` or ``auto``, which Ray resolves itself).

    ``ray.init`` on an address where nothing listens retries for minutes with nothing but its own
    time-out warnings; this check fails in seconds, before any run starts.
    """
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port_text = hostport.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise ValueError(f"--ray-address {address!r} is not host:port (e.g. 127.0.0.1:6379, ray://host:10001, "
                         "or auto for the cluster started on this machine)")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout_s):
            pass
    except OSError as exc:
        reason = (f"no answer within {timeout_s:g} s" if isinstance(exc, TimeoutError)
                  else (exc.strerror or str(exc)).lower())
        raise ValueError(f"--ray-address {address!r}: nothing answers at {host}:{port_text} ({reason}); start "
                         f"the cluster there (ray start --head --port {port_text}) or give "
                         "the address `ray status` prints on its head node") from None


def sweep_families() -> list[str]:
    """Task families that have a sweep spec."""
    return sorted(p.stem for p in SWEEPS_DIR.glob("*.json"))


def load_sweep(family: str) -> dict[str, Any]:
    """The sweep spec of ``family``."""
    path = SWEEPS_DIR / f"{family}.json"
    if not path.exists():
        raise ValueError(f"no sweep spec for family {family!r}; valid: {', '.join(sweep_families())}")
    return json.loads(path.read_text())  # type: ignore[no-any-return]


def low_budgets() -> dict[tuple[str, int], int]:
    """{(task, budget): low budget}: every suite's ``low_budget`` (env steps) for each task it runs at
    its budget, the first suite's where two declare one: the budget an earlier page ran, which a page
    reads from a longer run's curve (issue 39)."""
    out: dict[tuple[str, int], int] = {}
    for fam in sweep_families():
        for suite in load_sweep(fam)["suites"].values():
            if suite.get("low_budget"):
                for task in suite["tasks"]:
                    out.setdefault((task, int(suite["steps"])), int(suite["low_budget"]))
    return out


def _agent_entries(spec: dict[str, Any], agent_filter: list[str] | None) -> list[tuple[str, dict[str, Any]]]:
    """(agent, options) pairs of a suite, optionally restricted to the agent names in ``agent_filter``.

    A spec's ``agents`` list holds agent names (options from the suite's ``agent_options``
    for that name, if any) or *variants*, objects ``{"agent": name, "options": {...}}``: the
    same agent with other hyperparameters, a separate leaderboard entry. A filter keeps
    every entry of the named agents; a name the suite does not list runs with no options.
    """
    entries: list[tuple[str, dict[str, Any]]] = []
    for entry in spec["agents"]:
        if isinstance(entry, str):
            entries.append((entry, agent_options(entry, spec.get("agent_options", {}).get(entry, {}))))
        elif isinstance(entry, dict) and set(entry) <= {"agent", "options"} and isinstance(entry.get("agent"), str):
            entries.append((entry["agent"], agent_options(entry["agent"], entry.get("options", {}))))
        else:
            raise ValueError(f"sweep agent entry {entry!r} is neither an agent name nor "
                             f'{{"agent": name, "options": {{...}}}}')
    if agent_filter is None:
        return entries
    out: list[tuple[str, dict[str, Any]]] = []
    for name in agent_filter:
        listed = [e for e in entries if e[0] == name]
        out += listed or [(name, {})]
    return out


def plan(suite: str, families: Iterable[str] | None = None, tasks: Iterable[str] | None = None,
         agents: Iterable[str] | None = None, seeds: Iterable[int] | None = None,
         steps: int | None = None) -> list[RunConfig]:
    """Expand a suite into run configs, optionally restricted/overridden from the CLI."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; valid: {', '.join(SUITES)}")
    fams = list(families) if families else sweep_families()
    task_filter = set(tasks) if tasks else None
    agent_filter = list(agents) if agents else None
    out: list[RunConfig] = []
    for fam in fams:
        spec = load_sweep(fam)["suites"].get(suite)
        if spec is None:
            continue
        for task in spec["tasks"]:
            if task_filter is not None and task not in task_filter:
                continue
            for agent, options in _agent_entries(spec, agent_filter):
                for seed in (list(seeds) if seeds is not None else spec["seeds"]):
                    budget = steps or spec["steps"]
                    out.append(RunConfig(
                        task=task, agent=agent, seed=int(seed), steps=int(budget),
                        action_repeat=spec.get("action_repeat"),
                        eval_every=min(int(spec.get("eval_every", budget)), int(budget)),
                        eval_episodes=int(spec.get("eval_episodes", 5)),
                        max_eval_steps=spec.get("max_eval_steps"),
                        agent_options=options,
                    ))
    if task_filter:
        known = {c.task for c in out}
        missing = task_filter - known
        if missing:
            raise ValueError(f"tasks {sorted(missing)} are not in suite {suite!r} of {fams}")
    return out


def options_tag(options: dict[str, Any]) -> str:
    """Directory name of a variant's results: its overrides, sorted, ``k=v`` joined by ``+``."""
    return "+".join(f"{k}={option_text(options[k])}" for k in sorted(options))


def result_path(out_dir: Path, cfg: RunConfig) -> Path:
    """Where the result of ``cfg`` is written: ``<out>/<file_stem>.json``, or for a variant
    (hyperparameter overrides) ``<out>/<options_tag>/<file_stem>.json``, a directory per variant."""
    if cfg.agent_options:
        return Path(out_dir) / options_tag(cfg.agent_options) / f"{cfg.file_stem}.json"
    return Path(out_dir) / f"{cfg.file_stem}.json"


def legacy_result_path(out_dir: Path, cfg: RunConfig) -> Path:
    """Where a variant's result was written before file names carried the options digest
    (``<out>/<options_tag>/<run_name>.json``); read as an alias, never written."""
    return result_path(out_dir, cfg).with_name(f"{cfg.run_name}.json")


def done_path(out_dir: Path, cfg: RunConfig) -> Path | None:
    """The file of a valid result of the same run (at its path, or at its legacy path), or None."""
    for p in (result_path(out_dir, cfg), legacy_result_path(out_dir, cfg)):
        if existing_result(p, cfg) is not None:
            return p
    return None


def is_done(out_dir: Path, cfg: RunConfig) -> bool:
    """True when a valid result of the same run exists (:func:`done_path`)."""
    return done_path(out_dir, cfg) is not None


def run_one(cfg_dict: dict[str, Any], checkpoint: str | None = None, checkpoint_every_s: float = 600.0) -> RunResult:
    """Worker body (local pool and Ray): one run, returned — the driver writes it (and deletes
    ``checkpoint``, the run's checkpoint file, if any)."""
    for k, v in SINGLE_THREAD_ENV.items():
        os.environ.setdefault(k, v)
    from grl_bench.harness.runner import run

    return run(RunConfig(**cfg_dict), checkpoint=checkpoint, checkpoint_every_s=checkpoint_every_s)


STALE_CHECKPOINT_TMP_S = 3600.0
"""A checkpoint's temporary file older than this is a killed writer's (another sweep process
sharing the directory may be writing a young one)."""


def _clean_stale_tmp(out_dir: Path) -> None:
    for p in Path(out_dir).rglob(".*.json.*.tmp"):
        p.unlink(missing_ok=True)
    for p in Path(out_dir).rglob(f".*{CHECKPOINT_SUFFIX}.*.tmp"):
        if time.time() - p.stat().st_mtime > STALE_CHECKPOINT_TMP_S:
            p.unlink(missing_ok=True)


Reuse = Callable[[RunResult], str | None]
"""Whether a finished result may stand for its run: None if so, else why not (one line)."""


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, Mapping) else {f"{prefix}{k}": v})
    return out


def same_defaults(result: RunResult) -> str | None:
    """The rule of every sweep: a finished result stands for its run only when the agent config it
    recorded is the one its agent and options build now. Otherwise the defaults changed since it was
    made (a tuned default, a new rule), and the run is made again under the current ones."""
    try:
        config = build(agent_class(result.config.agent).Config, result.config.agent_options)
    except (KeyError, ValueError) as exc:
        return f"its agent and options no longer build ({exc})"
    want, had = _flat(agent_config_record(config)), _flat(result.agent_config)
    changed = sorted(k for k in want.keys() | had.keys() if want.get(k, _MISSING) != had.get(k, _MISSING))
    if not changed:
        return None
    more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
    return f"made at other agent defaults ({', '.join(changed[:3])}{more} differ from the current config)"


_MISSING = object()


def split_done(configs: list[RunConfig], out_dir: Path,
               reuse: Reuse | None = None) -> tuple[list[RunConfig], Counter[str]]:
    """(the configs to run, why finished results were not reused): a config whose valid result of the
    same run is in ``out_dir`` (:func:`done_path`) is skipped, unless ``reuse`` gives a reason not to
    reuse that result — then it is run again and its result replaces the old one."""
    todo: list[RunConfig] = []
    rejected: Counter[str] = Counter()
    for c in configs:
        path = done_path(out_dir, c)
        why = None if path is None or reuse is None else reuse(load_result(path))
        if path is None or why is not None:
            todo.append(c)
        if why is not None:
            rejected[why] += 1
    return todo, rejected


def execute(configs: list[RunConfig], out_dir: str | Path, workers: int = 1, executor: str = "local",
            ray_address: str | None = None, progress: bool = True, overwrite: bool = False,
            checkpoint_every_s: float | None = 600.0, reuse: Reuse | None = None) -> dict[str, int]:
    """Run every config not already done; returns counts of done/skipped/failed runs. Local
    workers checkpoint their runs every ``checkpoint_every_s`` seconds (module docstring; None:
    no checkpoints). A finished result made at other agent defaults is run again
    (:func:`same_defaults`), and ``reuse`` (e.g. grl_bench.harness.regression.gate_reuse) can refuse
    more; each refused result is run again and replaced (:func:`split_done`; a line per reason says
    how many).

    Raises :class:`RunExistsError` before running anything if a run would replace a result of
    another run (e.g. the same suite at another ``--steps``), unless ``overwrite``."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; valid: {', '.join(EXECUTORS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if checkpoint_every_s is not None and checkpoint_every_s < 0:
        raise ValueError(f"checkpoint_every_s must be >= 0, got {checkpoint_every_s}")
    if executor == "ray" and ray_address:
        check_ray_address(ray_address)  # seconds, not Ray's minutes, and before any run
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _clean_stale_tmp(out)
    rule = same_defaults if reuse is None else (lambda r: same_defaults(r) or reuse(r))
    todo, rejected = split_done(configs, out, rule)
    clashes = []
    for c in todo:
        try:
            check_can_write(result_path(out, c), c, overwrite)
        except RunExistsError as exc:
            clashes.append(str(exc))
    if clashes:
        more = f" (and {len(clashes) - 3} more)" if len(clashes) > 3 else ""
        raise RunExistsError(f"{len(clashes)} run(s) would replace results of other runs{more}: "
                             + "; ".join(clashes[:3]))
    skipped = len(configs) - len(todo)
    for why, n in sorted(rejected.items()):
        print(f"bench: {n} finished result(s) in {out} not reused, run again: {why}", flush=True)
    print(f"bench: {len(configs)} runs, {skipped} already done, {len(todo)} to run with {workers} "
          f"{executor} worker(s) → {out}", flush=True)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="sweep", unit="run", dynamic_ncols=True, file=sys.stderr, disable=None)
    counts = {"done": 0, "skipped": skipped, "failed": 0}
    digest = source_digest()
    session = {"start": time.time(), "end": time.time(), "workers": workers, "executor": executor,
               "commit": git_commit(), "runs_written": 0, "runs_failed": 0}

    def finish(cfg: RunConfig, result: RunResult | None, err: BaseException | None) -> None:
        label = cfg.run_name + (f" [{options_tag(cfg.agent_options)}]" if cfg.agent_options else "")
        if result is not None and result.provenance.source_digest != digest:
            # Workers import the tree as it is when they start a run: an edit during the sweep
            # would mix code versions in one leaderboard, so such a result is never written.
            err = RuntimeError(f"the source changed during the sweep (digest {digest} at the start, "
                               f"{result.provenance.source_digest} in this run); not written — commit or "
                               f"undo the edit and rerun to resume")
            result = None
        if result is not None:
            result.write(result_path(out, cfg), overwrite)
            checkpoint_path(result_path(out, cfg)).unlink(missing_ok=True)
            counts["done"] += 1
            norm = result.final.normalised_score
            line = (f"  {label}: score {result.final.mean_score:.3f}"
                    + (f" (normalised {norm:.3f})" if norm is not None else "")
                    + f" in {result.timings.total_s:.1f} s")
        else:
            counts["failed"] += 1
            line = f"  {label}: FAILED ({type(err).__name__}: {err})"
        if bar is not None:
            bar.write(line)
            bar.update(1)
        else:
            print(line, flush=True)
        session.update(end=time.time(), runs_written=counts["done"], runs_failed=counts["failed"])
        if counts["done"]:
            _log_session(out, session)

    if executor == "local":
        _execute_local(todo, workers, finish, out, checkpoint_every_s)
    else:
        _execute_ray(todo, workers, ray_address, finish)
    if bar is not None:
        bar.close()
    return counts


def _log_session(out_dir: Path, session: dict[str, Any]) -> None:
    """Write ``session`` as the last record of ``<out_dir>/sweep_sessions.json`` (replacing its
    own earlier version, matched by start time)."""
    path = Path(out_dir) / SESSIONS_FILE
    records = json.loads(path.read_text()) if path.exists() else []
    records = [r for r in records if r.get("start") != session["start"]] + [dict(session)]
    atomic_write_json(path, records)


def sweep_wall_time(results_dir: Path) -> tuple[float, list[int]] | None:
    """Wall time (s) of the sweep sessions logged in ``results_dir`` that wrote at least one
    result — the length of the union of their [start, last result] intervals, so sessions that
    ran side by side count once — and their distinct worker counts; None when nothing is logged."""
    path = Path(results_dir) / SESSIONS_FILE
    if not path.exists():
        return None
    records = [r for r in json.loads(path.read_text()) if r.get("runs_written", 0) > 0]
    if not records:
        return None
    total, reach = 0.0, -np.inf
    for start, end in sorted((float(r["start"]), float(r["end"])) for r in records):
        if end > reach:
            total += end - max(start, reach)
            reach = end
    return total, sorted({int(r["workers"]) for r in records})


@contextlib.contextmanager
def local_pool(workers: int) -> Iterator[Any]:
    """A process pool of ``workers`` spawned workers with one BLAS/OpenMP thread each (set in the
    environment before they import numpy): the local executor of ``bench`` and ``tune``."""
    import concurrent.futures as cf
    import multiprocessing as mp

    # children are spawned: they read these before importing numpy
    os.environ.update({k: v for k, v in SINGLE_THREAD_ENV.items() if k != "MUJOCO_GL"})
    os.environ.setdefault("MUJOCO_GL", SINGLE_THREAD_ENV["MUJOCO_GL"])
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        yield pool


@contextlib.contextmanager
def ray_session(workers: int, address: str | None, command: str = "bench") -> Iterator[Any]:
    """The ``ray`` module, joined to the cluster at ``address`` (or a local instance of ``workers``
    CPUs) with the one-thread environment, shut down after if started here: the Ray executor of
    ``bench`` and ``tune``. SystemExit with one line when Ray is missing or cannot start."""
    try:
        import ray
    except ImportError:
        raise SystemExit(f"{command}: --executor ray needs ray (pip install 'grl-bench[ray]')") from None
    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"runtime_env": {"env_vars": SINGLE_THREAD_ENV}, "include_dashboard": False,
                                  "log_to_driver": False}
        try:
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=workers, **kwargs)
        except (ConnectionError, RuntimeError, TimeoutError, ValueError) as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            where = f"the Ray cluster at {address!r}" if address else "a local Ray instance"
            raise SystemExit(f"{command}: cannot start or join {where}: {first}") from None
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def _execute_local(todo: list[RunConfig], workers: int, finish: Any, out: Path,
                   checkpoint_every_s: float | None) -> None:
    import concurrent.futures as cf

    with local_pool(workers) as pool:
        def checkpoint_of(c: RunConfig) -> str | None:
            return None if checkpoint_every_s is None else str(checkpoint_path(result_path(out, c)))

        # without a checkpoint file the interval is unused
        futures = {pool.submit(run_one, dataclasses.asdict(c), checkpoint_of(c), checkpoint_every_s or 0.0): c
                   for c in todo}
        for fut in cf.as_completed(futures):
            cfg = futures[fut]
            try:
                finish(cfg, fut.result(), None)
            except cf.process.BrokenProcessPool:
                raise SystemExit("bench: a worker process died (killed?); rerun the same command to resume") from None
            except Exception as exc:  # noqa: BLE001 — one failed run must not stop the sweep
                finish(cfg, None, exc)


def _execute_ray(todo: list[RunConfig], workers: int, address: str | None, finish: Any) -> None:
    with ray_session(workers, address) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_one)
        refs = {remote.remote(dataclasses.asdict(c)): c for c in todo}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            cfg = refs[ready[0]]
            try:
                finish(cfg, ray.get(ready[0]), None)
            except Exception as exc:  # noqa: BLE001
                finish(cfg, None, exc)
