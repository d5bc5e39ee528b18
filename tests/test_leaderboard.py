"""Leaderboard pages and plots from a fixed set of synthetic (schema-valid) result files."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from grl_bench.harness import leaderboard, scoring, splits
from grl_bench.harness.leaderboard import fmt
from grl_bench.harness.runner import RESULT_SCHEMA, load_result
from grl_bench.io import atomic_write_json

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PROVENANCE = {
    "commit": "feedc0de" * 5,
    "suite": "grl-bench 0.1.0",
    "command": "grl-bench leaderboard --results RESULTS --out OUT",
    "date": "2026-01-02T03:04:05+00:00",
    "machine": "test-machine x86_64",
    "versions": {"python": "3.11", "numpy": "2.0"},
}
D2, D4 = "grl_bench/PointMass-d2-v0", "grl_bench/PointMass-d4-v0"
REACHER, EXT = "grl_bench/Reacher-2link-v0", "dm_control/reacher-easy-v0"
TASKS = {D2: ("point_mass", 2), D4: ("point_mass", 4), REACHER: ("reacher", 2), EXT: ("external", 2)}

# (task, agent) -> [(seed, final normalised score, final return)]
RUNS: dict[tuple[str, str], list[tuple[int, float | None, float]]] = {
    (D2, "rf_sarsa"): [(0, 0.2, 100.0), (1, 0.4, 200.0), (2, 0.6, 300.0)],
    (D2, "random"): [(0, 0.0, 20.0), (1, 0.05, 25.0), (2, -0.05, 15.0)],
    (D2, "continuous_rf_sarsa"): [(0, 0.1, 90.0), (1, 0.9, 900.0), (2, 0.2, 180.0), (3, 0.4, 360.0)],
    (D4, "rf_sarsa"): [(0, 0.1, 50.0), (1, 0.2, 60.0), (2, 0.3, 70.0)],
    (D4, "random"): [(0, 0.0, 10.0), (1, 0.0, 12.0), (2, 0.0, 14.0)],
    (REACHER, "rf_sarsa"): [(0, None, 40.0), (1, None, 60.0)],
    (EXT, "random"): [(0, -0.02, 30.0), (1, 0.01, 57.0)],
    (EXT, "continuous_rf_sarsa"): [(0, 0.05, 95.0), (1, 0.15, 190.0)],
}


def make_result(task: str, agent: str, seed: int, norm: float | None, ret: float, steps: int = 1000,
                commit: str = "abc1234") -> dict:
    """A result dict with the keys and shapes that runner.run writes."""
    family, d_a = TASKS[task]
    repeat = 4

    def point(env_steps: int, score: float, n: float | None) -> dict:
        return {"env_steps": env_steps, "decisions": env_steps // repeat, "eval_returns": [score],
                "eval_scores": [score], "eval_successes": [0.0], "mean_score": score, "normalised_score": n,
                "particles": env_steps // 100}

    half = None if norm is None else norm / 2
    curve = [point(0, 0.0, None if norm is None else 0.0), point(steps // 2, ret / 2, half), point(steps, ret, norm)]
    return {
        "schema": RESULT_SCHEMA,
        "run_name": f"{task.replace('/', '_')}__{agent}__s{seed}",
        "config": {"task": task, "agent": agent, "seed": seed, "steps": steps, "action_repeat": repeat,
                   "eval_every": steps // 2, "eval_episodes": 1, "max_eval_steps": None, "agent_options": {}},
        "agent_config": {},
        "task": {"id": task, "family": family, "action_dim": d_a, "score": "return"},
        "seed": seed,
        "versions": {"python": "3.11.7", "numpy": "2.4.6", "grl-bench": "0.1.0"},
        "git_commit": commit,
        "machine": {"platform": "Linux-test", "processor": "x86_64", "python": "3.11.7"},
        "date": f"2026-01-01T00:00:0{seed}+00:00",
        "curve": curve,
        "train_returns": [ret],
        "td_error_abs_mean": None,
        "env_steps": steps,
        "decisions": steps // repeat,
        "episodes": 1,
        "particles": 10 * (seed + 1),
        "final": {"mean_score": ret, "normalised_score": norm, "mean_return": ret},
        "timings": {"total_s": 2.0 + seed, "env_s": 1.0, "act_s": 0.5, "update_s": 0.5, "eval_s": 0.1,
                    "per_env_step_us": 100.0 * (seed + 1), "per_decision_ms": 1.0},
    }


def write_results(root: Path) -> None:
    for (task, agent), seeds in RUNS.items():
        for seed, norm, ret in seeds:
            sub = root / ("nested/deeper" if task == EXT else "")  # also a nested directory
            result = make_result(task, agent, seed, norm, ret, commit="abc1234" if seed < 2 else "def5678")
            atomic_write_json(sub / f"{result['run_name']}.json", result)


BAD_FILES = {
    "corrupt.json": b'{"schema": "grl-bench/run/v1", "config": {',  # truncated: invalid JSON
    "foreign.json": b'{"name": "some other tool", "version": 3}\n',
    "nested/lacks_task.json": json.dumps({"schema": RESULT_SCHEMA, "config": {}, "curve": [], "final": {},
                                          "timings": {}, "env_steps": 1}).encode(),
}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory: pytest.TempPathFactory) -> dict:
    base = tmp_path_factory.mktemp("lb")
    results, out = base / "results", base / "out"
    write_results(results)
    for name, data in BAD_FILES.items():
        (results / name).parent.mkdir(parents=True, exist_ok=True)
        (results / name).write_bytes(data)
    paths = leaderboard.render_leaderboards(results, out, PROVENANCE)
    return {"results": results, "out": out, "paths": paths}


def table_after(text: str, heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after ``heading``."""
    lines = text.splitlines()
    start = lines.index(heading)
    rows, in_table = [], False
    for line in lines[start + 1:]:
        if line.startswith("|"):
            in_table = True
            rows.append([c.strip() for c in line.strip("|").split(" | ")])
        elif in_table:
            break
    return rows


def results_rows(page: Path) -> dict[tuple[str, str], dict[str, str]]:
    header, _, *rows = table_after(page.read_text(), "## Results")
    return {(r[0], r[2]): dict(zip(header, r, strict=True)) for r in rows}


# ----------------------------------------------------------------------------- collect
def test_synthetic_results_are_valid_for_the_runner() -> None:
    result = make_result(D2, "rf_sarsa", 0, 0.2, 100.0)
    assert leaderboard.parse_run(result).normalised == 0.2


def test_collect_reports_and_skips_bad_files_without_touching_them(tmp_path: Path) -> None:
    write_results(tmp_path)
    for name, data in BAD_FILES.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    runs, problems = leaderboard.collect_results(tmp_path)
    assert len(runs) == sum(len(v) for v in RUNS.values())
    assert len(problems) == len(BAD_FILES)
    by_file = {Path(p.split(": ", 1)[0]).name: p for p in problems}
    assert "not a readable JSON result" in by_file["corrupt.json"]
    assert "not a grl-bench result" in by_file["foreign.json"]
    assert "task" in by_file["lacks_task.json"]
    for name, data in BAD_FILES.items():
        assert (tmp_path / name).read_bytes() == data


def test_collect_skips_duplicate_seed_and_missing_dir(tmp_path: Path) -> None:
    write_results(tmp_path)
    original = tmp_path / "grl_bench_PointMass-d2-v0__rf_sarsa__s0.json"
    (tmp_path / "copy").mkdir()
    shutil.copy(original, tmp_path / "copy" / original.name)
    runs, problems = leaderboard.collect_results(tmp_path)
    assert len(runs) == sum(len(v) for v in RUNS.values())
    assert len(problems) == 1 and "duplicate of" in problems[0]
    missing = tmp_path / "nope"
    assert leaderboard.collect_results(missing) == ([], [f"{missing}: results directory does not exist"])


def test_real_runner_output_is_accepted(tmp_path: Path) -> None:
    from grl_bench.harness.runner import RunConfig, run

    run(RunConfig(task=D2, agent="random", seed=0, steps=64, eval_every=32, eval_episodes=1, max_eval_steps=50),
        out_dir=tmp_path)
    runs, problems = leaderboard.collect_results(tmp_path)
    assert problems == [] and len(runs) == 1
    parsed = runs[0]
    assert parsed.task == D2 and parsed.agent == "random" and parsed.env_steps == 64 and len(parsed.curve) == 3
    assert load_result(parsed.path).run_name == parsed.path.rsplit("/", 1)[-1].removesuffix(".json")


# ----------------------------------------------------------------------------- pages
def test_pages_and_plots_are_written(rendered: dict) -> None:
    out, paths = rendered["out"], rendered["paths"]
    names = {p.relative_to(out).as_posix() for p in paths}
    assert {"summary.md", "point_mass.md", "reacher.md", "external.md"} <= names
    expected_plots = {"plots/action_dim.png", "plots/point_mass__action_dim.png", "plots/reacher__action_dim.png",
                      "plots/external__action_dim.png"}
    for task in TASKS:
        slug = task.replace("/", "_")
        expected_plots |= {f"plots/{slug}__curve.png", f"plots/{slug}__seeds.png"}
    assert expected_plots <= names
    for p in paths:
        assert p.is_file()
        if p.suffix == ".png":
            data = p.read_bytes()
            assert data[:8] == PNG_MAGIC and len(data) > 1000, p
    # every image a page links to exists
    for page in out.glob("*.md"):
        for link in [seg.split(")")[0] for seg in page.read_text().split("](")[1:]]:
            if link.endswith(".png"):
                assert (out / link).is_file(), (page, link)


def test_family_rows_have_the_expected_numbers(rendered: dict) -> None:
    rows = results_rows(rendered["out"] / "point_mass.md")
    assert set(rows) == {(t, a) for t, a in RUNS if t in (D2, D4)}
    r = rows[(D2, "rf_sarsa")]
    # 3 seeds: trim_mean cuts int(0.75) = 0 from each end -> IQM = mean(0.2, 0.4, 0.6) = 0.4
    assert r["normalised IQM [95% CI]"].startswith("0.400 [")
    lo, hi = (float(v) for v in r["normalised IQM [95% CI]"].split("[")[1].rstrip("]").split(","))
    assert 0.2 <= lo <= 0.4 <= hi <= 0.6
    assert r["seeds"] == "3" and float(r["median return"]) == 200.0
    assert r["per-seed normalised"] == "0.20, 0.40, 0.60"
    # each curve is 0 → n/2 → n at 0, ½ and the whole budget: area / steps = n/2, so the median is 0.4/2
    assert r["normalised AUC"] == "0.20"
    assert r["env steps"] == "1000" and r["decisions"] == "250" and r["action repeat"] == "4"
    assert r["µs / env step"] == "200" and r["particles"] == "20"  # medians of 100/200/300 and 10/20/30
    c = rows[(D2, "continuous_rf_sarsa")]
    # 4 seeds 0.1, 0.2, 0.4, 0.9: cut one from each end -> (0.2 + 0.4) / 2 = 0.3
    assert c["normalised IQM [95% CI]"].startswith("0.300 [") and c["seeds"] == "4"
    assert float(c["median return"]) == 270.0
    assert rows[(D4, "random")]["normalised IQM [95% CI]"] == "0.000 [0.000, 0.000]"
    # rows of a task are ranked by IQM
    d2_agents = [a for (t, a) in results_rows(rendered["out"] / "point_mass.md") if t == D2]
    assert d2_agents == ["rf_sarsa", "continuous_rf_sarsa", "random"]


def test_a_declared_low_budget_is_read_from_the_curve(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      rendered: dict) -> None:
    """A suite's ``low_budget`` adds a column: the median over seeds of the evaluation at that budget, read
    from the longer runs; rows without one show —, and pages whose suites declare none have no column."""
    assert "normalised at the low budget" not in results_rows(rendered["out"] / "point_mass.md")[(D2, "rf_sarsa")]
    from grl_bench.harness.leaderboard import pages

    monkeypatch.setattr(pages, "low_budgets", lambda: {(D2, 1000): 500})
    write_results(tmp_path / "results")
    leaderboard.render_leaderboards(tmp_path / "results", tmp_path / "out", PROVENANCE)
    text = (tmp_path / "out" / "point_mass.md").read_text()
    rows = results_rows(tmp_path / "out" / "point_mass.md")
    # the curves are 0 → n/2 → n at 0, 500 and 1000 steps: at 500 the median of 0.1, 0.2, 0.3
    assert rows[(D2, "rf_sarsa")]["normalised at the low budget"] == "0.20 at 500"
    assert rows[(D4, "random")]["normalised at the low budget"] == "—"
    assert "read from these longer runs — not a run of that budget" in text
    assert "warm-up and first gradient step come at 10 % of the run" in text
    from grl_bench.agents.deep_rl import SACConfig, TD3Config  # the note's 10 % is their default
    assert SACConfig().warmup_fraction == TD3Config().warmup_fraction == 0.1


def test_low_budgets_read_the_sweep_specs(monkeypatch: pytest.MonkeyPatch) -> None:
    from grl_bench.harness import bench

    spec = {"suites": {"standard": {"tasks": [D2], "steps": 30000, "low_budget": 5000},
                       "full": {"tasks": [D2], "steps": 300000}}}
    monkeypatch.setattr(bench, "sweep_families", lambda: ["point_mass"])
    monkeypatch.setattr(bench, "load_sweep", lambda fam: spec)
    lows = bench.low_budgets()
    assert lows == {(D2, 30000): 5000}
    assert (D2, 300000) not in lows and (D4, 30000) not in lows


def test_leaderboard_rows_match_scoring(rendered: dict) -> None:
    runs, _ = leaderboard.collect_results(rendered["results"])
    rows = leaderboard.leaderboard_rows(runs)
    by = {(r.task, r.agent): r for r in rows}
    for (task, agent), seeds in RUNS.items():
        row = by[(task, agent)]
        assert row.seeds == len(seeds)
        assert row.median_return == pytest.approx(np.median([s[2] for s in seeds]))
        scored = [s[1] for s in seeds if s[1] is not None]
        if scored:
            assert row.iqm[0] == pytest.approx(scoring.interquartile_mean(np.array(scored)[:, None]))
        else:
            assert row.iqm is None


def test_missing_reference_is_na_and_excluded(rendered: dict) -> None:
    out = rendered["out"]
    r = results_rows(out / "reacher.md")[(REACHER, "rf_sarsa")]
    assert r["normalised IQM [95% CI]"] == "n/a" and r["per-seed normalised"] == "n/a, n/a"
    assert r["normalised AUC"] == "n/a"
    assert float(r["median return"]) == 50.0 and r["seeds"] == "2"
    assert "**n/a**" in (out / "reacher.md").read_text()
    summary = (out / "summary.md").read_text()
    assert "### reacher\n\nNo normalised scores in this scope" in summary
    # the overall aggregate of rf_sarsa is over its two point-mass tasks only
    overall = {row[0]: row for row in table_after(summary, "### all tasks")[2:]}
    assert overall["rf_sarsa"][1] == "2 of 4" and overall["rf_sarsa"][2] == "6"


def test_summary_aggregates(rendered: dict) -> None:
    summary = (rendered["out"] / "summary.md").read_text()
    header, _, *rows = table_after(summary, "### point_mass")
    assert header[:4] == ["agent", "tasks", "runs", "IQM [95% CI]"]
    by = {r[0]: r for r in rows}
    # rf_sarsa pooled over both point-mass tasks: 0.1 0.2 0.2 0.3 0.4 0.6 -> cut 1 each end -> 0.275
    assert by["rf_sarsa"][3].startswith("0.275 [") and by["rf_sarsa"][1] == "2 of 2"
    expected = scoring.aggregate_table({"rf_sarsa": np.array([[0.2, 0.1], [0.4, 0.2], [0.6, 0.3]])})
    assert by["rf_sarsa"][3] == fmt._fmt_ci(expected["rf_sarsa"]["iqm"])
    assert by["rf_sarsa"][6] == fmt._fmt_ci(expected["rf_sarsa"]["optimality_gap"])
    # continuous_rf_sarsa ran only D2 in point_mass: aggregated over the task it ran, and said so
    assert by["continuous_rf_sarsa"][1] == "1 of 2"
    assert f"continuous_rf_sarsa: not over {D4}" in summary
    # probability of improvement against both reference agents
    poi = {r[0]: r for r in table_after(summary, "### vs random")[2:]}
    # rf_sarsa beats random in every pair on both point-mass tasks and the reacher has no random run
    assert poi["rf_sarsa"][1].startswith("1.00 [1.00, 1.00] (2)")
    assert "### vs continuous_rf_sarsa" in summary
    assert "## Skipped files" in summary and "corrupt.json" in summary and "foreign.json" in summary


def test_provenance_heads_every_page(rendered: dict) -> None:
    for page in rendered["out"].glob("*.md"):
        lines = page.read_text().splitlines()
        assert lines[0].startswith("# grl-bench leaderboard")
        assert lines[2] == "## Provenance"
        text = page.read_text()
        for value in (PROVENANCE["commit"], PROVENANCE["command"], PROVENANCE["date"], PROVENANCE["machine"],
                      "numpy 2.0", "grl-bench 0.1.0", "`abc1234`"):
            assert value in text, (page.name, value)
    pm = (rendered["out"] / "point_mass.md").read_text()
    assert "`abc1234` (10 runs); `def5678` (6 runs)" in pm  # distinct commits of this page's runs
    # the page's compute, from the runs' timings (total_s = 2 + seed): 4 × (2+3+4) + (2+3+4+5) = 50 s
    assert "- compute: 50.0 s summed over the 16 runs on this page (`timings.total_s`" in pm
    assert "- wall time: not recorded" in pm  # no wall time or workers in PROVENANCE
    assert "- commit check: **MIXED COMMITS**: the 16 runs come from 2 commits" in pm
    assert "all 16 runs from a clean tree" in pm
    # headline figure right after the provenance on family pages and the summary
    for name, fig in (("point_mass.md", "plots/point_mass__action_dim.png"), ("summary.md", "plots/action_dim.png")):
        text = (rendered["out"] / name).read_text()
        assert text.index("## Provenance") < text.index(fig) < text.index("## ", text.index("## Provenance") + 3)


def test_published_scores_only_on_external_page(rendered: dict) -> None:
    out = rendered["out"]
    external = (out / "external.md").read_text()
    results_part, published_part = external.split("## Published scores — published, not run here")
    assert "TD-MPC2" in published_part and "746 ± 25" in published_part and "Laskin et al. 2020" in published_part
    assert "TD-MPC2" not in results_part and "746" not in results_part
    assert {a for _, a in results_rows(out / "external.md")} == {"random", "continuous_rf_sarsa"}
    for page in ("summary.md", "point_mass.md", "reacher.md"):
        text = (out / page).read_text()
        assert "TD-MPC2" not in text and "published, not run here" not in text


def test_bad_files_are_unchanged_after_render(rendered: dict) -> None:
    for name, data in BAD_FILES.items():
        assert (rendered["results"] / name).read_bytes() == data


def test_missing_published_file_is_skipped_and_rendering_is_deterministic(rendered: dict, tmp_path: Path) -> None:
    out = tmp_path / "out"
    leaderboard.render_leaderboards(rendered["results"], out, PROVENANCE, published_scores=tmp_path / "none.json",
                                    reps=2000)
    external = (out / "external.md").read_text()
    assert "Not shown: no published-scores file at" in external and "TD-MPC2" not in external
    for page in ("summary.md", "point_mass.md", "reacher.md"):
        assert (out / page).read_text() == (rendered["out"] / page).read_text()


def test_empty_results_dir(tmp_path: Path) -> None:
    paths = leaderboard.render_leaderboards(tmp_path / "results", tmp_path / "out", PROVENANCE)
    assert paths == [tmp_path / "out" / "summary.md"]
    assert "No valid result files were found." in paths[0].read_text()


def test_published_scores_file_is_well_formed() -> None:
    from grl_bench.tasks.external import EXTERNAL_IDS

    PUBLISHED_TABLE = " ".join((Path(__file__).parents[1] / "docs" / "published_scores.md").read_text().split())
    doc, why = leaderboard.load_published_scores(leaderboard.PUBLISHED_SCORES_PATH)
    assert why is None and doc is not None
    assert doc["task_ids"]["reacher-easy"] == "dm_control/reacher-easy-v0"
    for row in doc["rows"]:
        assert {"task", "agent", "steps", "mean", "std", "seeds", "source", "action_repeat",
                "transcribed_from"} <= set(row)
        assert row["task"] is None or row["task"] in EXTERNAL_IDS, row["task"]
        quoted = " ".join(row["transcribed_from"].split())
        assert quoted in PUBLISHED_TABLE, "each row quotes a line of docs/published_scores.md"
    first = doc["rows"][0]
    assert (first["agent"], first["steps"], first["mean"], first["std"], first["seeds"]) == ("SAC (state)", 100000,
                                                                                            746, 25, 10)
    simba = {r["task_name"]: r["mean"] for r in doc["rows"] if r["agent"] == "SAC" and r["source"].startswith("Sony")}
    assert simba == {"reacher-easy": 882, "reacher-hard": 605, "cheetah-run": 329, "walker-walk": 783}
    tdmpc2 = [r for r in doc["rows"] if r["agent"] == "TD-MPC2" and r["task_name"] == "reacher-hard"]
    assert [(r["steps"], r["mean"], r["std"]) for r in tdmpc2] == [(100000, 414, 137), (500000, 914, 53),
                                                                  (1000000, 981, 3)]


PAGE_SETS = {"standard": ".", "external": "external", "axis": "axis"}
"""Each committed sweep (leaderboards/results/<sweep>/) and the directory its pages are rendered to."""


@pytest.mark.parametrize("sweep", sorted(PAGE_SETS))
def test_committed_leaderboards_are_what_their_committed_results_render(tmp_path: Path, sweep: str) -> None:
    """Every table row of a sweep's committed pages is reproduced from its results (no hand edits)."""
    root = Path(__file__).parents[1] / "leaderboards"
    results, page_dir = root / "results" / sweep, root / PAGE_SETS[sweep]
    pages = sorted(page_dir.glob("*.md"))
    if not pages and sweep != "standard":
        pytest.skip(f"no committed pages of the {sweep} sweep yet")
    assert pages and any(results.rglob("*.json")), f"committed {sweep} pages need their results in {results}"
    leaderboard.render_leaderboards(results, tmp_path, {"commit": "test", "suite": "standard"},
                                    published_scores=root / "published_scores.json")
    for page in pages:
        def rows(p: Path) -> list[str]:
            return [ln for ln in p.read_text().splitlines() if ln.startswith("|")]

        committed, rendered = rows(page), rows(tmp_path / page.name)
        assert committed, f"{page.name} has no table"
        assert committed == rendered, f"{page} differs from a fresh render of {results}"


# ----------------------------------------------------------------------------- reference agents
# sac on both point-mass tasks and (without a normalised score) on the reacher, none on the external
# family; td3 on one point-mass task. Their files carry a dirty commit.
REF_RUNS: dict[tuple[str, str], list[tuple[int, float | None, float]]] = {
    (D2, "sac"): [(0, 0.5, 250.0), (1, 0.7, 350.0)],
    (D4, "sac"): [(0, 0.25, 65.0), (1, 0.35, 75.0)],
    (REACHER, "sac"): [(0, None, 55.0)],
    (D2, "td3"): [(0, 0.3, 150.0)],
}
WALL = {"wall_time_s": 5400.0, "workers": 2}


@pytest.fixture(scope="module")
def with_sac(tmp_path_factory: pytest.TempPathFactory) -> dict:
    base = tmp_path_factory.mktemp("lb_sac")
    results, out = base / "results", base / "out"
    write_results(results)
    for (task, agent), seeds in REF_RUNS.items():
        for seed, norm, ret in seeds:
            result = make_result(task, agent, seed, norm, ret, commit="abc1234+dirty")
            atomic_write_json(results / f"{result['run_name']}.json", result)
    leaderboard.render_leaderboards(results, out, {**PROVENANCE, **WALL}, reps=200)
    runs, _ = leaderboard.collect_results(results)
    return {"results": results, "out": out, "runs": runs}


def _panels(fig) -> dict:  # noqa: ANN001
    return {ax.get_title().split(":")[0]: ax for ax in fig.axes if ax.get_visible()}


def _legend_lines(ax) -> dict:  # noqa: ANN001
    """label → the data line of each errorbar on ``ax``."""
    handles, labels = ax.get_legend_handles_labels()
    return {lab: h.lines[0] for h, lab in zip(handles, labels, strict=True)}


def test_action_dim_figures_draw_sac_and_td3_as_references(with_sac: dict) -> None:
    from matplotlib.colors import to_rgba

    from grl_bench.harness.leaderboard import plots, rows

    lb_rows = leaderboard.leaderboard_rows(with_sac["runs"], reps=20)
    families = ["point_mass", "reacher", "external"]
    series = {f: rows._action_dim_series(lb_rows, f, 20) for f in families}
    ran = {f: {r.agent for r in lb_rows if r.family == f} for f in families}
    agents = sorted({r.agent for r in lb_rows})
    colours = plots._colours(agents)
    panels = _panels(leaderboard.headline_figure(series, agents, colours, ran))
    assert set(panels) == set(families)
    lines = _legend_lines(panels["point_mass"])
    sac, td3, other = lines["sac (reference)"], lines["td3 (reference)"], lines["rf_sarsa"]
    assert "sac" not in lines and "td3" not in lines  # only under their reference labels
    assert to_rgba(sac.get_color()) == to_rgba("k") and sac.get_linestyle() == "--"
    assert sac.get_linewidth() > other.get_linewidth() and other.get_linestyle() == "-"
    assert to_rgba(td3.get_color()) == to_rgba("0.5") and td3.get_linestyle() == "--"
    assert list(sac.get_xdata().round()) == [2, 4]  # at both action dimensions
    notes = {f: [t.get_text() for t in ax.texts] for f, ax in panels.items()}
    assert "no sac run in this family" in notes["external"]
    assert "sac ran here but has no normalised score" in notes["reacher"]
    assert not any("sac" in t for t in notes["point_mass"])
    assert {"random", "oracle"} <= set(notes["point_mass"])  # the 0 / 1 reference levels as before
    # the family page's figure has the same reference line, in its legend
    fig = leaderboard.family_action_dim_figure("point_mass", series["point_mass"], agents, colours, ran["point_mass"])
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "sac (reference)" in labels and "td3 (reference)" in labels
    fig = leaderboard.family_action_dim_figure("external", series["external"], agents, colours, ran["external"])
    assert "no sac run in this family" in [t.get_text() for t in fig.axes[0].texts]


def test_summary_ranks_with_p_of_improvement_over_sac(with_sac: dict, rendered: dict) -> None:
    assert leaderboard.BASELINES[:2] == ("sac", "random") and leaderboard.REFERENCE_AGENT == "sac"
    summary = (with_sac["out"] / "summary.md").read_text()
    assert summary.index("### vs sac") < summary.index("### vs random") < summary.index("### vs continuous_rf_sarsa")
    poi = {r[0]: r for r in table_after(summary, "### vs sac")[2:]}
    header, _, *body = table_after(summary, "### point_mass")
    assert header[-1] == "P(X > sac)"
    by = {r[0]: r for r in body}
    # ranked by IQM, the P column equals the point_mass column of the vs-sac table (same interval)
    iqms = [float(r[3].split()[0]) for r in body]
    assert iqms == sorted(iqms, reverse=True)
    assert by["sac"][-1] == "—"
    assert by["rf_sarsa"][-1] == poi["rf_sarsa"][2]
    # rf_sarsa vs sac on the two point-mass tasks, raw final scores, first 2 seeds of each task
    y = np.array([[250.0, 65.0], [350.0, 75.0]])
    x3 = np.array([[100.0, 50.0], [200.0, 60.0], [300.0, 70.0]])
    expected = scoring.probability_of_improvement(x3, y)
    assert by["rf_sarsa"][-1].startswith(f"{expected:.2f} [") and by["rf_sarsa"][-1].endswith("(2)")
    # td3 ran only D2; continuous_rf_sarsa shares D2 with sac
    assert by["td3"][-1].endswith("(1)") and by["continuous_rf_sarsa"][-1].endswith("(1)")
    # the external scope has no sac: its table still has the column, with "—"
    ext_header, _, *ext_body = table_after(summary, "### external")
    assert ext_header[-1] == "P(X > sac)" and {r[-1] for r in ext_body} == {"—"}
    # all tasks: rf_sarsa and sac share D2, D4 and the reacher (raw scores count without references)
    overall = {r[0]: r for r in table_after(summary, "### all tasks")[2:]}
    assert overall["rf_sarsa"][-1].endswith("(3)") and overall["rf_sarsa"][-1] == poi["rf_sarsa"][1]
    # without any sac run the tables keep their old columns and the page says why
    plain = (rendered["out"] / "summary.md").read_text()
    assert "P(X > sac)" not in table_after(plain, "### all tasks")[0]
    assert "`sac` has no run here, so the tables have no P(X > sac) column." in plain
    assert "### vs sac" not in plain


def test_pages_state_compute_wall_time_and_commits(with_sac: dict) -> None:
    out = with_sac["out"]
    summary = (out / "summary.md").read_text()
    assert "- wall time: 1.50 h for the sweep on 2 workers" in summary
    pm = (out / "point_mass.md").read_text()
    assert "- wall time: 1.50 h for the whole sweep (all pages) on 2 workers" in pm
    # 50 s of the first fixture + sac (2 + 3) × 2 + td3 2 = 62 s over 16 + 5 runs
    assert "- compute: 1.0 min summed over the 21 runs on this page (`timings.total_s`" in pm
    assert "wall_time_s" not in pm and "- workers:" not in pm  # not repeated as unknown provenance keys
    assert "**MIXED COMMITS**" in pm and "**5 of 21 runs `+dirty`**" in pm
    reacher = (out / "reacher.md").read_text()
    assert "one commit: `abc1234`; **1 of 3 runs `+dirty`**" in reacher  # rf_sarsa s0, s1 and sac s0


def test_suite_commits_and_commit_base(with_sac: dict) -> None:
    commits = leaderboard.suite_commits(with_sac["runs"])
    assert commits == {"abc1234": 16, "def5678": 6, "abc1234+dirty": 6}
    assert leaderboard.commit_base("abc1234+dirty") == ("abc1234", True)
    assert leaderboard.commit_base("abc1234") == ("abc1234", False)
    assert leaderboard.suite_commits([]) == {}


def test_compute_with_missing_timings_and_partial_wall_time(tmp_path: Path) -> None:
    from grl_bench.harness.leaderboard import pages

    runs = []
    for seed, commit in ((0, "cafe123"), (1, "cafe123"), (2, "cafe123+dirty")):
        runs.append(leaderboard.parse_run(make_result(D2, "random", seed, 0.0, 10.0, commit=commit), f"s{seed}.json"))
    # the schema requires timings.total_s; a hand-built record may still lack it
    r0 = runs[0].result
    runs[0] = leaderboard.parse_run(dataclasses.replace(r0, timings=dataclasses.replace(r0.timings, total_s=None)))
    assert leaderboard.summed_run_time(runs) == (3.0 + 4.0, 2, 1)
    paths = leaderboard.render_leaderboards(tmp_path / "res", tmp_path / "out", PROVENANCE, reps=20,
                                            collected=(runs, []))
    text = (tmp_path / "out" / "point_mass.md").read_text()
    assert tmp_path / "out" / "summary.md" in paths
    assert ("- compute: 7.0 s summed over 2 of the 3 runs on this page (`timings.total_s`, one process per run); "
            "1 run lacks it: unknown, not counted") in text
    assert "- wall time: not recorded\n" in text
    assert "- commit check: one commit: `cafe123`; **1 of 3 runs `+dirty`**" in text
    untimed = [leaderboard.parse_run(dataclasses.replace(r.result, timings=dataclasses.replace(r.result.timings,
                                                                                                total_s=None)))
               for r in runs]
    assert pages._compute_lines({"workers": 4}, untimed, "point_mass") == [
        "- compute: unknown (none of the 3 runs on this page records `timings.total_s`)",
        "- wall time: not recorded (workers: 4)"]
    assert pages._compute_lines({"wall_time_s": 90}, runs[1:], "summary")[1] == (
        "- wall time: 1.5 min for the sweep (workers: not recorded)")
    assert pages._compute_lines({"wall_time_s": "soon"}, runs[1:], "summary")[1] == (
        "- wall time: `soon` (not seconds) for the sweep (workers: not recorded)")


def test_summary_ranks_the_five_solutions_per_family(with_sac: dict) -> None:
    from grl_bench.agent import agent_class
    from grl_bench.harness.leaderboard.rows import SOLUTIONS

    assert len(SOLUTIONS) == 5
    for agent, label in SOLUTIONS.items():  # the labels are the agents' own descriptions
        assert agent_class(agent).description.startswith(label), agent
    summary = (with_sac["out"] / "summary.md").read_text()
    section = summary[summary.index("## The five solutions, ranked"):summary.index("## Probability of improvement")]
    header, _, *body = table_after(section, "### point_mass")
    assert header == ["rank", "solution", "agent", "tasks", "IQM [95% CI]", "P(X > sac)"]
    # only continuous_rf_sarsa of the five ran on point_mass (rf_sarsa is the baseline, not a solution)
    assert [r[:4] for r in body] == [["1", "Solution 1 (§2.4)", "continuous_rf_sarsa", "1 of 2"]]
    poi = {r[0]: r for r in table_after(summary, "### vs sac")[2:]}
    assert body[0][-1] == poi["continuous_rf_sarsa"][2]  # the same interval as the vs-sac table's point_mass cell
    assert "not run on point_mass (or no normalised score): rkhs_actor_critic" in section
    # the family with no solution run (reacher) has no table; external has one, without sac
    assert "### reacher" not in section
    ext_header, _, *ext_body = table_after(section, "### external")
    assert [r[2] for r in ext_body] == ["continuous_rf_sarsa"] and ext_body[0][-1] == "—"


def test_pages_mark_the_tasks_an_agent_was_tuned_on(rendered: dict, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    from grl_bench.harness.leaderboard import pages

    # a tuning page of continuous_rf_sarsa that ran on D4 and D2 (tune-report's summary.json)
    tuning = tmp_path / "tuning" / "continuous_rf_sarsa"
    tuning.mkdir(parents=True)
    (tuning / "summary.json").write_text(json.dumps({"settings": {"tasks": [D4, D2]}}))
    monkeypatch.setattr(pages, "tuned_on", lambda agent: splits.tuned_on(agent, tmp_path / "tuning"))
    out = tmp_path / "out"
    leaderboard.render_leaderboards(rendered["results"], out, PROVENANCE, reps=20)
    text = (out / "point_mass.md").read_text()
    rows = results_rows(out / "point_mass.md")
    assert (D2, "continuous_rf_sarsa ‡") in rows, "the tuned agent is marked on its tuning task"
    assert (D2, "rf_sarsa") in rows and (D4, "rf_sarsa") in rows, "an agent without a study is not marked"
    assert "**‡ tuned here**: the tuning studies of `continuous_rf_sarsa` ran on the marked tasks" in text
    # these synthetic runs recorded no agent config, so they are not runs of the current defaults
    assert "**‡ runs from before the tuning**: the runs of `continuous_rf_sarsa`" in text
    from grl_bench.agent import agent_class

    current = json.loads(json.dumps(dataclasses.asdict(agent_class("continuous_rf_sarsa").Config())))
    results = tmp_path / "now"
    shutil.copytree(rendered["results"], results)
    for f in results.rglob("*continuous_rf_sarsa*.json"):
        data = json.loads(f.read_text())
        f.write_text(json.dumps({**data, "agent_config": current}))
    leaderboard.render_leaderboards(results, tmp_path / "out_now", PROVENANCE, reps=20)
    now = (tmp_path / "out_now" / "point_mass.md").read_text()
    assert "‡ tuned here" in now and "runs from before the tuning" not in now, "runs of the current defaults"
    external = results_rows(out / "external.md")
    assert (EXT, "continuous_rf_sarsa") in external, "a task outside the study is not marked"
    assert "tuned here" not in (out / "external.md").read_text()
    assert "‡" not in (rendered["out"] / "point_mass.md").read_text(), "no tuning page, no mark"
