"""--check at any size (issue 25): the memory estimate and the stability limit come from the
scene alone, before a particle is placed; a pour that cannot be placed is refused at once,
with why; the limit equals the one the run computes from every particle."""

from __future__ import annotations

import math
import selectors
import subprocess
import sys
import time
from pathlib import Path

import faultkit as fk
import pytest

from taichi_dem import Simulation, load_scene
from taichi_dem.cli import main

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "configs" / "packing.yaml"
TEN_MILLION = ["--set", "particles.0.count=10000000", "--set", "domain.ymax=null"]


def test_check_of_ten_million_particles_answers_before_placing_them(tmp_path):
    """--check of the packing scene with 1e7 particles in a 200 m x 200 m region (placing
    them takes minutes: about 40 us each): the line with the particle count, the stability
    limit and the memory estimate is printed while the particles are still being placed
    (within 60 s here, on a loaded 2-core machine), with the limit of the 149-particle scene
    (the limit depends on the radii, not on their number).

    Reference: the run's own limit for the shipped scene (Simulation.limit)."""
    cmd = [sys.executable, "-u", "-m", "taichi_dem", str(PACKING), "--check", *TEN_MILLION]
    cmd += ["--set", "particles.0.region=[-100,0,100,200]"]
    cmd += ["--set", "vessel.xmin=-100", "--set", "vessel.xmax=100"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=fk.env())  # fmt: skip
    line = ""
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stderr, selectors.EVENT_READ)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60 and sel.select(timeout=60 - (time.monotonic() - t0)):
                line = proc.stderr.readline()
                if "particles need about" in line or not line:
                    break
        still_placing = proc.poll() is None
    finally:
        proc.kill()
        proc.communicate()
    assert "packing: 10,000,000 particles" in line and "10,000,000 particles need about" in line
    assert still_placing and "placed and checked" not in line
    limit = Simulation(PACKING).limit.dt_limit
    assert f"(limit {limit:.3g} s, tangential mode" in line


@pytest.mark.parametrize(
    "region,radii,message",
    [
        ("[-1,0,1,2]", None, "they cover 397 of its area and no packing of discs covers more "
         "than 0.9069"),
        ("[-0.1,0,0.1,1.309]", "[0.005]", "they cover 0.6 of its area and random placement of "
         "equal discs jams at a coverage of 0.5472"),
    ],
    ids=["beyond-hexagonal", "equal-discs-beyond-jamming"],
)  # fmt: skip
def test_a_pour_that_cannot_be_placed_is_refused_at_once(capsys, region, radii, message):
    """A pour too dense to place: 1e7 particles covering 397 times their region (no packing
    of discs exceeds pi / (2 sqrt 3) = 0.9069), or 2000 equal discs at a coverage of 0.6
    (random sequential placement jams at 0.5472): exit 2 and one line naming
    particles.0.region and why, computed from the radii before any particle is placed.

    Reference: the densest packing of equal discs; the RSA jamming coverage of discs
    (Hinrichsen, Feder and Jossang 1986)."""
    extra = ["--set", f"particles.0.region={region}", "--set", "domain.ymax=null"]
    if radii:
        extra += ["--set", f"particles.0.radii={radii}", "--set", "particles.0.fractions=null"]
        n = round(0.6 * 0.2 * 1.309 / (math.pi * 0.005**2))
        extra += ["--set", f"particles.0.count={n}"]
    else:
        extra += ["--set", "particles.0.count=10000000"]
    assert main([str(PACKING), "--check", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    errors = [ln for ln in err if "error" in ln]
    assert len(errors) == 1 and "particles.0.region: cannot place" in errors[0]
    assert message in errors[0], errors[0]


def test_a_dense_but_possible_pour_warns_and_a_loose_one_does_not():
    """290 bidisperse discs of the packing scene in its region cover 0.607 of it: placeable in
    principle (below 0.9069), but beyond where random placement of equal discs jams, so
    --check warns that placing may fail; the shipped scene (149 discs, coverage 0.311) gets
    no such warning.

    Reference: coverage = sum of pi r^2 over the region's area (0.2 m x 0.38 m)."""
    from taichi_dem.preflight import check_pours

    area = 0.2 * 0.38
    cover = (99 * math.pi * 0.01**2 + 191 * math.pi * 0.005**2) / area
    assert cover == pytest.approx(0.6066, abs=1e-4)
    notes = check_pours(load_scene(PACKING, ["particles.0.count=290"]))
    assert len(notes) == 1 and "cover 0.607 of the region" in notes[0]
    assert "placing them may fail after a long search" in notes[0]
    assert check_pours(load_scene(PACKING)) == []
