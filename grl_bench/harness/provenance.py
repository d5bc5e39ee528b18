"""Where a result comes from: the code, the packages and the machine — built here only.

The runner stamps every result with a :class:`Provenance`; the sweep harness compares
source digests, the references and the regression baseline record the commit, and the
leaderboards fill in what their caller did not give. All of them ask this module.

* :func:`git_commit` — the commit of the checkout, ``+dirty`` with uncommitted changes to
  tracked files, ``unknown`` outside a git checkout.
* :func:`uncommitted_files` — which files under some paths differ from the commit, and
  :func:`render_tree` — the commit a page is rendered from, ``+dirty`` only when the code that
  renders it (:data:`RENDER_CODE`) or the files it reads have uncommitted changes, with those files.
* :func:`source_digest` — a hash of the code a run executes (it changes with every edit,
  committed or not).
* :func:`package_versions` — Python and the packages a result depends on.
* :class:`Machine` — platform, processor, CPU model, the SIMD extensions numpy dispatches to, and
  Python of this process (:func:`cpu_model`, :func:`numpy_simd`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGES = ("grl-bench", "numpy", "scipy", "mujoco", "dm-control", "gymnasium", "rerun-sdk")
"""Packages whose versions a result records (besides Python)."""
SOURCE_PACKAGES = {"grl_bench": "grl_bench", "tasks": "grl_bench.tasks", "agents": "grl_bench.agents"}
"""Packages whose files :func:`source_digest` hashes: the name their paths are hashed under → the name
they are installed as (pyproject's package-dir). Located as installed, so the digest does not depend on
whether the working directory, with its top-level ``tasks/`` and ``agents/``, is on ``sys.path``
(``python -m pytest`` puts it there, the ``pytest`` script does not)."""
SOURCE_SUFFIXES = (".py", ".json", ".xml")
"""File types :func:`source_digest` hashes."""


def package_versions() -> dict[str, str]:
    """Versions of Python and of :data:`PACKAGES` (``missing`` for one not installed)."""
    out = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "missing"
    return out


def git_commit() -> str:
    """The commit of the source tree (``unknown`` outside a git checkout), ``+dirty`` if modified."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


RENDER_CODE = ("grl_bench", "tasks", "agents", "pyproject.toml")
"""The checkout's paths whose code renders a page (:func:`render_tree`): the packages and their
installation. Docs, other pages and the README do not change what a page shows."""


def _git(args: list[str], cwd: Path) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10, check=True).stdout


def checkout_root(start: Path | None = None) -> Path | None:
    """The top of the git checkout that holds ``start`` (default: this package), or None."""
    try:
        return Path(_git(["rev-parse", "--show-toplevel"], start or Path(__file__).resolve().parent).strip())
    except (OSError, subprocess.SubprocessError):
        return None


def uncommitted_files(paths: Iterable[str | Path], untracked: bool = True,
                      root: Path | None = None) -> list[str] | None:
    """The files under ``paths`` that differ from the checkout's commit, relative to its top, sorted:
    modified, added, deleted or renamed tracked files and, with ``untracked``, untracked files git
    does not ignore. Relative ``paths`` are relative to the top; a path outside the checkout is left
    out. None outside a git checkout (``root``: the checkout, default this package's)."""
    root = root if root is not None else checkout_root()
    if root is None:
        return None
    inside = []
    for p in paths:
        full = Path(p) if Path(p).is_absolute() else root / p
        try:
            inside.append(full.resolve().relative_to(root.resolve()).as_posix() or ".")
        except ValueError:
            continue
    if not inside:
        return []
    try:
        out = _git(["status", "--porcelain=v1", "-z", f"--untracked-files={'all' if untracked else 'no'}", "--",
                    *inside], root)
    except (OSError, subprocess.SubprocessError):
        return None
    files: set[str] = set()
    entries = iter(out.split("\0"))
    for entry in entries:
        if len(entry) < 4:
            continue
        files.add(entry[3:])
        if entry[0] in "RC":  # a rename's or copy's old path follows
            next(entries, None)
    return sorted(files)


def render_tree(inputs: Iterable[str | Path]) -> tuple[str, list[str]]:
    """(the commit a page is rendered from, the uncommitted files it depends on).

    The files are those of :data:`RENDER_CODE` (untracked ones included) and the tracked files of
    ``inputs`` (the results read, the published scores) that differ from the commit; new result files
    are not counted (a page lists its runs' own commits). The commit is ``+dirty`` when there are
    any, ``unknown`` outside a git checkout."""
    root = checkout_root()
    if root is None:
        return "unknown", []
    try:
        sha = _git(["rev-parse", "HEAD"], root).strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown", []
    code = uncommitted_files(RENDER_CODE, untracked=True, root=root) or []
    read = uncommitted_files(list(inputs), untracked=False, root=root) or []
    dirty = sorted(set(code) | set(read))
    return sha + ("+dirty" if dirty else ""), dirty


def source_digest() -> str:
    """SHA-256 (first 16 hex digits) of the code a run executes: every .py, .json and .xml file
    of the packages grl_bench, tasks and agents (hidden files and caches skipped), by relative
    path and content.

    The packages are located, not imported. Unlike :func:`git_commit` the digest changes with
    every uncommitted edit, so a sweep can tell that its source changed under it (a worker
    imports the tree as it is when the worker starts).
    """
    h = hashlib.sha256()
    for pkg, installed in SOURCE_PACKAGES.items():
        spec = importlib.util.find_spec(installed)
        if spec is None or not spec.submodule_search_locations:
            h.update(f"{pkg}: missing".encode())
            continue
        root = Path(next(iter(spec.submodule_search_locations)))
        files = (p for p in root.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file()
                 and not any(part.startswith((".", "__pycache__")) for part in p.relative_to(root).parts))
        for f in sorted(files):
            h.update(f"{pkg}/{f.relative_to(root).as_posix()}\0".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (the ``date`` of results and pages)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def cpu_model() -> str:
    """The CPU's model name (``model name`` of /proc/cpuinfo on Linux, else ``platform.processor()``),
    ``""`` when neither says."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() in ("model name", "Model", "cpu model"):
                    return " ".join(value.split())
    except OSError:
        pass
    return platform.processor()


def numpy_simd() -> str:
    """The SIMD extensions numpy's kernels run with on this CPU: its compiled-in baseline and the
    dispatch targets this CPU supports, e.g. ``baseline X86_V2; dispatch X86_V3`` (what
    ``numpy.show_runtime()`` reports; ``""`` if this numpy does not expose it). Two machines whose
    strings differ may round the same run differently."""
    try:
        from numpy._core import _multiarray_umath as umath
    except ImportError:  # numpy < 2
        try:
            from numpy.core import _multiarray_umath as umath  # type: ignore[no-redef]
        except ImportError:
            return ""
    features = getattr(umath, "__cpu_features__", {})
    baseline = list(getattr(umath, "__cpu_baseline__", []))
    found = [t for t in getattr(umath, "__cpu_dispatch__", []) if features.get(t)]
    return f"baseline {' '.join(baseline) or '-'}; dispatch {' '.join(found) or '-'}"


@dataclass(frozen=True)
class Machine:
    """The machine a result was produced on."""

    platform: str
    """``platform.platform()``, e.g. ``Linux-6.1-x86_64-with-glibc2.36``."""
    processor: str
    """``platform.machine()``, e.g. ``x86_64``."""
    python: str
    """``platform.python_version()``."""
    cpu: str = ""
    """:func:`cpu_model`, e.g. ``AMD EPYC`` (``""`` in results written before runs recorded it)."""
    simd: str = ""
    """:func:`numpy_simd` (``""`` in results written before runs recorded it)."""

    @classmethod
    def current(cls) -> Machine:
        """This process's machine."""
        return cls(platform=platform.platform(), processor=platform.machine(), python=platform.python_version(),
                   cpu=cpu_model(), simd=numpy_simd())

    @property
    def label(self) -> str:
        """``"<platform> <processor>, <cpu>, numpy <simd>"`` (what the leaderboards show per run; the
        parts a result did not record are left out), or ``unknown``."""
        head = " ".join(v for v in (self.platform, self.processor) if v)
        parts = [p for p in (head, self.cpu, f"numpy {self.simd}" if self.simd else "") if p]
        return ", ".join(parts) or "unknown"

    def to_json(self) -> dict[str, str]:
        """The result file's ``machine``; ``cpu`` and ``simd`` only when recorded, so an older file
        round-trips byte for byte."""
        out = {"platform": self.platform, "processor": self.processor, "python": self.python}
        return out | {k: v for k, v in (("cpu", self.cpu), ("simd", self.simd)) if v}


def host_description() -> str:
    """``"<platform>, <cpu>, numpy <simd> (<n> cores)"``: the machine a leaderboard was rendered on."""
    return f"{Machine.current().label} ({os.cpu_count()} cores)"


@dataclass(frozen=True)
class Provenance:
    """Commit, source digest, package versions, machine and date of one result.

    In a result file these are the top-level keys ``git_commit``, ``source_digest``,
    ``versions``, ``machine`` and ``date`` (see :mod:`grl_bench.harness.results`).
    """

    git_commit: str
    versions: dict[str, str]
    machine: Machine
    date: str
    source_digest: str | None = None
    """None for results written before runs recorded a digest."""

    @classmethod
    def capture(cls, digest: str | None = None) -> Provenance:
        """The provenance of this process now; ``digest`` is the source digest as the caller
        measured it (e.g. when a run started), or None to measure it here."""
        return cls(git_commit=git_commit(), versions=package_versions(), machine=Machine.current(), date=utc_now(),
                   source_digest=source_digest() if digest is None else digest)
