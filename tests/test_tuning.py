"""``grl-bench tune`` (issue 38): search spaces beside the fields, the splits, and a study that resumes.

The studies here are tiny (one task, one seed, a few hundred steps, one evaluation episode), but their
trials are real runs of the runner; only the test of a failing trial replaces the run.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from grl_bench import cli
from grl_bench.agent import agent_class, agent_names, describe_agent, make_agent
from grl_bench.config import AgentConfig, Choice, Range, build, flat_view, param, search_space
from grl_bench.envs import make_env
from grl_bench.harness.results import load_result
from grl_bench.harness.splits import (
    MAX_TUNING_FRACTION,
    check_splits,
    check_tuning_tasks,
    family_tasks,
    split_of,
    split_tasks,
    tuning_page,
    tuning_split,
)

optuna = pytest.importorskip("optuna")

from grl_bench.harness import tuning  # noqa: E402  (after the skip: it needs optuna)
from grl_bench.harness.tuning import TuneSettings, finished, tune  # noqa: E402
from grl_bench.harness.tuning_report import best_options, export, importances, load_study  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
AGENT = "continuous_rf_sarsa"
TASK = "grl_bench/PointMass-d4-v0"
FIELD_AGENTS = ("continuous_rf_sarsa", "rkhs_actor_critic", "learned_embedding", "action_discovery",
                "field_policy_gradient", "staged_hybrid")
"""The five solutions of Ch. 7a and staged_hybrid: the agents the protocol tunes."""


def _settings(trials: int, steps: int = 300) -> TuneSettings:
    return TuneSettings(agent=AGENT, tasks=(TASK,), seeds=1, steps=steps, trials=trials, eval_episodes=1)


def _quiet(line: str) -> None:
    pass


# ----------------------------------------------------------------------------- search spaces
def _corner(cls: type[AgentConfig], end: int) -> dict[str, object]:
    """Every searched option at one end of its space (conditions met where they can be)."""
    space = search_space(cls)
    options = {h.option: (h.search.values[end] if isinstance(h.search, Range) else h.search.values[end])
               for h in space if h.condition is None}
    by_name = {h.name: h for h in space}
    for h in space:
        if h.condition is not None:
            sibling = by_name.get(h.condition[0])
            if sibling is None or options.get(sibling.option) == h.condition[1]:
                options[h.option] = h.search.values[end]
    return options


@pytest.mark.parametrize("name", agent_names())
def test_every_agents_search_space_lies_inside_its_constraints_and_builds(name: str) -> None:
    cls = agent_class(name).Config
    for h in search_space(cls):
        for v in h.search.values:
            assert h.constraint is None or h.constraint.holds(v), f"{name}: {h.name} searches {v!r}: {h.rule}"
            sibling = {} if h.condition is None else {h.condition[0]: h.condition[1]}
            build(cls, {**sibling, h.option: v})  # each end, alone, builds
    for end in (0, -1):
        build(cls, _corner(cls, end))  # and all ends at once (the rules that tie two fields hold)


@pytest.mark.parametrize("name", FIELD_AGENTS)
def test_every_tuned_agent_searches_the_critic_and_its_own_knobs(name: str) -> None:
    options = {h.option for h in search_space(agent_class(name).Config)}
    assert {"tau", "fill_tau", "tau_rule", "noise_variance", "signal_variance", "capacity", "gamma", "gamma_rule",
            "eta"} <= options, name
    own = {"rkhs_actor_critic": {"actor_lr", "max_mean_step"}, "staged_hybrid": {"discovery_start", "actor_start",
           "actor_lr", "temperature"}, "field_policy_gradient": {"pg_lr", "temperature"}}
    assert own.get(name, set()) <= options, name


@pytest.mark.parametrize(("declaration", "message"), [
    ("x: float = param(0.5, gt=0, search=Range(0.0, 1.0))", "0.0 breaks the declared rule x > 0"),
    ("x: float = param(0.5, le=1.0, search=Range(0.1, 2.0, log=True))", "2.0 breaks the declared rule x <= 1.0"),
    ("x: int = param(2, ge=1, search=Range(1, 4))", "an int field needs Range(..., integer=True)"),
    ("x: float = param(2.0, search=Range(1, 4, integer=True))", "an integer Range on a float field"),
    ("x: str = param('a', choices=('a', 'b'), search=Choice(('a', 'c')))", "'c' breaks the declared rule"),
    ("x: str = param('a', choices=('a', 'b'), search=Range(0.0, 1.0))", "declare a Choice"),
    ("x: float = param(0.5, search=Range(0.1, 0.9, when=('y', 1)))", "names 'y', which is not another field"),
])
def test_a_bad_search_declaration_raises_when_the_class_is_defined(declaration: str, message: str) -> None:
    source = f"@dataclasses.dataclass(frozen=True)\nclass Bad(AgentConfig):\n    {declaration}\n"
    with pytest.raises(ValueError, match="search space .* of Bad.x: ") as exc:
        exec(source, {"dataclasses": dataclasses, "AgentConfig": AgentConfig, "param": param, "Range": Range,
                      "Choice": Choice})
    assert message in str(exc.value)


@pytest.mark.parametrize("bad", [lambda: Range(1.0, 1.0), lambda: Range(0.0, 1.0, log=True),
                                 lambda: Range(0.5, 2, integer=True), lambda: Choice((1,)), lambda: Choice((1, 1))])
def test_a_malformed_range_or_choice_is_refused(bad: object) -> None:
    with pytest.raises(ValueError, match="search"):
        bad()  # type: ignore[operator]


def test_describe_shows_the_search_space(capsys: pytest.CaptureFixture[str]) -> None:
    rows = {h["name"]: h for h in describe_agent("staged_hybrid")["hyperparameters"]}
    assert rows["critic.tau"]["search"] == "0.3..0.95 if tau_rule='fixed'"
    assert rows["critic.capacity"]["search"] == "{1000, 3000}"
    assert rows["actor.actor_lr"]["search"] == "log 0.0003..0.01"
    assert rows["critic.n_step"]["search"] is None
    assert cli.main(["describe", "staged_hybrid"]) == 0
    out = capsys.readouterr().out
    assert "search space" in out.splitlines()[next(i for i, x in enumerate(out.splitlines())
                                                    if x.startswith("hyperparameter"))]
    line = next(x for x in out.splitlines() if x.startswith("critic.noise_variance "))
    assert "log 0.1..2.0" in line and "grl-bench tune staged_hybrid samples" in out


# ----------------------------------------------------------------------------- splits
def test_the_splits_keep_their_rules() -> None:
    check_splits()
    tuning, test = split_tasks("tuning"), split_tasks("test")
    everything = {t for fam in tuning_split() for t in family_tasks(fam)}
    assert set(tuning) | set(test) == everything and not set(tuning) & set(test)
    assert len(tuning) <= MAX_TUNING_FRACTION * len(everything)
    assert all(tuning_split()[fam] for fam in ("navigation", "point_mass", "reacher", "external"))
    assert split_of(TASK) == "tuning" and split_of("grl_bench/PointMass-d2-v0") == "test"
    specs = [json.loads((ROOT / "grl_bench" / "sweeps" / f"{fam}.json").read_text()) for fam in tuning_split()]
    standard = {t for spec in specs for t in spec["suites"].get("standard", {}).get("tasks", [])}
    assert standard <= set(test), "the standard pages are judged on tasks no study saw"


def test_tune_refuses_a_test_split_task_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match="in the test split"):
        check_tuning_tasks(["grl_bench/PointMass-d2-v0"])
    args = ["tune", AGENT, "--trials", "1", "--steps", "100", "--study-dir", str(tmp_path / "s")]
    assert cli.main([*args, "--tasks", "grl_bench/PointMass-d2-v0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'grl_bench/PointMass-d2-v0' is in the test split" in err
    assert all(t in err for t in split_tasks("tuning")), "names the valid tuning tasks"
    assert cli.main([*args, "--split", "test"]) == 2
    assert "tune reads only the tuning split" in capsys.readouterr().err
    assert cli.main(["tune", "sac", "--trials", "1", "--steps", "100", "--study-dir", str(tmp_path / "s")]) == 2
    assert "declares no search space" in capsys.readouterr().err
    assert not (tmp_path / "s" / tuning.JOURNAL_FILE).exists(), "refused before a study is made"
    bad = ["tune", AGENT, "--trials", "1", "--steps", "100", "--score-tail", "0", "--study-dir", str(tmp_path / "t")]
    assert cli.main(bad) == 2 and "score_tail must be >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "t").exists(), "a bad setting makes no study directory"


# ----------------------------------------------------------------------------- the objective and pruning
def test_the_objective_is_the_iqm_from_four_scores_and_the_mean_below() -> None:
    assert tuning.aggregate([[0.0, 1.0, 2.0]]) == pytest.approx(1.0)
    assert tuning.aggregate([[0.0, 10.0], [1.0, 2.0]]) == pytest.approx(1.5), "IQM: the middle two of four"


def test_a_runs_score_is_its_final_or_the_mean_of_its_last_evaluations() -> None:
    result = load_result(next((ROOT / "leaderboards" / "results" / "standard").glob("*__rkhs_actor_critic__s0.json")))
    curve = [ev.normalised_score for ev in result.curve]
    assert len(curve) >= 3
    assert tuning.run_score(result) == result.final.normalised_score == curve[-1]
    assert tuning.run_score(result, 2) == pytest.approx(np.mean(curve[-2:]))
    assert tuning.run_score(result, 1000) == pytest.approx(np.mean(curve)), "fewer evaluations: all of them"
    with pytest.raises(ValueError, match="tail must be >= 1"):
        tuning.run_score(result, 0)
    with pytest.raises(ValueError, match="score_tail must be >= 1, got 0"):
        dataclasses.replace(_settings(trials=1), score_tail=0)


def test_a_study_scores_its_runs_by_its_tail_and_resumes_only_with_it(tmp_path: Path) -> None:
    """The objective of a score_tail = 2 study is its runs' last-two means; resuming with another tail is
    refused by name, and a record that predates score_tail resumes as 1."""
    settings = dataclasses.replace(_settings(trials=1), eval_every=100, score_tail=2)
    study = tune(settings, tmp_path / "s", log=_quiet)
    (trial,) = study.trials
    runs = [load_result(tmp_path / "s" / r) for r in trial.user_attrs["runs"]]
    assert trial.value == pytest.approx(tuning.aggregate([[tuning.run_score(r, 2) for r in runs]]))
    assert trial.value != pytest.approx(tuning.aggregate([[r.final.normalised_score for r in runs]]))
    with pytest.raises(ValueError, match="score_tail=2"):
        tune(dataclasses.replace(settings, score_tail=1, trials=2), tmp_path / "s", log=_quiet)
    old = tune(_settings(trials=1), tmp_path / "v1", log=_quiet)
    record = dict(old.user_attrs[tuning.SETTINGS_KEY])
    record.pop("score_tail")
    old.set_user_attr(tuning.SETTINGS_KEY, record)
    assert len(tune(_settings(trials=1), tmp_path / "v1", log=_quiet).trials) == 1


def test_the_reporter_reports_the_running_mean_and_prunes_when_told() -> None:
    class FakeTrial:
        def __init__(self) -> None:
            self.reports: list[tuple[float, int]] = []

        def report(self, value: float, step: int) -> None:
            self.reports.append((value, step))

        def should_prune(self) -> bool:
            return len(self.reports) >= 3

    trial = FakeTrial()
    r = tuning._Reporter(trial)
    r.evaluation(0, 0.9)  # the untrained agent's evaluation is not reported
    r.evaluation(100, 0.2)
    r.finals.append(0.4)
    r.evaluation(100, 0.6)
    with pytest.raises(optuna.TrialPruned):
        r.evaluation(200, 0.8)
    assert trial.reports == [(0.2, 1), (pytest.approx(0.5), 2), (pytest.approx(0.6), 3)]


def test_a_failing_setting_is_a_finished_failed_trial(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from grl_bench.harness import runner

    def broken(*args: object, **kwargs: object) -> None:
        raise FloatingPointError("the field diverged")

    monkeypatch.setattr(runner, "run", broken)
    study = tune(_settings(trials=2), tmp_path / "s", log=_quiet)
    assert [t.state.name for t in study.trials] == ["FAIL", "FAIL"] and len(finished(study)) == 2
    assert study.trials[0].user_attrs["error"] == "FloatingPointError: the field diverged"
    with pytest.raises(ValueError, match="no complete trial"):
        best_options(study)


def test_importances_say_why_there_are_none_with_too_few_trials() -> None:
    study = optuna.create_study(direction="maximize")
    study.enqueue_trial({"x": 0.5})
    study.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=1)
    assert importances(study) == "too few complete trials (1) for parameter importances; need 2"


def test_a_trial_cut_off_before_all_its_parameters_were_drawn_keeps_those_it_had(tmp_path: Path) -> None:
    study = optuna.create_study(storage=tuning.open_storage(str(tmp_path / "journal.log")), direction="maximize")
    cut = study.ask()
    x = cut.suggest_float("x", 0.0, 1.0)  # killed here, before "y"
    assert tuning.recover_stale(study) == [0]
    retry = study.ask()
    assert retry.suggest_float("x", 0.0, 1.0) == x and retry.user_attrs == {"retry_of": 0}
    retry.suggest_float("y", 0.0, 1.0)  # drawn afresh
    study.tell(retry, 1.0)
    assert [t.state.name for t in study.trials] == ["FAIL", "COMPLETE"] and len(finished(study)) == 1


# ----------------------------------------------------------------------------- real studies
def _wait_for(study_dir: Path, predicate: object, timeout: float = 60.0) -> None:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if (study_dir / tuning.STUDY_FILE).is_file():
            try:
                if predicate(load_study(study_dir).trials):  # type: ignore[operator]
                    return
            except (KeyError, ValueError):  # the study is being created
                pass
        time.sleep(0.2)
    raise TimeoutError(f"the study in {study_dir} did not get there in {timeout} s")


def test_a_killed_study_resumes_and_ends_with_exactly_its_planned_trials(tmp_path: Path) -> None:
    study_dir = tmp_path / "study"
    # the command is killed (SIGKILL, with its workers) as soon as trial 1 runs after trial 0 COMPLETE
    proc = subprocess.Popen([sys.executable, "-m", "grl_bench.cli", "tune", AGENT, "--tasks", TASK, "--trials", "2",
                             "--steps", "1200", "--seeds", "1", "--eval-episodes", "1", "--no-default-trial",
                             "--study-dir", str(study_dir)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        _wait_for(study_dir, lambda ts: len(ts) == 2 and ts[0].state.name == "COMPLETE" and ts[1].state.name ==
                  "RUNNING" and "runs" in ts[1].user_attrs)  # mid-trial: its parameters drawn, its run started
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    first = load_study(study_dir).trials[0]
    first_file = study_dir / first.user_attrs["runs"][0]
    stamp = first_file.stat().st_mtime_ns
    cut = load_study(study_dir).trials[1]

    study = tune(TuneSettings(agent=AGENT, tasks=(TASK,), seeds=1, steps=1200, trials=2, eval_episodes=1,
                              from_defaults=False), study_dir, log=_quiet)
    states = [t.state.name for t in study.trials]
    assert states == ["COMPLETE", "FAIL", "COMPLETE"] and len(finished(study)) == 2, states
    assert study.trials[1].user_attrs["stale"] and study.trials[2].user_attrs["retry_of"] == 1
    assert study.trials[2].params == cut.params, "the cut-off trial's parameters are run again"
    assert first_file.stat().st_mtime_ns == stamp, "the finished trial is neither lost nor run again"
    assert len(list((study_dir / "runs").glob("*.json"))) == 2

    # the best trial's setting builds, and it is the setting its run used
    best = best_options(study)
    best_trial = max((t for t in study.trials if t.state.name == "COMPLETE"), key=lambda t: t.value)
    cls = agent_class(AGENT).Config
    config = cls.build(**best)
    result = load_result(study_dir / best_trial.user_attrs["runs"][0])
    assert result.agent_config == json.loads(json.dumps(dataclasses.asdict(config)))
    assert flat_view(config) != flat_view(cls()), "the tuned setting is not the defaults"
    assert result.provenance.git_commit and result.config.agent_options

    # a second command on the same study with other settings is refused, naming the setting
    with pytest.raises(ValueError, match="was started with steps=1200, not 600"):
        tune(TuneSettings(agent=AGENT, tasks=(TASK,), seeds=1, steps=600, trials=3, eval_episodes=1,
                          from_defaults=False), study_dir, log=_quiet)

    # the page
    out = tmp_path / "page"
    names = {p.name for p in export(study_dir, out)}
    assert {"trials.csv", "best_so_far.csv", "best_so_far.png", "importances.md", "best.md", "summary.json",
            "journal.log"} <= names
    rows = (out / "trials.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[2].split(",")[1:5] == ["FAIL", "", "", "1"]
    assert "-o " in (out / "best.md").read_text()
    from grl_bench.harness.splits import tuned_on

    assert tuned_on(AGENT, tmp_path) == [] and tuned_on("page", tmp_path) == [TASK]
    assert cli.main(["tune-report", str(study_dir), "--best"]) == 0


@pytest.mark.parametrize("name", FIELD_AGENTS)
def test_the_hand_default_trial_builds_the_agents_defaults(name: str) -> None:
    cls = agent_class(name).Config
    space = search_space(cls)
    params = tuning.default_params(space, flat_view(build(cls)))
    assert params and set(params) <= {h.option for h in space}
    assert flat_view(cls.build(**params)) == flat_view(cls()), "trial 0 is exactly the hand defaults"


def test_only_an_agent_with_a_tuning_page_claims_tuned_defaults() -> None:
    claims = {n: agent_class(n).Config.tuned_by for n in agent_names()}
    assert {n for n, t in claims.items() if t} == {n for n in agent_names() if tuning_page(n) is not None}
    assert all(t == f"leaderboards/tuning/{n}" for n, t in claims.items() if t)


@pytest.mark.parametrize("name", FIELD_AGENTS)
def test_a_tuned_default_is_the_best_trial_of_its_committed_study_and_builds(name: str) -> None:
    """The searched defaults an agent's config declares are its committed study's best trial (floats
    to the 4 significant digits the config writes), every other searched knob keeps its hand default,
    and the agent builds and acts; an agent without a tuning page claims none."""
    cls = agent_class(name).Config
    page = tuning_page(name)
    if page is None:
        assert cls.tuned_by is None, f"{name}'s config cites {cls.tuned_by}, which has no summary.json"
        return
    assert cls.tuned_by == f"leaderboards/tuning/{name}" and page["settings"]["agent"] == name
    best, hand = page["best"]["params"], page["settings"]["defaults"]
    view = flat_view(cls())
    for h in search_space(cls):
        want = best.get(h.option, hand[h.option])
        got = view[h.name]
        if isinstance(want, float):
            assert got == pytest.approx(want, rel=5e-4), f"{name} {h.name}: {got} is not the study's {want}"
        else:
            assert got == want, f"{name} {h.name}: {got!r} is not the study's {want!r}"
    env = make_env(TASK)
    agent = make_agent(name, env, seed=0)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(agent.act(obs).astype(env.action_space.dtype))


def test_a_new_study_starts_with_the_hand_defaults(tmp_path: Path) -> None:
    study = tune(_settings(trials=2), tmp_path / "s", log=_quiet)
    first, second = study.trials
    assert first.user_attrs["hand_default"] and "hand_default" not in second.user_attrs
    cls = agent_class(AGENT).Config
    assert flat_view(cls.build(**first.params)) == flat_view(cls())
    assert second.params != first.params
    out = tmp_path / "page"
    export(tmp_path / "s", out)
    assert f"The hand defaults (trial 0): {first.value:.3f}." in (out / "best.md").read_text()
    compute = json.loads((out / "summary.json").read_text())["compute"]
    seconds = sum(t.user_attrs["seconds"] for t in study.trials)
    assert compute["trials_timed"] == 2 and compute["trial_seconds"] == pytest.approx(seconds)
    assert 0 < compute["span_seconds"] and f"{seconds / 3600:.2f} h of trial wall time" in (out / "best.md").read_text()


def test_two_workers_on_one_study_run_disjoint_trials(tmp_path: Path) -> None:
    study = tune(_settings(trials=2), tmp_path / "s", workers=2, log=_quiet)
    trials = study.trials
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    pids = {t.user_attrs["worker_pid"] for t in trials}
    assert len(pids) == 2 and os.getpid() not in pids, "each trial ran in a worker process of its own"
    runs = [set(t.user_attrs["runs"]) for t in trials]
    assert not runs[0] & runs[1] and trials[0].params != trials[1].params
    assert all((tmp_path / "s" / r).is_file() for rs in runs for r in rs)


def test_one_command_drives_a_study_at_a_time(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / "s" / tuning.LOCK_FILE).write_text(str(holder.pid))
        with pytest.raises(ValueError, match=f"is being run by process {holder.pid}"):
            tune(_settings(trials=1), tmp_path / "s", log=_quiet)
    finally:
        holder.kill()
        holder.wait()


def test_the_ray_executor_gives_the_local_executors_trials(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    local = tune(_settings(trials=2), tmp_path / "local", log=_quiet)
    ray = tune(_settings(trials=2), tmp_path / "ray", workers=2, executor="ray", log=_quiet)
    assert [(t.params, t.value) for t in ray.trials] == [(t.params, t.value) for t in local.trials]
    assert len(list((tmp_path / "ray" / "runs").glob("*.json"))) == 2, "the driver wrote the Ray workers' results"


def test_the_pruner_judges_no_trial_before_it_has_seen_every_task_once() -> None:
    settings = TuneSettings(agent=AGENT, tasks=(TASK, "grl_bench/Reacher-3link-v0"), seeds=2, steps=1000, trials=5,
                            eval_every=300)
    assert settings.pruner_warmup == 4 + 4, "seed 0's reports: 300, 600, 900 and the end, on each task"
    study = optuna.create_study(direction="maximize", pruner=tuning.make_pruner("median", settings.pruner_warmup))
    for _ in range(5):  # five finished trials that score 1 at every report
        t = study.ask()
        for step in range(1, 17):
            t.report(1.0, step)
        study.tell(t, 1.0)
    low = study.ask()
    for step in range(1, settings.pruner_warmup):
        low.report(0.0, step)
        assert not low.should_prune(), f"pruned at report {step}, inside seed 0's pass"
    low.report(0.0, settings.pruner_warmup)
    assert low.should_prune(), "a trial below the median is pruned once it has seen every task"


# ----------------------------------------------------------------------------- the test split
def test_tuned_vs_hand_restores_the_hand_defaults_and_compares_runs_of_one_code(tmp_path: Path) -> None:
    """benchmarks/tuned_vs_hand.py: its -o options give back the page's hand defaults; it runs only
    test-split tasks; it compares each task over its own seeds, counts what is not finished, and
    refuses runs of other code."""
    from bench_scripts import load_script

    from grl_bench.harness.bench import execute, result_path

    script = load_script("tuned_vs_hand")
    agent = "staged_hybrid"
    cls, page = agent_class(agent).Config, tuning_page(agent)
    assert page is not None
    view = flat_view(cls.build(**script.hand_options(agent)))
    assert all(view[h.name] == page["settings"]["defaults"][h.option] for h in search_space(cls))
    with pytest.raises(ValueError, match="has no tuning page"):
        script.hand_options("rf_sarsa")
    tuned, hand = script.split_runs([agent], ["point_mass"], seeds=[0, 1], steps=300)
    assert tuned and all(split_of(c.task) == "test" and not c.agent_options for c in tuned)
    assert [dataclasses.replace(h, agent_options={}) for h in hand] == tuned
    # two tasks with 2 and 1 seeds (as the own and the external families have 3 and 5)
    keep = [i for i, c in enumerate(tuned) if not (c.task == tuned[-1].task and c.seed == 1)]
    quick = {"eval_episodes": 1, "max_eval_steps": 50}
    tuned, hand = ([dataclasses.replace(side[i], **quick) for i in keep] for side in (tuned, hand))
    execute(tuned, tmp_path / "tuned", progress=False)
    execute(hand, tmp_path / "hand", progress=False)
    (entry,) = script.compare(tuned, hand, tmp_path / "tuned", tmp_path / "hand")
    assert entry["tasks"] == list(dict.fromkeys(c.task for c in tuned)) and entry["missing"] == 0
    assert [n for _, _, _, n, _ in entry["per_task"]] == [2, 1]
    assert entry["p"] == pytest.approx(np.mean([pt for *_, pt in entry["per_task"]]))
    text = script.page([entry], "cmd", standard=False)
    assert "**not** suite standard's" in text and f"| {agent} | 2 | {entry['p']:.3f} |" in text
    first = hand[0]
    result_path(tmp_path / "hand", first).unlink()
    (entry,) = script.compare(tuned, hand, tmp_path / "tuned", tmp_path / "hand")
    assert first.task not in entry["tasks"] and entry["missing"] == 1
    hand_file = result_path(tmp_path / "hand", hand[-1])
    data = json.loads(hand_file.read_text())
    data["source_digest"] = "0123456789abcdef"
    hand_file.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="2 different source digests"):
        script.compare(tuned, hand, tmp_path / "tuned", tmp_path / "hand")
    script.check_same_code(tuned, tmp_path / "tuned")
    with pytest.raises(ValueError, match="holds runs made by other code .*0123456789abcdef"):
        script.check_same_code(hand, tmp_path / "hand")


def test_the_committed_own_test_split_page_is_the_scripts_report_of_the_committed_runs() -> None:
    """leaderboards/tuning/tuned_vs_hand_own.md (issue 38's test on the own families) is what
    benchmarks/tuned_vs_hand.py reports from the committed runs: the v4 standard grid (tuned) and
    leaderboards/tuning/hand/ (hand), every planned run of both sides present. Only the header's
    commit, date and command lines may differ (they name where and when it was written)."""
    from bench_scripts import load_script

    script = load_script("tuned_vs_hand")
    leaderboards = ROOT / "leaderboards"
    tuned, hand = script.split_runs(script.tuned_agents(), ["navigation", "point_mass", "reacher"], suite="v4")
    entries = script.compare(tuned, hand, leaderboards / "results" / "standard", leaderboards / "tuning" / "hand")
    assert [e["missing"] for e in entries] == [0] * len(entries) and len(entries) == 6
    want = script.page(entries, "cmd", standard=True, suite="v4").splitlines()
    got = (leaderboards / "tuning" / "tuned_vs_hand_own.md").read_text().splitlines()
    header = {2, 3, 4}
    assert len(got) == len(want)
    assert [g for i, g in enumerate(got) if i not in header] == [w for i, w in enumerate(want) if i not in header]


def test_tuned_vs_hand_judges_a_family_on_its_suites_agents_and_reads_several_folders(tmp_path: Path) -> None:
    """The external page runs three of the six tuned agents, so only they are judged on its tasks;
    with --report each side may name several folders (own and external runs live apart), and a run
    split over two folders is read as from one; running into several folders is refused."""
    import shutil

    from bench_scripts import load_script

    script = load_script("tuned_vs_hand")
    tuned, _ = script.split_runs(script.tuned_agents(), ["external"], suite="v4")
    listed = set(json.loads((ROOT / "grl_bench" / "sweeps" / "external.json").read_text())["suites"]["v4"]["agents"])
    assert tuned and {c.agent for c in tuned} == listed & set(script.tuned_agents())
    assert {c.agent for c in tuned} == {"staged_hybrid", "rkhs_actor_critic", "field_policy_gradient"}
    leaderboards = ROOT / "leaderboards"
    tuned, hand = script.split_runs(["rkhs_actor_critic"], ["point_mass"], suite="v4")
    one = script.compare(tuned, hand, leaderboards / "results" / "standard", leaderboards / "tuning" / "hand")
    halves = [tmp_path / "a", tmp_path / "b"]
    for i, c in enumerate(hand):
        src = script.done_path(leaderboards / "tuning" / "hand", c)
        dst = halves[i % 2] / src.relative_to(leaderboards / "tuning" / "hand")
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, dst)
    assert script.compare(tuned, hand, [leaderboards / "results" / "standard"], halves) == one
    assert one[0]["missing"] == 0
    (entry,) = script.compare(tuned, hand, leaderboards / "results" / "standard", halves[:1])
    assert entry["missing"] == len(hand) // 2 and entry["tasks"] == []
    with pytest.raises(SystemExit, match="need --report"):
        script.main(["--suite", "v4", "--families", "point_mass", "--agents", "rkhs_actor_critic",
                     "--tuned", str(tmp_path / "t"), "--hand", *map(str, halves)])
