"""Warnings that are true (issue 25): each warning the summary can carry fires where it must
and stays silent where it must not, including scenes at the edges of what a force supplies
(no gravity, zero or tiny charges, adhesion only, the toner's own field only).

Where each warning is tested: divergence (test_trust: fires; here: silent at the edges),
overlap beyond contact.max_overlap_ratio (here), float32 resolution (test_trust, both),
lost particles (test_assumptions, both), a removed video (test_full_disk: fires;
test_resume_outputs: silent), damaged time-series rows and missing samples (test_damaged:
fire; test_resume_outputs: silent), frames missing before a resume (here), a pour too dense
to place (test_check_size, both)."""

from __future__ import annotations

import json
from pathlib import Path

import faultkit as fk
import pytest
from conftest import scene

from taichi_dem.cli import main

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"
QUIET = {"frames": 1, "png": False, "video": False, "fps": None, "timeseries_samples": 20}
R = 1e-3


def _summary(tmp_path, s, *extra):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(s))
    out = tmp_path / "o"
    assert main([str(path), "--quiet", "--out", str(out), *extra]) == 0
    return json.loads((out / "summary.json").read_text())


def _energy_warnings(summary):
    return [w for w in summary.get("warnings", []) if "kinetic energy reached" in w]


def test_no_gravity_overlapping_start_does_not_warn_of_divergence(tmp_path):
    """Two beads at rest overlapping by 1e-5 m (2 % of R*), no gravity, no field: the
    elastic energy of the overlap becomes kinetic energy; that is what the scene holds, not
    a divergence (the bound before counted only kinetic energy, gravity and the field: 0).

    Reference: the Hertz energy of the overlap, (8/15) E* sqrt(R*) delta^2.5 = 9.8e-6 J."""
    items = [{"x": 0.0, "y": 0.01, "radius": R}, {"x": 2 * R - 1e-5, "y": 0.01, "radius": R}]
    s = scene(items, 1e-7, 20_000, output=QUIET)
    summary = _summary(tmp_path, s)
    assert summary["max_kinetic_energy_J"] > 1e-15  # the overlap did push them apart
    assert _energy_warnings(summary) == [] and "warnings" not in summary


def test_adhesion_only_does_not_warn_of_divergence(tmp_path):
    """Two beads barely touching (1e-7 m) with DMT adhesion (w = 0.05 J/m^2) and nothing
    else: adhesion pulls them together (kinetic energy from zero): no warning."""
    items = [{"x": 0.0, "y": 0.01, "radius": R}, {"x": 2 * R - 1e-7, "y": 0.01, "radius": R}]
    s = scene(items, 1e-7, 20_000, output=QUIET, contact={"adhesion": {"work_of_adhesion": 0.05}})
    summary = _summary(tmp_path, s)
    assert summary["max_kinetic_energy_J"] > 1e-15
    assert "warnings" not in summary, summary.get("warnings")


@pytest.mark.slow
@pytest.mark.parametrize("qm", [0.0, 1e-12], ids=["zero-charge", "tiny-charge"])
def test_toner_with_zero_or_tiny_charge_does_not_warn(tmp_path, qm):
    """The toner scene (2,000 steps) with Q/M = 0 or 1e-12 C/kg: the field supplies nothing
    or next to nothing; no divergence warning (nor any other)."""
    over = [
        "forces.electrostatic.periods=null",
        "simulation.end_time=2e-5",
        f"particles.0.charge_to_mass={qm}",
        "output.png=false",
        "output.video=false",
        "output.fps=null",
        "output.timeseries_samples=20",
    ]
    out = tmp_path / "o"
    args = [a for o in over for a in ("--set", o)]
    assert main([str(TONER), "--quiet", "--out", str(out), *args]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert _energy_warnings(summary) == [], summary.get("warnings")


@pytest.mark.slow
def test_the_toners_own_field_alone_does_not_warn(tmp_path):
    """configs/toner_space_charge.yaml (its kernels compiled by its own tests) with one
    charged toner (q = 5.9e-15 C, r = 4 um) at y = 60 um in the 200 um gap and all electrode
    potentials 0: only its image force (lambda^2-scaled, cot(pi y / h)) acts, pulling it
    towards the OPC; the kinetic energy it gains comes from its image energy, which the bound
    includes: no divergence warning.

    Reference: the image energy q lambda / (4 pi eps0) ln(1 / sin(pi r / h))."""
    import yaml

    s = yaml.safe_load((ROOT / "configs" / "toner_space_charge.yaml").read_text())
    s["simulation"].pop("seed")
    es = s["forces"]["electrostatic"]
    es.update({"v_high": 0.0, "v_low": 0.0, "v_charge": 0.0, "periods": None})
    s["simulation"]["end_time"] = 2e-5
    s["particles"] = [
        {"kind": "list", "material": "toner",
         "items": [{"x": 0.0, "y": 6e-5, "radius": 4e-6, "charge": 5.9e-15}]}
    ]  # fmt: skip
    s["output"] = {"frames": 1, "png": False, "video": False, "timeseries_samples": 20}
    summary = _summary(tmp_path, s)
    assert summary["max_kinetic_energy_J"] > 1e-17  # it moved
    assert _energy_warnings(summary) == [], summary.get("warnings")


def test_overlap_beyond_the_ratio_warns_and_within_it_does_not(tmp_path):
    """Two beads dropped onto the floor (landing overlaps of about 1e-5 of the radius): with
    contact.max_overlap_ratio = 1e-6 the overlap exceeds the ratio the dt limit assumes and
    the summary warns, naming the key; with the default 0.05 it does not.

    Reference: the run's own largest overlap / radius (summary max_overlap_over_radius)."""
    s = fk.tiny(steps=20_000, output=QUIET, contact={"max_overlap_ratio": 1e-6})
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
    a = _summary(tmp_path / "a", s)
    assert a["max_overlap_over_radius"] > 1e-6
    assert any("exceeded contact.max_overlap_ratio = 1e-06" in w for w in a["warnings"])
    s["contact"] = {}
    b = _summary(tmp_path / "b", s)
    assert b["max_overlap_over_radius"] < 0.05 and "warnings" not in b


def test_frames_switched_on_at_resume_warn_that_earlier_ones_are_missing(tmp_path, capsys):
    """A run without PNG frames resumed with output.png=true: the frames before the
    checkpoint cannot be drawn any more; the summary says how many are missing and why."""
    s = fk.tiny(output={"png": False, "video": False, "fps": None})
    path = fk.write_scene(tmp_path, s)
    out = tmp_path / "o"
    assert main([str(path), "--quiet", "--out", str(out)]) == 0
    over = ["--set", "simulation.steps=800", "--set", "output.png=true"]
    assert main([str(path), "--quiet", "--resume", str(out), *over]) == 0
    summary = json.loads((out / "summary.json").read_text())
    warned = [w for w in summary["warnings"] if w.startswith("frames/ lacks")]
    assert warned == ["frames/ lacks 2 of the 2 frames before step 400 (first missing: "
                      "frame_00000.png): output.png was off"]  # fmt: skip


def _spoil_missing_timeseries(out):
    (out / "timeseries.csv").unlink()


def _spoil_video(out):
    (out / "tiny.mp4").write_bytes(b"not a video")


def _spoil_pvd(out):
    (out / "particles.pvd").write_text("<VTKFile><Collection><DataSet")


@pytest.mark.parametrize(
    "first,spoil,later,message",
    [
        ({}, _spoil_missing_timeseries, [],
         "timeseries.csv was missing: the samples before step 400 are not in it"),
        ({}, None, ["output.video=true", "output.fps=10"],
         "tiny.mp4 starts at step 400: the earlier run wrote no video"),
        ({"video": True, "fps": 10}, _spoil_video, [],
         "tiny.mp4: the earlier video could not be read"),
        ({}, None, ["output.vtk=true"],
         "vtk/ lacks 2 frames before step 400 (first missing: particles_00000.vtu)"),
        ({"vtk": True}, _spoil_pvd, [], "particles.pvd could not be read"),
    ],
    ids=["timeseries-missing", "video-switched-on", "video-unreadable", "vtk-switched-on",
         "pvd-damaged"],
)  # fmt: skip
def test_what_a_resumed_run_cannot_carry_on_is_named(tmp_path, first, spoil, later, message):
    """A completed 400-step run (no PNG frames) resumed to 800 steps after its time series
    was deleted, with a video or VTK frames switched on that it did not write, or with its
    video or .pvd index damaged: the run completes and a warning in summary.json says what
    is missing (the resume tests of every output combination show none without a cause)."""
    out_keys = {"png": False, "video": False, "fps": None, **first}
    path = fk.write_scene(tmp_path, fk.tiny(output=out_keys))
    out = tmp_path / "o"
    assert main([str(path), "--quiet", "--out", str(out)]) == 0
    if spoil is not None:
        spoil(out)
    args = [a for o in ["simulation.steps=800", *later] for a in ("--set", o)]
    assert main([str(path), "--quiet", "--resume", str(out), *args]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert any(message in w for w in summary.get("warnings", [])), summary.get("warnings")
