"""benchmarks/perf_agents.py: the interleaved timing fills every memory and times every agent alike."""

from __future__ import annotations

import pytest
from bench_scripts import load_script


def test_interleaved_rounds_time_every_agent_with_full_memories(capsys: pytest.CaptureFixture[str]) -> None:
    perf = load_script("perf_agents")
    names = ["rf_sarsa", "continuous_rf_sarsa"]
    out, cho = perf.time_interleaved(names, "grl_bench/PointMass-d2-v0", warmup=30, decisions=8, rounds=4,
                                     options=["critic.capacity=40"])
    assert cho > 0
    for name in names:
        assert out[name]["particles"] == 40, f"{name}'s memory was not topped up"
        assert all(out[name][k] > 0 for k in ("act", "update", "env"))
    perf.main(["--agents", *names, "--tasks", "grl_bench/PointMass-d2-v0", "--warmup", "30", "--decisions", "4",
               "--rounds", "2", "-o", "critic.capacity=40"])
    table = capsys.readouterr().out
    assert "interleaved in 2 rounds" in table and "| PointMass-d2-v0 | continuous_rf_sarsa | 40 |" in table
    with pytest.raises(SystemExit):
        perf.main(["--rounds", "5", "--decisions", "4"])


def test_methods_are_timed_only_where_an_agent_has_them_and_within_its_update(
        capsys: pytest.CaptureFixture[str]) -> None:
    """--methods: a method the agent has gets its ms per decision, nested inside the update's own time;
    a path it lacks is left out, not an error."""
    perf = load_script("perf_agents")
    r = perf.time_agent("rf_sarsa", "grl_bench/PointMass-d2-v0", warmup=30, decisions=10,
                        options=["critic.capacity=40"], methods=["critic.update", "no_such.method"])
    assert 0 < r["method:critic.update"] <= r["update"]
    assert "method:no_such.method" not in r
    perf.main(["--agents", "rf_sarsa", "--tasks", "grl_bench/PointMass-d2-v0", "--warmup", "30", "--decisions", "4",
               "--rounds", "1", "-o", "critic.capacity=40", "--methods", "critic.update"])
    assert "| PointMass-d2-v0 | rf_sarsa | `critic.update` |" in capsys.readouterr().out


def test_an_option_scoped_to_one_agent_changes_that_agent_alone() -> None:
    perf = load_script("perf_agents")
    opts = ["critic.capacity=40", "rf_sarsa:critic.capacity=30", "continuous_rf_sarsa:critic.eta=0.3"]
    assert perf.agent_options("rf_sarsa", opts) == ["critic.capacity=40", "critic.capacity=30"]
    assert perf.agent_options("continuous_rf_sarsa", opts) == ["critic.capacity=40", "critic.eta=0.3"]
    out, _ = perf.time_interleaved(["rf_sarsa", "continuous_rf_sarsa"], "grl_bench/PointMass-d2-v0", warmup=30,
                                   decisions=4, rounds=2, options=opts)
    assert out["rf_sarsa"]["particles"] == 30 and out["continuous_rf_sarsa"]["particles"] == 40
    with pytest.raises(SystemExit):  # a scope naming an agent that is not timed is a mistake, said so
        perf.main(["--agents", "rf_sarsa", "--tasks", "grl_bench/PointMass-d2-v0", "-o", "rf_sarsaa:critic.eta=0.3"])
