"""``grl-bench compare`` (issue 40 item 2): an outside agent's runs beside a committed page.

The outside agent is a package of a few lines installed into this test's environment through
its entry point in ``grl_bench.agents`` — a ``*.dist-info`` folder on ``sys.path``, which is how
``pip install`` makes ``importlib.metadata`` find a distribution — so the run, the sweep (in spawned
workers, which inherit ``sys.path``) and the page find it through the same door as a user's package.
"""

from __future__ import annotations

import importlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from grl_bench import cli
from grl_bench.harness.leaderboard.compare import PAGES, YOURS, compare, page_protocols, refusal
from grl_bench.harness.results import load_result

ROOT = Path(__file__).resolve().parents[1]
D2 = "grl_bench/PointMass-d2-v0"

AGENT_MODULE = '''"""``tiny``: aim every coordinate at one level, with noise (an outside agent)."""
from dataclasses import dataclass

import numpy as np

from grl_bench.agent import Agent
from grl_bench.config import AgentConfig, param


@dataclass(frozen=True)
class TinyConfig(AgentConfig):
    level: float = param(0.3, ge=-1.0, le=1.0)
    """The action every coordinate aims at."""
    noise: float = param(0.2, ge=0.0)
    """Standard deviation of the noise around it."""


class Tiny(Agent[TinyConfig]):
    name, Config, description = "tiny", TinyConfig, "level plus noise in every coordinate"

    def act(self, obs, greedy=False):
        return np.clip(self.config.level + self.config.noise * self.rng.standard_normal(self.action_dim), -1, 1)
'''


def _forget_agents() -> None:
    from grl_bench import agent

    agent._agent_entry_points.cache_clear()
    agent.agent_class.cache_clear()
    importlib.invalidate_caches()


@pytest.fixture(scope="module")
def tiny_agent(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The package ``tiny-agent`` (module ``tiny_agent``, entry point ``tiny``) on ``sys.path``."""
    site = tmp_path_factory.mktemp("site")
    (site / "tiny_agent.py").write_text(AGENT_MODULE)
    info = site / "tiny_agent-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tiny-agent\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[grl_bench.agents]\ntiny = tiny_agent:Tiny\n")
    sys.path.insert(0, str(site))
    _forget_agents()
    yield site
    sys.path.remove(str(site))
    sys.modules.pop("tiny_agent", None)
    _forget_agents()


@pytest.fixture(scope="module")
def yours(tiny_agent: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The user's results: the standard page's suite's (v4's) PointMass-d2 runs of ``tiny`` (two seeds, the first of
    the README's two commands), a shorter run at seed 0 in a folder sorted before them, and a run of a
    task the standard page does not have."""
    out = tmp_path_factory.mktemp("yours")
    assert cli.main(["bench", "--suite", "v4", "--families", "point_mass", "--tasks", D2, "--agents", "tiny",
                     "--seeds", "0", "1", "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    short = ["--agent", "tiny", "--steps", "400", "--eval-every", "400", "--eval-episodes", "1", "--no-progress"]
    assert cli.main(["run", "--task", D2, "--out", str(out / "a_short"), *short]) == 0
    assert cli.main(["run", "--task", "grl_bench/PointMass-d4-v0", "--out", str(out / "other"), *short,
                     "-o", "level=0.1"]) == 0
    return out


def _table_lines(path: Path) -> list[str]:
    return [line for line in path.read_text().splitlines() if line.startswith("|")]


def test_the_outside_agent_is_found_and_described_from_its_declarations(tiny_agent: Path,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["describe", "tiny"]) == 0
    out = capsys.readouterr().out
    assert "config: tiny_agent.TinyConfig, 2 hyperparameters" in out
    level = next(x for x in out.splitlines() if x.startswith("level "))
    assert level.split()[:4] == ["level", "level", "float", "0.3"] and "-1.0 <= level <= 1.0" in level
    assert level.endswith("The action every coordinate aims at.")


def test_compare_adds_your_rows_marked_and_keeps_every_committed_row(yours: Path, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compare", str(yours), "--page", "standard", "--out", str(tmp_path), "--allow-dirty"]) == 0
    out, err = capsys.readouterr()
    refused = err.splitlines()
    assert len(refused) == 2 and all(": refused: " in line for line in refused), err
    assert any("a_short" in line and "budget does not match the standard page" in line and
               "budget (env steps) 400 here, 100000 on the page" in line for line in refused)
    assert any("PointMass-d4-v0 is not on the standard page" in line and "--page axis" in line for line in refused)
    assert "2 run(s) of yours added to the standard page" in out
    for page in ("summary", "navigation", "point_mass", "reacher"):
        committed, now = _table_lines(ROOT / "leaderboards" / f"{page}.md"), set(_table_lines(tmp_path / f"{page}.md"))
        assert committed and not [line for line in committed if line not in now], f"{page}: a committed row changed"
    scores = [load_result(yours / f"grl_bench_PointMass-d2-v0__tiny__s{s}.json").final.normalised_score
              for s in (0, 1)]
    row = next(line for line in _table_lines(tmp_path / "point_mass.md") if f"| tiny{YOURS} |" in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[:3] == [D2, "2", f"tiny{YOURS}"] and cells[4] == ", ".join(f"{s:.2f}" for s in scores)
    header = next(line for line in _table_lines(tmp_path / "point_mass.md") if line.startswith("| task |"))
    columns = [c.strip() for c in header.strip("|").split("|")]
    assert cells[columns.index("env steps")] == "100000", "the page's budget"
    summary = (tmp_path / "summary.md").read_text()
    assert f"| tiny{YOURS} | 1 of 6 | 2 |" in summary, "aggregated over the one page task it ran"
    assert "- comparison: the committed standard page (162 runs" in summary and "a_short" in summary
    assert (tmp_path / "plots" / "grl_bench_PointMass-d2-v0__curve.png").stat().st_size > 0


def test_compare_with_no_run_that_fits_is_one_line(yours: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compare", str(yours / "other"), "--page", "external", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: none of the 1 file(s)")
    assert "not on the external page" in err and not (tmp_path / "p").exists()
    assert cli.main(["compare", str(yours), "--page", "standard", "--out", str(ROOT / "leaderboards")]) == 2
    assert "is where the committed standard page lives" in capsys.readouterr().err


def test_a_run_of_another_suite_or_budget_is_refused_by_name(yours: Path) -> None:
    import dataclasses

    found = compare("standard", yours)
    protocols = page_protocols(found.committed)
    assert {t for t in protocols} == {"grl_bench/Navigation-Polar-v0", "grl_bench/Navigation-Waypoints4-v0", D2,
                                      "grl_bench/PointMass-d8-v0", "grl_bench/Reacher-2link-v0",
                                      "grl_bench/Reacher-8link-v0"}
    run = found.yours[0]
    assert refusal(run, PAGES["standard"], protocols) is None
    other = dataclasses.replace(run, result=dataclasses.replace(
        run.result, config=dataclasses.replace(run.result.config, eval_episodes=3)))
    why = refusal(other, PAGES["standard"], protocols)
    assert why is not None and why.startswith("suite (v4) does not match the standard page on")
    assert "evaluation episodes 3 here, 10 on the page" in why and "\n" not in why
    assert json.dumps(found.coverage()) and found.coverage() == {
        f"tiny{YOURS}": sorted(t for t in protocols if t != D2)}


@pytest.mark.parametrize("name", sorted(PAGES))
def test_each_pages_declared_suite_is_the_one_its_committed_runs_ran(name: str) -> None:
    """A user told to run ``page.bench_command()`` makes runs the page accepts: every committed run of
    the page is a planned run of its declared suite and families, at that run's path."""
    from grl_bench.harness.bench import plan, result_path

    page = PAGES[name]
    files = sorted(p for p in page.results.rglob("*__s*.json"))
    if not files:
        pytest.skip(f"no committed runs of the {name} page")
    planned = {result_path(page.results, c): c for c in plan(page.suite, families=list(page.families))}
    for path in files:
        assert path in planned, f"{path.name} is not a run of suite {page.suite} of {page.families}"
        got, want = load_result(path).config, planned[path]
        assert (got.steps, got.eval_every, got.eval_episodes) == (want.steps, want.eval_every, want.eval_episodes), path
