"""``Agent`` is generic in its config: ``class X(Agent[XConfig])`` types ``self.config`` without casts."""

from __future__ import annotations

import re
import typing
from pathlib import Path

import pytest

import grl_bench
from grl_bench.agent import Agent, AgentConfig, agent_class, agent_names

ROOT = Path(__file__).parents[1]


def declared_config(cls: type) -> object:
    """The config type the class hierarchy of ``cls`` binds ``Agent``'s type parameter to (None if unbound)."""
    for klass in cls.__mro__:
        for base in klass.__dict__.get("__orig_bases__", ()):
            origin = typing.get_origin(base)
            if isinstance(origin, type) and issubclass(origin, Agent):
                (arg,) = typing.get_args(base)
                if not isinstance(arg, typing.TypeVar):
                    return arg
    return None


@pytest.mark.parametrize("name", agent_names())
def test_every_agent_binds_its_config_type_to_its_config_class(name: str) -> None:
    try:
        cls = agent_class(name)
    except ImportError as exc:  # an optional dependency is missing
        pytest.skip(f"{name}: {exc}")
    assert declared_config(cls) is cls.Config, (
        f"{cls.__module__}.{cls.__name__} (or its base) should subclass Agent[{cls.Config.__name__}]")


def test_no_config_casts_remain() -> None:
    cast = re.compile(r"=\s*self\.config\b.*#\s*type:\s*ignore")
    for path in sorted([*(ROOT / "agents").glob("*.py"), *(ROOT / "grl_bench").rglob("*.py")]):
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            assert not cast.search(line), f"{path.name}:{i}: {line.strip()}"


def test_the_config_is_still_checked_at_run_time() -> None:
    env = grl_bench.make_env("grl_bench/PointMass-d2-v0")
    cls = agent_class("rf_sarsa")
    assert isinstance(cls(env).config, cls.Config), "no config: the Config's defaults"
    with pytest.raises(TypeError, match="rf_sarsa needs a RFSarsaConfig, got AgentConfig"):
        cls(env, AgentConfig())  # type: ignore[arg-type]
    env.close()
