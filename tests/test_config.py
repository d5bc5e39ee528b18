"""Configs that compose (grl_bench/config.py, issue 25 item 4): parts held as fields, constraints
declared once and checked in every part, options parsed once under flat or qualified names."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from grl_bench.agent import agent_class, agent_names, agent_options, parse_overrides
from grl_bench.config import AgentConfig, build, canonical_options, flat_view, leaf_fields, param, part
from grl_bench.harness.results import RunConfig, option_text, options_digest


@dataclass(frozen=True)
class _Left(AgentConfig):
    rate: float = param(0.5, gt=0.0, le=1.0)
    width: int = param(4, ge=1)


@dataclass(frozen=True)
class _Right(AgentConfig):
    rate: float = param(0.1, ge=0.0, lt=1.0)
    mode: str = param("a", choices=("a", "b"))


@dataclass(frozen=True)
class _Agent(AgentConfig):
    left: _Left = part(_Left, width=8)
    right: _Right = part(_Right)
    steps: int = param(3, ge=0)


def test_flat_names_reach_their_part_and_qualified_names_always_work() -> None:
    cfg = build(_Agent, {"width": "16", "mode": "b", "steps": 5, "left.rate": "0.25", "right.rate": 0.5})
    assert (cfg.left.width, cfg.right.mode, cfg.steps, cfg.left.rate, cfg.right.rate) == (16, "b", 5, 0.25, 0.5)
    assert _Agent().left.width == 8  # the agent changes its part's default, not the part's class
    assert _Left().width == 4


def test_a_name_two_parts_share_is_an_error_listing_the_qualified_names() -> None:
    with pytest.raises(ValueError, match=r"'rate' of _Agent is ambiguous.*left\.rate, right\.rate"):
        build(_Agent, {"rate": "0.3"})


def test_an_unknown_name_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown option 'depth' for _Agent; valid: mode, steps, width "
                                         r"\(or qualified by part: left\.<name>, right\.<name>\)"):
        build(_Agent, {"depth": 1})


def test_declared_constraints_are_checked_in_every_part_with_the_rule_as_declared() -> None:
    with pytest.raises(ValueError, match=r"invalid rate=1.5 in _Left: need 0.0 < rate <= 1.0"):
        build(_Agent, {"left.rate": 1.5})
    with pytest.raises(ValueError, match=r"invalid rate=1.0 in _Right: need 0.0 <= rate < 1.0"):
        build(_Agent, {"right.rate": 1.0})
    with pytest.raises(ValueError, match=r"invalid mode='c' in _Right: valid choices are 'a', 'b'"):
        build(_Agent, {"mode": "c"})
    with pytest.raises(ValueError, match=r"invalid steps=-1 in _Agent: need steps >= 0"):
        _Agent(steps=-1)
    with pytest.raises(ValueError, match=r"option width='x' is not a valid int"):
        build(_Agent, {"width": "x"})


def test_canonical_options_are_typed_and_under_their_shortest_unambiguous_name() -> None:
    assert canonical_options(_Agent, {"left.width": "2", "right.rate": "0.5", "steps": "1"}) == {
        "right.rate": 0.5, "steps": 1, "width": 2}


def test_every_agent_config_composes_without_name_clashes_and_builds_from_flat_names() -> None:
    """Every registered agent: each hyperparameter is reachable by its own name (the -o names of
    before the parts existed keep working), and a config rebuilt from all its values is equal."""
    for name in agent_names():
        cls = agent_class(name).Config
        leaves = leaf_fields(cls)
        short = [q.rsplit(".", 1)[-1] for q in leaves]
        assert len(short) == len(set(short)), f"{name}: two parts share a name"
        default = cls()
        values = {q.rsplit(".", 1)[-1]: v for q, v in flat_view(default).items()}
        assert build(cls, values) == default, name


def test_options_are_parsed_once_into_typed_values_and_keep_their_digest() -> None:
    typed = agent_options("continuous_rf_sarsa", ["gradient_scale=0", "critic.tau=0.3", "metropolis=true"])
    assert typed == {"gradient_scale": 0.0, "metropolis": True, "tau": 0.3}
    # a result file written when options were stored as strings names the same run
    old = RunConfig(task="t", agent="continuous_rf_sarsa", agent_options={"gradient_scale": "0", "tau": "0.3",
                                                                        "metropolis": "true"})
    new = RunConfig(task="t", agent="continuous_rf_sarsa", agent_options=typed)
    assert not new.differences(old) and new.file_stem == old.file_stem
    assert options_digest({"gamma": 0.9}) == options_digest({"gamma": "0.9"})
    assert (option_text(1.0), option_text(0.25), option_text(False)) == ("1", "0.25", "false")
    cfg = parse_overrides(agent_class("continuous_rf_sarsa").Config, typed)
    assert (cfg.langevin.gradient_scale, cfg.critic.tau, cfg.langevin.metropolis) == (0.0, 0.3, True)


def test_cross_part_rules_name_the_field_they_check() -> None:
    with pytest.raises(ValueError, match=r"invalid learning_starts=50 in SACConfig: need learning_starts >= "
                                         r"batch_size"):
        build(agent_class("sac").Config, {"learning_starts": 50})
    with pytest.raises(ValueError, match=r"invalid langevin.ucb_bonus=1.0 in FieldPolicyGradientConfig"):
        build(agent_class("field_policy_gradient").Config, {"ucb_bonus": 1.0})
