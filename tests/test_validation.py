"""The speed-against-error validation harness (``python -m validation --quick``) end to end."""

from __future__ import annotations

import json
import re

import pytest
import taichi as ti

import validation

CASE_FILES = {
    "head_on": "impact_head_on.png",
    "oblique": "impact_oblique.png",
    "packing": "packing.png",
    "toner": "toner.png",
    "field": "field.png",
}


@pytest.mark.slow
def test_quick_validation_writes_tables_numbers_plots_and_converges(tmp_path):
    """The quick report writes report.md (one table per case), report.json and one PNG per
    case; the float64 Hertz contact-time error shrinks as dt shrinks; Taichi is left in
    float64 for the rest of the session.

    Reference for the convergence check: Hertz impact theory (Johnson 1985, 11.4),
    t_c = 2.868 (m*^2/(R* E*^2 v))^(1/5); symplectic Euler converges to it as dt -> 0.
    """
    assert validation.main(["--quick", "--out", str(tmp_path)]) == 0

    for name in ["report.md", "report.json", *CASE_FILES.values()]:
        assert (tmp_path / name).stat().st_size > 0, name
    for name in CASE_FILES.values():
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name

    md = (tmp_path / "report.md").read_text()
    sections = re.split(r"^## ", md, flags=re.M)[1:]
    assert len(sections) == len(CASE_FILES)
    for sec in sections:
        separators = re.findall(r"^\|(?:---\|)+$", sec, flags=re.M)
        assert len(separators) == 1, sec.splitlines()[0]
        assert "**What this means.**" in sec

    data = json.loads((tmp_path / "report.json").read_text())
    assert set(data["cases"]) == set(CASE_FILES)
    for case in data["cases"].values():
        for row in case["rows"] if isinstance(case, dict) else []:
            t = row["timing"]
            assert 0 < t["min_s"] <= t["median_s"] <= t["max_s"]

    hertz = sorted(
        (
            r
            for r in data["cases"]["head_on"]["rows"]
            if r["variant"] == "hertz" and r["precision"] == "float64"
        ),
        key=lambda r: r["dt_frac"],
    )
    assert len(hertz) >= 3
    err = [r["errors"]["t_c"] for r in hertz]
    assert err[0] < err[-1]
    assert all(a < b for a, b in zip(err, err[1:])), err  # monotone in dt
    assert err[0] < 1e-3  # dt = 0.02 of the limit: ~130 steps per contact
    assert all(r["reproducible"] for r in data["cases"]["head_on"]["rows"])

    assert ti.lang.impl.current_cfg().default_fp == ti.f64
