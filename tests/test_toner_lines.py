"""configs/toner_lines.yaml: lines of 1, 2, 4 and 8 pixels at 600 dpi and a solid area on one
OPC period, as shipped and shortened, with development_areas.csv / .png."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from taichi_dem import load_scene
from taichi_dem.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "configs" / "toner_lines.yaml"
PX = 25.4e-3 / 600.0  # m: one pixel at 600 dpi


def test_scene_loads_with_its_promises():
    """The scene as shipped: one OPC period holding lines of 1, 2, 4, 8 px at 600 dpi and a
    solid area, the dielectric OPC, rows of point charges from a stated supply, one roll
    period; small enough to run in minutes (1200 toner, 50,000 steps)."""
    s = load_scene(SCENE)
    es = s.forces.electrostatic
    li = es.latent_image
    assert li.kind == "lines" and list(li.lines_px) == [1, 2, 4, 8] and li.dpi == 600.0
    assert li.solid_width > 8 * PX
    assert s.domain.xmax - s.domain.xmin == pytest.approx(2 * es.half_period)
    assert es.photoconductor is not None and es.method == "closed_form"
    assert s.forces.space_charge.supply_mass_per_area is not None
    assert s.particles[0].count * s.simulation.n_steps <= 1200 * 50_000


def test_check_resolves_the_depth_from_the_supply(capsys):
    """--check of a scene whose depth comes from supply_mass_per_area: the stability limit is
    that of the contacts (the depth, known only once the pour is placed, does not enter it),
    so --check passes and prints the limit (it stopped with "depth is not resolved")."""
    assert main([str(SCENE), "--check"]) == 0
    err = capsys.readouterr().err
    assert "tangential mode" in err and "placed and checked" in err


@pytest.mark.slow  # compiles the engine with rows, the layer and the closed-form field
def test_shortened_lines_scene_writes_mass_per_area_of_each_line(tmp_path):
    """300 toner for 80 us from the CLI: development_areas.csv has one row per line (1, 2, 4,
    8 px) and the solid (400 um), in that order of width, and development_areas.png exists;
    each row's developed mass per area is that of the final state: the toner that fates.csv
    calls developed whose centre (state_final.npz) lies in the area, their masses from
    their radii (rho = 1100 kg/m^3), over the area's width times the depth of the summary.
    Reference: the definitions, recomputed from the written state (to the CSV's 6 digits)."""
    out = tmp_path / "lines"
    rc = main([str(SCENE), "--set", "particles.0.count=300", "--set",
               "forces.electrostatic.periods=null", "--set", "simulation.end_time=8e-5",
               "--set", "output.frames=2", "--set", "output.video=false",
               "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    assert (out / "development_areas.png").stat().st_size > 0
    with (out / "development_areas.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    widths = [float(r["width_m"]) for r in rows]
    assert widths == pytest.approx([PX, 2 * PX, 4 * PX, 8 * PX, 400e-6], rel=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    depth = summary["development_limits"]["depth_m"]
    state = np.load(out / "state_final.npz")
    with (out / "fates.csv").open() as fh:
        fates = list(csv.DictReader(fh))
    developed = np.array([f["fate"] == "developed" for f in fates])
    x = state["x"]
    mass = 4 / 3 * math.pi * state["radius"] ** 3 * 1100.0
    for r in rows:
        a, b = float(r["start_m"]), float(r["end_m"])
        inside = developed & (x >= a) & (x < b)
        ref = mass[inside].sum() / ((b - a) * depth) * 100.0  # kg/m^2 -> mg/cm^2
        assert float(r["developed_mg_cm2"]) == pytest.approx(ref, rel=1e-5, abs=1e-12)
        assert int(r["developed"]) == int(inside.sum())
        assert r["limit"] in ("space charge", "supply", "time")
    assert sum(int(r["developed"]) for r in rows) > 0
