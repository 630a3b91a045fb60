"""The README and docs/: short, linked, their generated figures from one source, their code runs."""

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from readme_table import TARGETS, block  # noqa: E402

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)|<img src=\"([^\"]+)\"")


def _pages() -> list[Path]:
    """README, CHANGELOG and docs/, but not the log's entries: they are kept verbatim, with
    the links of the page they were written in."""
    log = ROOT / "docs" / "performance" / "log"
    docs = [p for p in sorted((ROOT / "docs").rglob("*.md")) if p.parent != log]
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", *docs, log / "README.md"]


def test_readme_is_read_in_five_minutes():
    """Reference: issue 26's limit for the README, about 250 lines at most."""
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= 250, f"README.md has {n} lines; the limit is 250 (move detail to docs/)"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    """Reference: the file system. Every relative link and picture of the page (README,
    CHANGELOG and every page under docs/) names a file or folder that exists."""
    missing = []
    for md, img in LINK.findall(page.read_text()):
        target = md or img
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue  # a URL or an anchor of the page itself
        path = (page.parent / target.split("#", 1)[0]).resolve()
        if not path.exists():
            missing.append(target)
    assert not missing, f"{page.relative_to(ROOT)}: links to missing files {missing}"


def test_readme_speed_table_is_the_performance_pages():
    """Reference: docs/performance/README.md, generated from the same bench.json
    (benchmarks/readme_table.py). Every line of the README's generated block but its first
    (which lists the dates of every table of the JSON) appears in the performance page's
    block, so the README's table, its notes and its run line (date, commit) are those of the
    latest generated tables, not typed or left behind."""
    pages = {rel: block((ROOT / rel).read_text(), rel) for rel in TARGETS}
    readme, perf = pages["README.md"], pages["docs/performance/README.md"]
    lines = [x for x in readme.splitlines()[1:] if x.strip()]
    assert lines, "README.md: the generated speed block is empty"
    assert any(x.startswith("| ") for x in lines) and any("commit" in x for x in lines)
    absent = [x for x in lines if x not in perf.splitlines()]
    assert not absent, f"README.md's speed block differs from the performance page: {absent[:2]}"
    assert readme.splitlines()[0] == perf.splitlines()[0]  # the same JSON: the same dates


def test_readme_pictures_are_small():
    """The README's pictures are committed PNGs under docs/images/ of at most 100 KB each
    (renders are never committed)."""
    pics = re.findall(r'<img src="([^"]+)"', (ROOT / "README.md").read_text())
    assert pics, "README.md shows no picture"
    for rel in pics:
        path = ROOT / rel
        assert rel.startswith("docs/images/") and path.suffix == ".png", rel
        assert path.stat().st_size <= 100_000, f"{rel}: {path.stat().st_size} bytes"


def test_log_entries_are_indexed():
    """Reference: the file system. Every dated entry of docs/performance/log/ has a row in
    its index, and every row names an entry that exists."""
    log = ROOT / "docs" / "performance" / "log"
    index = (log / "README.md").read_text()
    entries = {p.name for p in log.glob("*.md")} - {"README.md"}
    assert entries, "docs/performance/log/ has no entries"
    linked = set(re.findall(r"\]\(([^)]+\.md)\)", index)) - {"../README.md"}
    assert entries == linked, f"not indexed: {entries - linked}; no such entry: {linked - entries}"
    for name in entries:
        assert re.match(r"\d{4}-\d{2}-\d{2}-", name), f"{name}: a log entry starts with its date"


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path):
    """Reference: the README's own example, run as a script in a fresh interpreter (as a user
    pastes it into a file): it exits 0 and run_scene writes the command line's outputs, whose
    summary.json reports the scene's 0.05 s."""
    import json
    import os
    import subprocess

    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S)
    assert code, "README.md has no Python example"
    out = tmp_path / "mine"
    script = tmp_path / "example.py"
    script.write_text(code.group(1).replace('"renders/mine"', repr(str(out))))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run(
        [sys.executable, str(script)], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["simulated_time_s"] == pytest.approx(0.05, rel=1e-9)


def test_one_version_from_one_place():
    """Reference: pyproject.toml declares the version dynamic, read from
    taichi_dem.__version__ (written nowhere else), and the CHANGELOG's newest release heading
    is that version."""
    import tomllib

    import taichi_dem

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "taichi_dem.__version__"
    releases = re.findall(r"^## (\d+\.\d+\.\d+)", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert releases and releases[0] == taichi_dem.__version__
