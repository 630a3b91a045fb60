"""Rewrite the benchmark block of README.md from the benchmark's JSON (renders/bench/bench.json).

    python benchmarks/readme_table.py            # after python benchmarks/bench.py
    python benchmarks/readme_table.py --check    # exit 1 when README.md is not up to date

The block lies between the lines ``<!-- bench:begin -->`` and ``<!-- bench:end -->`` of the
README's Benchmarks section; everything between them is generated, nothing else is touched.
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
#: the order of the tables in the README and in bench.md
ORDER = ["cli", "api", "beds", "scaling", "float32", "lammps", "ratio", "compile", "field"]


def rewritten(readme_text: str, doc: dict[str, Any], where: str = "README.md") -> str:
    """readme_text with its bench block replaced by the tables of doc."""
    i, j = readme_text.find(BEGIN), readme_text.find(END)
    if i < 0 or j < i:
        raise SystemExit(
            f"{where}: no '{BEGIN}' ... '{END}' block; add both marker lines to its "
            "Benchmarks section"
        )
    block = render_document(doc, ORDER, level=3)
    return readme_text[: i + len(BEGIN)] + "\n" + block + "\n" + readme_text[j:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=ROOT / "renders" / "bench" / "bench.json")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    ap.add_argument("--check", action="store_true", help="only check; exit 1 if out of date")
    a = ap.parse_args()
    if not a.json.is_file():
        raise SystemExit(f"--json {a.json}: no such file; run python benchmarks/bench.py first")
    doc = json.loads(a.json.read_text())
    text = a.readme.read_text()
    new = rewritten(text, doc, str(a.readme))
    if a.check:
        if new != text:
            print(f"{a.readme}: the benchmark block differs from {a.json}", file=sys.stderr)
            sys.exit(1)
        return
    a.readme.write_text(new)
    print(f"rewrote the benchmark block of {a.readme} from {a.json}")


if __name__ == "__main__":
    main()
