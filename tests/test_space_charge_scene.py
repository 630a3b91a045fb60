"""configs/toner_space_charge.yaml as shipped, and shortened with its development outputs:
development.csv, development.png, fates.csv and the masses per area of the summary."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from taichi_dem import Simulation, load_scene
from taichi_dem.operations import Development, DevelopmentSeries, Run

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "configs" / "toner_space_charge.yaml"
LIMITS = ("space charge", "supply", "time")


def test_scene_loads_with_its_promises():
    """The scene as shipped: >= 1000 toner of mixed size and Q/M on the roll, several image
    periods in x, space charge (rows of point charges), images,
    adhesion and the dielectric OPC on, a DC bias."""
    s = load_scene(SCENE)
    g = s.particles[0]
    es = s.forces.electrostatic
    assert g.count is not None and g.count >= 1000
    assert g.radius_distribution is not None and g.charge_to_mass_distribution is not None
    assert (s.domain.xmax - s.domain.xmin) / (2 * es.half_period) >= 2
    sc = s.forces.space_charge
    assert sc is not None and sc.enabled and sc.image_force
    assert s.contact.adhesion is not None
    assert sc.charges == "rows" and es.photoconductor is not None
    assert es.v_high == es.v_low


@pytest.mark.slow
def test_development_series_of_a_shortened_scene(tmp_path):
    """200 toner over one image period for 30 us, with the development operations:
    development.csv has a row per sample, its last row's counts and masses per area equal
    the summary's, whose masses per area are those of fates.csv over the lengths of x
    times D (the 200 um image area times D, the other 200 um of the period outside), and
    development.png exists.
    Reference: the definitions (masses from the radii of fates.csv, to its 6 digits)."""
    sim = Simulation(
        SCENE,
        overrides=[
            "particles.0.count=200",
            "domain.xmin=-2.0e-4",
            "domain.xmax=2.0e-4",
            "particles.0.x_range=[-2.0e-4, 2.0e-4]",
            "forces.electrostatic.periods=null",
            "simulation.end_time=3e-5",
        ],
    )
    total = sim.scene.simulation.n_steps
    run = Run(sim, tmp_path, total)
    ops = [DevelopmentSeries(total // 50), Development()]
    for op in ops:
        op.attach(run)
        op.act(run)
    for _ in range(50):
        sim.advance(total // 50)
        ops[0].act(run)
    summary: dict = {}
    for op in ops:
        op.finish(run)
        summary.update(op.report(run))
    dev = summary["development"]
    assert (tmp_path / "development.png").stat().st_size > 0
    with (tmp_path / "development.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 51
    last = rows[-1]
    assert int(last["developed_count"]) == dev["image_area"]["count"]
    assert int(last["fog_count"]) == dev["fog"]["count"]
    assert int(last["on_roll"]) == dev["on_roll"]["count"]
    depth, b, two_l, rho = 6.4e-6, 100e-6, 400e-6, 1100.0
    with (tmp_path / "fates.csv").open() as fh:
        fates = list(csv.DictReader(fh))
    assert len(fates) == 200
    for fate, length, key in (("developed", 2 * b, "image_area"), ("fog", two_l - 2 * b, "fog")):
        m = sum(4 / 3 * math.pi * float(r["radius_m"]) ** 3 * rho for r in fates
                if r["fate"] == fate)  # fmt: skip
        assert dev[key]["mass_per_area_kg_m2"] == pytest.approx(m / (length * depth), rel=1e-5)
        assert float(last[f"{fate}_kg_m2"]) == pytest.approx(
            dev[key]["mass_per_area_kg_m2"], rel=1e-8
        )
    limits = summary["development_limits"]
    assert limits["mean_bias_V"] == pytest.approx(600.0)  # DC: the mean is the bias
    assert 0 < limits["limit_mean_bias_kg_m2"] == pytest.approx(limits["limit_v_high_kg_m2"])
    (area,) = limits["areas"]
    assert area["width_m"] == pytest.approx(2 * b) and area["limit"] in LIMITS
