"""The repo's citations stay inside the repo: docs/design.md §N exists for every "docs/design.md §N"
the code cites, the chapter is cited as "Ch. 7a §X" (docs/agents.md), and no file points at a
design document or a path outside the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "docs" / "design.md"
AGENTS = ROOT / "docs" / "agents.md"

# Forms that point outside the repo: the design notes and the chapter as files beside them. (Spelled
# in pieces, so that a grep of the repo for the forbidden forms does not find this file.)
_NOTES, _SEED, _SHARED = "DESIGN" + r"\.md", "seed" + " §", "shared" + "/"
BAD = [
    (re.compile(rf"(?<!docs/){_NOTES}"), "cites the design notes outside the repo (use docs/design.md §N)"),
    (re.compile(rf"\b{_SEED}"), "cites the chapter as a seed file (cite it as Ch. 7a §X)"),
    (re.compile(r"\[seed\b"), "cites the chapter as a seed file (cite it as Ch. 7a §X)"),
    (re.compile(rf"/work/|\b{_SHARED}|\bseed/000_"), "names a path outside the repository"),
]
# Path-like .md references (with a folder, or an ALL-CAPS file name) must name a file of the repo.
MD_REF = re.compile(r"(?<![\w<>/.-])((?:[\w.-]+/)+[\w.-]+\.md|[A-Z][A-Z0-9_]*\.md)\b")
DESIGN_CITE = re.compile(r"docs/design\.md §(\d+(?:\.\d+)*)")


def _repo_files() -> list[Path]:
    """The repo's .py and .md files (tracked or not ignored), never the venv or caches."""
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "*.py", "*.md"],
                             cwd=ROOT, capture_output=True, text=True, check=True, timeout=30).stdout.split()
        files = [ROOT / f for f in out]
    except (OSError, subprocess.SubprocessError):
        files = [p for p in ROOT.rglob("*") if p.suffix in (".py", ".md")
                 and not any(part.startswith(".") or part.endswith(".egg-info") for part in p.relative_to(ROOT).parts)]
    return [f for f in files if f.is_file()]


def _headings(path: Path) -> set[str]:
    """Section numbers of the Markdown headings of ``path`` ("## 3. The field" gives "3")."""
    nums = set()
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"#{1,6}\s+(\d+(?:\.\d+)*)\.?\s", line)
        if m:
            nums.add(m.group(1))
    return nums


def _citations() -> list[tuple[Path, int, str]]:
    cites = []
    for f in _repo_files():
        for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            for m in DESIGN_CITE.finditer(line):
                cites.append((f, i, m.group(1)))
            # "docs/design.md §2, §4": the second number is a citation of the same page
            for m in re.finditer(r"docs/design\.md §\d+(?:\.\d+)*((?:,\s*§\d+(?:\.\d+)*)+)", line):
                cites += [(f, i, n) for n in re.findall(r"§(\d+(?:\.\d+)*)", m.group(1))]
    return cites


def test_no_reference_points_outside_the_repo() -> None:
    problems = []
    me = Path(__file__).resolve()
    for f in _repo_files():
        if f.resolve() == me:
            continue  # this file spells the forbidden forms out
        for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            for pat, why in BAD:
                if pat.search(line):
                    problems.append(f"{f.relative_to(ROOT)}:{i}: {why}: {line.strip()}")
            for ref in MD_REF.findall(line):
                if not ((ROOT / ref).exists() or (f.parent / ref).exists()):
                    problems.append(f"{f.relative_to(ROOT)}:{i}: names {ref!r}, which is not in the repo")
    assert not problems, "\n".join(problems)


def test_every_cited_design_section_exists() -> None:
    assert DESIGN.is_file(), "docs/design.md is missing"
    have = _headings(DESIGN)
    cites = _citations()
    assert cites, "no 'docs/design.md §N' citation found: the scan is broken"
    missing = [f"{f.relative_to(ROOT)}:{i}: docs/design.md §{n}" for f, i, n in cites if n not in have]
    assert not missing, f"cited sections without a heading in docs/design.md (have {sorted(have)}):\n" + "\n".join(
        missing)


@pytest.mark.parametrize(("section", "words"), [
    ("2", ["runner", "env steps", "decisions"]),
    ("3", ["kernel", "MemoryUpdate", "Langevin", "ARD"]),
    ("6", ["normalised score", "rliable"]),
    ("7", ["one CPU core"]),
    ("9", ["1. **Resolution", "2. **Bootstrapping", "3. **An optimistic prior mean", "4. **Exploration",
           "5. **Replay", "held random actions"]),
])
def test_design_sections_say_what_the_code_cites_them_for(section: str, words: list[str]) -> None:
    """The code cites §9 by lesson number (lesson 1 resolution, 2 clipping, 4 exploration), §3 for the
    field, §6 for scoring, §7 for the one-core budget: the sections keep those topics."""
    text = DESIGN.read_text(encoding="utf-8")
    body = re.split(rf"^## {re.escape(section)}\. .*$", text, flags=re.M)
    assert len(body) == 2, f"no '## {section}.' heading"
    body_text = re.split(r"^## \d+\. ", body[1], flags=re.M)[0]
    for w in words:
        assert w.lower() in body_text.lower(), f"docs/design.md §{section} does not mention {w!r}"


def test_agents_page_maps_every_registered_agent_and_explains_the_citation_form() -> None:
    from grl_bench.agent import agent_names

    text = AGENTS.read_text(encoding="utf-8")
    assert "Beyond Discrete Actions" in text and "arXiv:2208.04822" in text and "Ch. 7a §X" in text
    first_cells = re.findall(r"^\| (`\w+`(?:, `\w+`)*) \|", text, flags=re.M)
    rows = {name for cell in first_cells for name in re.findall(r"`(\w+)`", cell)}
    missing = sorted(set(agent_names()) - rows)
    assert not missing, f"docs/agents.md has no row for {missing}"
    # every chapter section the code cites is listed on the page
    cited = set()
    for f in _repo_files():
        for m in re.finditer(r"Ch\. 7a §(\d+(?:\.\d+)?)", f.read_text(encoding="utf-8")):
            cited.add(m.group(1))
    listed = set(re.findall(r"§(\d+(?:\.\d+)?)", text))
    assert cited, "no 'Ch. 7a §X' citation found: the scan is broken"
    assert cited <= listed, f"sections cited as Ch. 7a §X but not listed on docs/agents.md: {sorted(cited - listed)}"


def test_the_readme_is_short_and_every_relative_link_resolves() -> None:
    """README ≤ 200 lines (issue 25: results live in docs/), and no link of the README or of a
    docs/ page points at a file that is not there (the pages moved; their links were rewritten)."""
    readme = ROOT / "README.md"
    assert len(readme.read_text(encoding="utf-8").splitlines()) <= 200
    broken = []
    for page in [readme, *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text(encoding="utf-8")):
            if re.match(r"(https?:|mailto:|#)", target):
                continue
            if not (page.parent / target.split("#")[0]).exists():
                broken.append(f"{page.relative_to(ROOT)} → {target}")
    assert not broken, broken


def test_every_benchmark_command_in_the_docs_names_a_script_and_its_options() -> None:
    """Each ``python benchmarks/X.py --opt …`` quoted in the README or a docs/ page (the commands
    that reproduce a figure) names a script that exists, and each ``--opt`` is one of its options."""
    quoted = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        quoted += re.findall(r"python benchmarks/([a-z_]+)\.py([^`\n]*)", page.read_text(encoding="utf-8"))
    assert len(quoted) > 10
    missing = []
    for script, rest in quoted:
        path = ROOT / "benchmarks" / f"{script}.py"
        if not path.is_file():
            missing.append(f"benchmarks/{script}.py")
            continue
        source = path.read_text(encoding="utf-8")
        for sibling in re.findall(r"^(?:import|from) (\w+)", source, flags=re.M):  # shared option helpers
            if (ROOT / "benchmarks" / f"{sibling}.py").is_file():
                source += (ROOT / "benchmarks" / f"{sibling}.py").read_text(encoding="utf-8")
        for opt in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", rest.split("#")[0]):
            if f'"{opt}"' not in source and "bench_family" not in source:
                missing.append(f"benchmarks/{script}.py {opt}")
    assert not missing, missing


HEADLINE_PAGES = {"navigation": "navigation.md", "point mass": "point_mass.md", "reacher": "reacher.md"}
"""The README headline table's family labels → the committed family page each row is read from."""


def _page_rows(page: Path) -> dict[tuple[int, str], dict[str, str]]:
    """(d_a, agent) → the page's results-table row as column → cell (one task per d_a on these pages)."""
    lines = page.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| task | d_a | agent |"))
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = dict(zip(header, (c.strip() for c in line.strip("|").split("|")), strict=True))
        rows[(int(cells["d_a"]), cells["agent"].rstrip(" ‡"))] = cells
    return rows


def test_the_readme_headline_table_is_read_from_the_committed_pages() -> None:
    """Every `agent` score in the README's headline table is its page's IQM at that d_a (2 decimals),
    and a bracketed score is the page's reading at the low budget: a re-rendered page with a stale
    headline fails here."""
    lines = (ROOT / "README.md").read_text().splitlines()
    start = lines.index("| family | d_a = 2 | d_a = 8 |")
    checked = 0
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        family, *cells = (c.strip() for c in line.strip("|").split("|"))
        label = next(k for k in HEADLINE_PAGES if family.startswith(k))
        rows = _page_rows(ROOT / "leaderboards" / HEADLINE_PAGES[label])
        for d_a, cell in zip((2, 8), cells, strict=True):
            for agent, score, low in re.findall(r"`(\w+)` (-?\d+\.\d\d)(?: \[(-?\d+\.\d\d)\])?", cell):
                row = rows[(d_a, agent)]
                iqm = float(row["normalised IQM [95% CI]"].split()[0])
                assert abs(iqm - float(score)) <= 0.005 + 1e-9, \
                    f"README {family} d_a={d_a} {agent}: {score}, the page: {iqm}"
                if low:
                    page_low = float(row["normalised at the low budget"].split()[0])
                    assert abs(page_low - float(low)) <= 0.005 + 1e-9, \
                        f"README {family} d_a={d_a} {agent} low budget: {low}, the page: {page_low}"
                checked += 1
    assert checked >= 12, f"only {checked} headline scores found; has the table's format changed?"


def test_the_readme_all_task_ranking_is_the_summary_pages() -> None:
    """The README's "Over all six tasks" IQMs are leaderboards/summary.md's (2 decimals)."""
    text = (ROOT / "README.md").read_text()
    sentence = re.search(r"Over all six tasks: ([^.]*\.\d\d[^.]*(?:\.\d\d[^.]*)*)\.", text)
    assert sentence, "the README's all-task ranking is gone; update this test with it"
    summary = {}
    for line in (ROOT / "leaderboards" / "summary.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| ") and len(cells) > 3 and re.match(r"-?\d+\.\d+ \[", cells[3]):
            summary.setdefault(cells[0].rstrip(" ‡"), float(cells[3].split()[0]))
    found = re.findall(r"`(\w+)` (−?-?\d+\.\d\d)", sentence.group(1))
    assert len(found) >= 6, found
    for agent, score in found:
        assert abs(summary[agent] - float(score.replace("−", "-"))) <= 0.005 + 1e-9, (agent, score, summary[agent])
