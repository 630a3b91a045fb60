"""forces.space_charge with rows of point charges and the dielectric OPC, in the engine.

The force the engine applies (read from one step, as in test_space_charge_engine) against the
float64 reference of taichi_dem.strip_field with the same model (its rows checked against the
3D point-charge image series with copies along z in test_point_rows.py, its layer against an
FD Poisson solve with the layer and the layered 3D eigenmode series in test_layered_strip.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_space_charge_engine import DRAG, TONER, H, applied_force

from taichi_dem import Simulation, load_scene
from taichi_dem import layered_strip as ls
from taichi_dem import strip_field as sf
from taichi_dem.forces.space_charge import space_charge_setup

T_ROW = 6.4e-6  # one diameter of 6.4 um toner
OPC = "forces.electrostatic.photoconductor={thickness: 2.0e-5, relative_permittivity: 3.0}"


def gap_scene(
    items: str, width: float, extra: tuple[str, ...] = (), t_row: float = T_ROW
) -> list[str]:
    """The toner scene with the given particles, no applied field, a periodic box
    [-width/2, width/2), space charge with rows (depth t_row) and drag."""
    return [
        f"particles=[{{kind: list, material: toner, charge_to_mass: 0.02, items: [{items}]}}]",
        "forces.electrostatic.v_charge=0.0",
        "forces.electrostatic.v_high=0.0",
        "forces.electrostatic.v_low=0.0",
        "forces.electrostatic.periods=null",
        "simulation.steps=1",
        "simulation.seed=null",
        f"domain.xmin={-width / 2}",
        f"domain.xmax={width / 2}",
        f"forces.space_charge={{depth: {t_row}}}",
        DRAG,
        *extra,
    ]


def reference(sim: Simulation, x: np.ndarray, y: np.ndarray, layer: bool) -> np.ndarray:
    """q E of strip_field's rows (and layer) model: all pairs, copies, images, float64."""
    d = sim.scene.domain
    geom = sf.StripGeometry(
        H, d.xmax - d.xmin, layer=ls.Layer(20e-6, 3.0) if layer else None, row_spacing_m=T_ROW
    )
    q = sim.model.charge
    return q[:, None] * sf.field_at_particles(np.stack([x - d.xmin, y], 1), q / T_ROW, geom)


PAIR = "{x: 0.0, y: 5.0e-5, radius: 4.0e-6}, {x: 1.0e-5, y: 5.0e-5, radius: 2.5e-6}"
R1, R2 = 4e-6, 2.5e-6
TOUCH = R1 + R2 + 1e-9
CASES = [  # (x1, y1, x2, y2): touching to 3 h, near each plate and mid-gap, across the seam
    (0.0, R1 + 1e-9, TOUCH, R2 + 1e-9),
    (0.0, R1 + 1e-9, 0.0, R1 + TOUCH),
    (0.0, 100e-6, TOUCH, 100e-6),
    (0.0, H - R1 - 1e-9, TOUCH, H - R2 - 1e-9),
    (0.0, 30e-6, 21e-6, 40e-6),
    (0.0, 80e-6, 45e-6, 30e-6),
    (0.0, 30e-6, 0.5 * H, 60e-6),
    (0.0, 20e-6, 2 * H, 40e-6),
    (0.0, 100e-6, 3 * H, 110e-6),
    (-0.8e-3 + 3e-6, 50e-6, 0.8e-3 - 3.6e-6, 52e-6),
]


@pytest.mark.parametrize("layer", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_pair_forces_of_rows_equal_the_reference(layer):
    """Two toner as rows of point charges (T = 6.4 um), over the bare conductor and over the
    20 um, kappa = 3 OPC layer, in a 1.6 mm box: the engine's force on each equals the
    reference within 1e-4 relative (issue: 1e-4), from touching to 3 h. Measured: 5e-8 (the
    tolerance 1e-4 per far source and the tables' interpolation)."""
    sim = Simulation(TONER, overrides=gap_scene(PAIR, 1.6e-3, (OPC,) if layer else ()))
    worst = 0.0
    for x1, y1, x2, y2 in CASES:
        x, y = np.array([x1, x2]), np.array([y1, y2])
        f = applied_force(sim, x, y)
        ref = reference(sim, x, y, layer)
        for i in range(2):
            err = np.abs(f[i] - ref[i]).max() / np.abs(ref[i]).max()
            worst = max(worst, err)
            assert err < 1e-4, (x1, y1, x2, y2, i, f[i], ref[i])
    print(f"\nrows, layer {layer}: worst relative error {worst:.1e}")


@pytest.mark.slow  # compiles the engine with rows (a minute)
@pytest.mark.parametrize("t_row", [T_ROW, 10 * T_ROW])
def test_engine_rows_match_the_point_charge_image_series(t_row):
    """The engine's force on two toner as rows of point charges between the grounded plates,
    for a row spacing of one diameter (6.4 um) and of ten, against the 3D point charges
    themselves: copies along z at the spacing within 9 h, images +-y0 + 2 n h
    (test_point_rows.conductor_rows, Richardson-extrapolated): the particle's own row and the
    other's, each with the box's copies at -P, 0, +P (P = 1.6 mm = 8 h; at 3 h the next copy,
    5 h away, still adds 2e-3 of the field; the ones beyond add exp(-8 pi) of it). From
    touching to 3 h, at each plate and mid-gap (CASES). Tolerance 1e-4 relative (issue:
    1e-4); measured 6.3e-6 (T = 6.4 um) and 9.3e-5 (T = 64 um): forces.space_charge.tolerance
    1e-4 bounds both the far sums per source and where the screened term phi is cut
    (reach_u(1e-4) T = 1.81 T)."""
    from test_point_rows import Q as Q_REF
    from test_point_rows import conductor_rows

    sim = Simulation(TONER, overrides=gap_scene(PAIR, 1.6e-3, t_row=t_row))
    q = sim.model.charge
    period = sim.scene.domain.xmax - sim.scene.domain.xmin
    worst = 0.0
    for x1, y1, x2, y2 in CASES:
        x, y = np.array([x1, x2]), np.array([y1, y2])
        f = applied_force(sim, x, y)
        for i, j in ((0, 1), (1, 0)):
            dx = (x[j] - x[i] + period / 2) % period - period / 2
            zi = (0.0, y[i])
            e = (
                sum(
                    q[i] * conductor_rows(zi, (m * period, y[i]), t_row)
                    + q[j] * conductor_rows(zi, (dx + m * period, y[j]), t_row)
                    for m in (-1, 0, 1)
                )
                / Q_REF
            )
            ref = q[i] * e
            err = np.abs(f[i] - ref).max() / np.abs(ref).max()
            worst = max(worst, err)
            assert err < 1e-4, (t_row, x1, y1, x2, y2, i, f[i], ref)
    print(
        f"\nrows T = {t_row * 1e6:.1f} um against the point charges: worst relative error "
        f"{worst:.1e}"
    )


@pytest.mark.parametrize("layer", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_image_force_of_one_row(layer):
    """One 4 um toner (a row, T = 6.4 um) at heights from touching the OPC to touching the
    roll: the force equals the reference's own-image field (the row's images: line plus
    screened point images) within 1e-4. At contact with the bare OPC the row (T = 6.4 um,
    dense: its images 8 um below are a line seen from 8 um) pulls with more than the single
    point charge's 4.885 nN (toner-physics.md) and within 1 % of the line's 2D value; the
    layer lowers it (the image -beta q instead of -q, plus the substrate's)."""
    sim = Simulation(
        TONER,
        overrides=gap_scene("{x: 0.0, y: 5.0e-5, radius: 4.0e-6}", 400e-6, (OPC,) if layer else ()),
    )
    q = sim.model.charge[0]
    for yy in (4e-6 + 1e-9, 10e-6, 50e-6, 100e-6, 150e-6, H - 4e-6 - 1e-9):
        x, y = np.array([17e-6]), np.array([yy])
        f = applied_force(sim, x, y)[0]
        ref = reference(sim, x, y, layer)[0]
        scale = abs(q) * q / T_ROW / (4 * sf.EPS0 * H)
        assert abs(f[1] - ref[1]) <= 1e-4 * abs(ref[1]) + 1e-9 * scale
    contact = reference(sim, np.array([0.0]), np.array([4e-6]), layer)[0, 1]
    line = q * sf.self_image_field_y(4e-6, q / T_ROW, H)
    print(f"\nlayer {layer}: image force at contact {contact * 1e9:.3f} nN (line {line * 1e9:.3f})")
    if not layer:
        assert contact < -4.885e-9 and abs(contact / line - 1.0) < 0.01
    else:
        assert -abs(line) < contact < 0.0


def test_supply_mass_per_area_sets_the_depth():
    """forces.space_charge.supply_mass_per_area M_A sets the depth T = sum m / (P M_A): the
    supply then has that mass per area (definition; to round-off)."""
    from taichi_dem.generate import build_particles_and_rng
    from taichi_dem.toner import resolve_depth

    s = load_scene(TONER, ["forces.space_charge={supply_mass_per_area: 0.004}"])
    p, _ = build_particles_and_rng(s)
    resolve_depth(s, p)
    m = 4 / 3 * np.pi * p.radius**3 * 1100.0
    width = s.domain.xmax - s.domain.xmin
    assert m.sum() / (width * s.forces.space_charge.depth) == pytest.approx(0.004, rel=1e-12)
    assert space_charge_setup(s).row_spacing_m == s.forces.space_charge.depth
