"""The README's benchmark block is generated from the benchmark's JSON (benchmarks/)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from bench_table import Table, render_document  # noqa: E402
from readme_table import BEGIN, END, ORDER, rewritten  # noqa: E402


def _doc() -> dict:
    t = Table("beds", "Beds", ["particles", "rate"], live=False)
    t.add(["1,000", "12.3 (11.0-13.1)"], {"particles": 1000})
    t.note("a note")
    t.run.update({"date": "2026-01-01 00:00", "commit": "abc", "load_start": 0.5,
                  "load_end": 0.7, "seconds": 3.0})  # fmt: skip
    return {"machine": {"cpu": "x", "cpus": 2}, "tables": {"beds": t.as_dict()}}


def test_block_replaced_between_markers_only():
    """Reference: the text outside the markers is unchanged byte for byte, and the block is
    render_document of the JSON (an independent call); a second rewrite changes nothing."""
    head, tail = "# Title\n\n## Benchmarks\n\nintro\n\n", "\n\n## Next\n\ntext\n"
    text = f"{head}{BEGIN}\nold table\n{END}{tail}"
    doc = _doc()
    new = rewritten(text, doc)
    assert new.startswith(head + BEGIN + "\n") and new.endswith(END + tail)
    block = new[len(head) + len(BEGIN) + 1 : -len(END + tail) - 1]
    assert block == render_document(doc, ORDER, level=3)
    assert "| 1,000 | 12.3 (11.0-13.1) |" in block and "old table" not in new
    assert rewritten(new, doc) == new


def test_missing_markers_named():
    """Reference: a README without the markers is refused with a line naming the file and
    both markers."""
    with pytest.raises(SystemExit, match="bench:begin"):
        rewritten("# no markers\n", _doc(), "README.md")


def test_table_json_round_trip():
    """Reference: Table.from_dict(as_dict()) renders the same Markdown (bench.json keeps all
    that bench.md shows)."""
    t = Table.from_dict(_doc()["tables"]["beds"])
    assert Table.from_dict(t.as_dict()).markdown() == t.markdown()
    assert t.markdown().splitlines()[0] == "### Beds"
