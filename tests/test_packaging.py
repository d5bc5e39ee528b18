"""The installed package claims no global name (issue 25): the wheel holds the repository's
tasks/ and agents/ folders as grl_bench.tasks and grl_bench.agents, and its entry points name
them so. Built from this tree and installed into a clean venv (no dependencies: the check
reads what is installed, it does not import it)."""

from __future__ import annotations

import configparser
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """site-packages of a fresh venv holding only the grl-bench wheel built from this tree."""
    tmp = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                            "-w", str(tmp / "dist"), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = (tmp / "dist").glob("grl_bench-*.whl")
    venv.create(tmp / "venv", with_pip=True)
    py = tmp / "venv" / "bin" / "python"
    done = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    (site,) = (tmp / "venv" / "lib").glob("python*/site-packages")
    return site


def test_the_wheel_installs_no_top_level_tasks_or_agents(installed: Path) -> None:
    tools = ("pip", "_distutils", "distutils", "setuptools", "pkg_resources", "__pycache__")
    ours = {p.name for p in installed.iterdir() if not p.name.startswith(tools)}
    assert "tasks" not in ours and "agents" not in ours, sorted(ours)
    assert {"grl_bench"} <= ours
    pkg = installed / "grl_bench"
    assert (pkg / "tasks" / "point_mass.py").is_file() and (pkg / "agents" / "deep_rl.py").is_file()
    assert (pkg / "references.json").is_file() and (pkg / "sweeps" / "external.json").is_file()


def test_the_entry_points_name_the_installed_modules(installed: Path) -> None:
    (info,) = installed.glob("grl_bench-*.dist-info")
    eps = configparser.ConfigParser()
    eps.read(info / "entry_points.txt")
    targets = {group: dict(eps[group]) for group in ("grl_bench.tasks", "grl_bench.external", "grl_bench.agents")}
    assert targets["grl_bench.agents"]["sac"] == "grl_bench.agents.deep_rl:SACAgent"
    assert targets["grl_bench.external"]["external"] == "grl_bench.tasks.external:external_spec"
    for group, entries in targets.items():
        for name, target in entries.items():
            module = target.split(":")[0]
            assert module.startswith(("grl_bench.tasks.", "grl_bench.agents.")), (group, name, target)
            assert (installed / (module.replace(".", "/") + ".py")).is_file(), target
