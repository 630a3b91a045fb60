"""Rewrite the generated benchmark blocks of README.md and docs/performance/README.md from the
benchmark's JSON (renders/bench/bench.json).

    python benchmarks/readme_table.py            # after python benchmarks/bench.py
    python benchmarks/readme_table.py --check    # exit 1 when a page is not up to date

Each page has one block between the lines ``<!-- bench:begin -->`` and ``<!-- bench:end -->``;
everything between them is generated, nothing else is touched. README.md shows one table (the
scenes end to end, :data:`README_ORDER`), docs/performance/README.md every table (:data:`ORDER`);
each table's run line names its date and commit. Dated measurements that a regeneration
replaces belong in docs/performance/log/ (copied there verbatim, by hand, before rewriting).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_table import render_document  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"
#: the order of the tables in docs/performance/README.md and in bench.md
ORDER = ["cli", "api", "beds", "scaling", "float32", "lammps", "ratio", "compile", "field"]
#: the one table of README.md
README_ORDER = ["cli"]
#: the pages with a generated block (relative to the repository root) and their tables
TARGETS: dict[str, list[str]] = {
    "README.md": README_ORDER,
    "docs/performance/README.md": ORDER,
}


def block(text: str, where: str = "README.md") -> str:
    """The generated block of a page (between the markers, without them)."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise SystemExit(f"{where}: no '{BEGIN}' ... '{END}' block; add both marker lines")
    return text[i + len(BEGIN) : j].strip("\n")


def rewritten(
    readme_text: str, doc: dict[str, Any], where: str = "README.md", order: list[str] | None = None
) -> str:
    """readme_text with its bench block replaced by the tables of doc (``order``: which tables,
    in that order; default :data:`ORDER`)."""
    block(readme_text, where)  # refuses a page without the markers
    i, j = readme_text.find(BEGIN), readme_text.find(END)
    body = render_document(doc, ORDER if order is None else order, level=3)
    return readme_text[: i + len(BEGIN)] + "\n" + body + "\n" + readme_text[j:]


def rewrite_targets(doc: dict[str, Any], root: Path = ROOT, check: bool = False) -> list[str]:
    """Rewrite (or, with check, only compare) every page of :data:`TARGETS` from doc; returns
    the pages that changed (check: that differ)."""
    changed = []
    for rel, order in TARGETS.items():
        page = root / rel
        text = page.read_text()
        new = rewritten(text, doc, rel, order)
        if new != text:
            changed.append(rel)
            if not check:
                page.write_text(new)
    return changed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=ROOT / "renders" / "bench" / "bench.json")
    ap.add_argument("--check", action="store_true", help="only check; exit 1 if out of date")
    a = ap.parse_args()
    if not a.json.is_file():
        raise SystemExit(f"--json {a.json}: no such file; run python benchmarks/bench.py first")
    doc = json.loads(a.json.read_text())
    changed = rewrite_targets(doc, check=a.check)
    if a.check:
        for rel in changed:
            print(f"{rel}: the benchmark block differs from {a.json}", file=sys.stderr)
        sys.exit(1 if changed else 0)
    for rel in changed:
        print(f"rewrote the benchmark block of {rel} from {a.json}")
    if not changed:
        print(f"the benchmark blocks are those of {a.json}")


if __name__ == "__main__":
    main()
