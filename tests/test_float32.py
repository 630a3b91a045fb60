"""float32 beds: positions kept relative to lattice points (see taichi_dem.partition)."""

from __future__ import annotations

import numpy as np
import pytest

from taichi_dem import Simulation
from taichi_dem.beds import bed_particles, bed_scene
from taichi_dem.runtime import init_taichi

OFFSET = 100.0  # m: the bed's vessel spans x = 100 m .. 100.5 m


def _bed(precision: str, state: dict | None = None) -> Simulation:
    p, width = bed_particles(300, seed=3, small_fraction=0.0)
    p.x[:] += OFFSET
    if state is not None:
        for k in ("x", "y", "vx", "vy", "omega"):
            getattr(p, k)[:] = state[k]
    s = bed_scene(width, precision)
    s["vessel"].update({"xmin": OFFSET, "xmax": OFFSET + width})
    return Simulation(s, particles=p)


@pytest.mark.slow
def test_settled_bed_keeps_its_contacts_in_float32():
    """A 300-bead bed (Table 1 glass, 10 mm) settled in float64 in a vessel 100 m from the
    origin, continued for 10,000 steps in float32 and in float64 from the same state: the
    float32 run keeps the contacts (within 1% of the float64 count, ~2.8 per bead; measured
    0.4%), its largest overlap (within 3%, ~3e-4 of the radius: 3 um, 0.4 float32 spacings
    at 100 m; measured 1%), and stays at rest (kinetic energy within a factor 3 of
    float64's). With absolute float32 positions (the engine before local frames) the same
    test lost 20% of the contacts, the largest overlap grew 80-fold and the kinetic energy
    3e7-fold.

    Reference: the float64 continuation of the same settled state."""
    try:
        init_taichi("cpu", "float64")
        settle = _bed("float64")
        settle.advance(120_000)  # to rest: kinetic energy ~1e-23 J
        state = settle.state()
        out = {}
        for prec in ("float32", "float64"):
            sim = _bed(prec, state)
            sim.advance(10_000)
            out[prec] = (sim.diagnostics(), sim.kinetic_energy(), sim.state())
    finally:
        init_taichi("cpu", "float64")
    (d32, ke32, s32), (d64, ke64, s64) = out["float32"], out["float64"]
    assert d64["contacts"] / 300 > 2.5
    assert abs(d32["contacts"] - d64["contacts"]) <= 0.01 * d64["contacts"]
    assert abs(d32["max_overlap_ratio"] / d64["max_overlap_ratio"] - 1) < 0.03
    assert ke32 < 3 * ke64 + 1e-12
    assert np.abs(s32["y"] - s64["y"]).max() < 1e-4


@pytest.mark.slow
def test_space_charge_in_float32_far_from_the_origin():
    """Space charge (forces.space_charge) on two toner 6.5 um apart (just touching) and on
    pairs across the periodic seam, in a box whose origin is 1 m from x = 0: in float32 the
    force equals q E of the float64 strip Green's function (taichi_dem.strip_field, checked
    against the image series in test_strip_field.py) within 1e-5 of the pair's largest force
    component (measured 1.3e-6: float32 sums). The stage reads positions as
    (lattice point - x0) + offset, so nothing is rounded at the scale of 1 m; from absolute
    float32 positions the separation of the touching pair would be resolved to only 6e-8 m
    (1% of it).

    Reference: taichi_dem.strip_field.field_at_particles in float64."""
    from test_space_charge_engine import TONER, applied_force, quiet_gap, reference_force

    x0, width = 1.0, 400e-6
    items = "{x: 1.0, y: 5.0e-5, radius: 4.0e-6}, {x: 1.0002, y: 5.0e-5, radius: 2.5e-6}"
    over = quiet_gap(items, width, ("simulation.precision=float32",), centre=x0 + width / 2)
    touch = 4e-6 + 2.5e-6 + 1e-9
    cases = [  # (x1, y1, x2, y2) relative to the box origin, m
        (200e-6, 50e-6, 200e-6 + touch, 50e-6),
        (150e-6, 100e-6, 150e-6, 100e-6 + touch),
        (3e-6, 50e-6, width - 3.6e-6, 52e-6),  # 7 um across the seam
        (10e-6, 30e-6, 31e-6, 40e-6),  # beyond the near cut-off: far modes
    ]
    try:
        sim = Simulation(TONER, overrides=over)
        worst = 0.0
        for x1, y1, x2, y2 in cases:
            x, y = np.array([x1, x2]) + x0, np.array([y1, y2])
            f, ref = applied_force(sim, x, y), reference_force(sim, x, y)
            for i in range(2):
                err = np.abs(f[i] - ref[i]).max() / np.abs(ref[i]).max()
                worst = max(worst, err)
                assert err < 1e-5, (x1, y1, x2, y2, i, f[i], ref[i])
        print(f"\nfloat32 space charge at x0 = 1 m: worst relative error {worst:.1e}")
    finally:
        init_taichi("cpu", "float64")
