"""The space-charge limit of development in the engine (forces.space_charge, 2D line charges).

Between the grounded OPC (y = 0) and roll (y = h), a sheet of charge per area sigma at
height y_c above the OPC adds sigma y_c / (eps0 h) to the field above it
(strip_field.sheet_field_y; docs/physics/space_charge.md), so a developed layer cancels the bias
field dV / h above it when its charge moment M = sum q y / (P D) = sigma y_c reaches eps0 dV.
Uniform OPC potential (V_ch = 0) and a constant roll voltage dV throughout; Stokes drag on.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from taichi_dem import Simulation
from taichi_dem import strip_field as sf
from taichi_dem.toner import fates

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"
H, DEPTH, R, DV = 200e-6, 8e-6, 4e-6, 1200.0
Q = float(sf.toner_charge_C(R, 1100.0, 0.02))  # 5.9 fC


SPACE_CHARGE = f"{{depth: {DEPTH}, charges: lines}}"


def uniform_bias(
    width: float,
    particles: str,
    *extra: str,
    dv: float = DV,
    space_charge: str | None = SPACE_CHARGE,
) -> list[str]:
    """Toner scene overrides: V_ch = 0, a constant roll voltage dv, a periodic box of the
    given width (one field period), drag on, and forces.space_charge as given (None: off)."""
    sc = () if space_charge is None else (f"forces.space_charge={space_charge}",)
    return [
        particles,
        "forces.electrostatic.v_charge=0.0",
        f"forces.electrostatic.v_high={dv}",
        f"forces.electrostatic.v_low={dv}",
        f"forces.electrostatic.half_period={width / 2}",
        f"forces.electrostatic.image_half_width={width / 8}",
        "forces.electrostatic.periods=null",
        "simulation.steps=1",
        f"domain.xmin={-width / 2}",
        f"domain.xmax={width / 2}",
        "forces.drag={air_viscosity: 1.81e-5}",
        *sc,
        *extra,
    ]


def toner_at(xy: Any) -> str:
    """Override: 4 um toner (Q/M 0.02 C/kg) at the given (x, y) points [m]."""
    items = ", ".join(f"{{x: {float(x)!r}, y: {float(y)!r}, radius: {R}}}" for x, y in xy)
    return f"particles=[{{kind: list, material: toner, charge_to_mass: 0.02, items: [{items}]}}]"


def on_opc(fate: np.ndarray) -> np.ndarray:
    """Developed: on the OPC, inside or outside the image area (V_ch = 0: no pattern)."""
    return np.isin(fate, ("developed", "fog"))


def moment(q: np.ndarray, y: np.ndarray, width: float) -> float:
    """Charge moment sum q y / (P D) of a layer, C/m (= sigma y_c of the sheet it forms)."""
    return float((q * y).sum() / (width * DEPTH))


@pytest.mark.parametrize("fraction", [0.9, 1.1])
def test_layer_at_the_limit_screens_the_bias(fraction):
    """A hexagonal layer of 4 um toner (5.9 fC, D = 8 um) on the OPC with charge moment
    M = 0.9 or 1.1 eps0 dV (dV = 1200 V, 100 um box): a toner released at rest at mid-gap
    (where its own image force vanishes) develops onto it below the limit and is sent back to
    the roll above it. Reference: the sheet field sigma y_c / (eps0 h) above a layer between
    grounded plates (strip_field.sheet_field_y), i.e. the limit M = eps0 dV, bracketed
    within 10 %. The toner are stiff (E = 100 MPa) so the settled layer keeps its moment
    (checked: within 3 % of the target)."""
    width, per_row = 100e-6, 12
    pitch = math.sqrt((2 * R) ** 2 - (width / per_row / 2) ** 2) + 1e-9  # hexagonal rows
    limit = sf.EPS0 * DV
    pts: list[tuple[float, float]] = []
    total = 0.0
    while True:  # fill rows until the moment passes the target (0.9: first above; 1.1: last below)
        row, col = divmod(len(pts), per_row)
        y = R + row * pitch
        step = Q * y / (width * DEPTH)
        if (fraction < 1 and total >= fraction * limit) or (
            fraction > 1 and total + step > fraction * limit
        ):
            break
        x = (col + 0.5 + 0.5 * (row % 2)) * width / per_row - width / 2
        pts.append((x, y))
        total += step
    sim = Simulation(
        TONER,
        overrides=uniform_bias(
            width,
            toner_at([*pts, (0.0, H / 2)]),
            "simulation.seed=null",
            "materials.toner.youngs_modulus=1.0e+8",
            "contact.max_overlap_ratio=0.05",
        ),
    )
    sim.advance(5000)  # the layer settles under the bias and its own field
    k = sim.kinematics()
    m = moment(sim.model.charge[:-1], k[:-1, 1], width) / limit
    assert abs(m - fraction) < 0.03 * fraction
    x, y = k[:, 0].copy(), k[:, 1].copy()
    x[-1], y[-1] = 0.0, H / 2
    vx, vy = k[:, 2].copy(), k[:, 3].copy()
    vx[-1] = vy[-1] = 0.0
    sim.set_state(x=x, y=y, vx=vx, vy=vy)
    sim.advance(25000)
    fate = fates(sim).fate
    print(f"\nlayer of {len(pts)} toner, M / eps0 dV = {m:.3f}: the released toner is {fate[-1]}")
    assert on_opc(fate[-1]) if fraction < 1 else fate[-1] == "on_roll"
    assert on_opc(fate[:-1]).all()  # the layer stayed on the OPC


@pytest.mark.slow
def test_development_stops_with_space_charge_and_not_without():
    """100 toner of 4 um resting on the roll in 8 rows (a supply 3.3 x the N_lim = 30 toner of a
    uniform layer at M = eps0 dV), dV = 1200 V: with space charge, development stops (nothing
    in flight at 600 us, no toner developed in the last 150 us) with part of the supply left on
    the roll, and the gap field -dV / h + (M_dev - M_supply) / (eps0 h) (sheet formula; the
    supply's charge at a distance d from the roll enters as sum q d / (P D)) does not reverse:
    M_dev - M_supply <= eps0 dV. Without space charge every toner develops (by 400 us). (The
    supply is itself charged: its field pushes its lowest toner off, and its lowest row is
    held by the images of its own row, sigma_row / (2 eps0); docs/physics/space_charge.md.)"""
    width, n = 100e-6, 100
    supply = (
        f"particles=[{{kind: layer, count: {n}, radii: [{R}], material: toner, surface_y: {H}, "
        f"side: below, x_range: [{-width / 2}, {width / 2}], charge_to_mass: 0.02}}]"
    )
    limit = sf.EPS0 * DV
    counts = {}
    for on in (True, False):
        sim = Simulation(
            TONER, overrides=uniform_bias(width, supply, space_charge=SPACE_CHARGE if on else None)
        )
        sim.advance(45000 if on else 40000)
        before = on_opc(fates(sim).fate).sum()
        if on:
            sim.advance(15000)
        f = fates(sim)
        developed = on_opc(f.fate)
        counts[on] = int(developed.sum())
        assert (f.fate == "in_flight").sum() == 0
        if on:
            assert counts[on] == before
            roll = f.fate == "on_roll"
            m_dev = moment(f.charge[developed], f.y[developed], width)
            m_sup = moment(f.charge[roll], H - f.y[roll], width)
            print(f"\nspace charge on: {counts[on]} of {n} developed, M_dev / eps0 dV = "
                  f"{m_dev / limit:.3f}, (M_dev - M_supply) / eps0 dV = "
                  f"{(m_dev - m_sup) / limit:.3f}")  # fmt: skip
            assert 0 < (m_dev - m_sup) <= limit
            assert counts[on] < n
    assert counts[False] == n


#: measured adhesion of 7 um toner, 250 nN (DeJesus et al. 2008), as DMT w on a flat
W_REAL = 250e-9 / (2 * math.pi * 3.5e-6)  # J/m^2


@pytest.mark.parametrize("fraction", [0.95, 1.05])
@pytest.mark.slow
def test_detachment_field_at_realistic_adhesion(fraction):
    """A 4 um toner (5.9 fC) resting on the roll with DMT adhesion of the measured size
    (w = 250 nN / (2 pi 3.5 um) = 0.0114 J/m^2: F_ad = 2 pi w r = 285.7 nN) and its own image
    force (2D, D = 8 um: 9.76 nN at contact) leaves the roll under a uniform field only
    above E = (F_ad + F_image) / q = 5.0e7 V/m, a bias of 1.0e4 V over the 200 um gap: at
    0.95 of it the toner stays, at 1.05 it jumps. Reference: the force balance with the
    closed forms of both (contact.adhesion, strip_field.self_image_field_y)."""
    lam = Q / DEPTH
    f_img = Q * float(sf.self_image_field_y(H - R, lam, H))  # towards the roll (+y), N
    f_ad = 2 * math.pi * W_REAL * R
    v_threshold = H * (f_ad + f_img) / Q
    assert f_ad == pytest.approx(285.7e-9, rel=1e-3) and f_img == pytest.approx(9.757e-9, rel=1e-3)
    v = fraction * v_threshold
    over = uniform_bias(
        100e-6,
        toner_at([(0.0, H - R + 2e-12)]),
        "simulation.seed=null",
        f"contact.adhesion={{work_of_adhesion: {W_REAL}}}",
        dv=v,
    )
    sim = Simulation(TONER, overrides=over)
    sim.advance(2000)
    y = sim.kinematics()[0, 1]
    print(f"\nbias {v:.0f} V ({fraction} x threshold {v_threshold:.0f} V): y = {y * 1e6:.3f} um")
    if fraction < 1:
        assert fates(sim).fate[0] == "on_roll"
    else:
        assert fates(sim).fate[0] != "on_roll" and y < H - R - 1e-6  # it left (and landed)


FEED_BOX = 50e-6  # h / 4: the layer's lateral structure is screened to < 1e-40 at the roll


def hexagonal_limit_count(width: float) -> int:
    """Toner (4 um) of a hexagonal layer on the OPC, rows of floor(width / 2R) at the pitch
    of touching rows, filled until its moment sum q y / (P D) reaches eps0 dV."""
    per_row = int(width // (2 * R))
    pitch = math.sqrt((2 * R) ** 2 - (width / per_row / 2) ** 2)
    total, count = 0.0, 0
    while total < sf.EPS0 * DV:
        total += Q * (R + (count // per_row) * pitch) / (width * DEPTH)
        count += 1
    return count


def _feed(image_force: bool, offered: int) -> tuple[float, float, int, Simulation]:
    """Offer toner at the roll (see the test) until one does not develop: one at a time once
    the layer's moment passes 0.6 eps0 dV (below both stops), before that in batches (4 below
    0.45, then 2) spread over the box, all of which must develop. Returns the developed
    layer's moment / eps0 dV then and before its last toner landed, the toner developed and
    the last simulation."""
    width = FEED_BOX
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    layer = np.zeros((0, 5))  # x, y, vx, vy, omega of the developed toner
    sc = (f"{{depth: {DEPTH}, cutoff: 1.5e-5, charges: lines, "
          f"image_force: {str(image_force).lower()}}}")  # fmt: skip
    limit = sf.EPS0 * DV
    before, charge, k = 0.0, np.zeros(0), 0
    while k < offered:
        m = moment(charge, layer[:, 1], width)
        batch = 4 if m < 0.45 * limit else 2 if m < 0.6 * limit else 1
        x_feed = ((k * golden) % 1.0 - 0.5 + np.arange(batch) / batch) * width
        x_feed -= width * np.floor(x_feed / width + 0.5)
        fed = np.zeros((batch, 5))
        fed[:, 0], fed[:, 1] = x_feed, H - R - 1e-9
        kin = np.vstack([layer, fed])
        sim = Simulation(TONER, overrides=_listed(width, kin, sc))
        sim.set_state(vx=kin[:, 2], vy=kin[:, 3], omega=kin[:, 4])
        y_prev = H
        for _ in range(80):  # 100 us chunks, at most 8 ms
            sim.advance(10000)
            k_now = sim.kinematics()
            landed = on_opc(fates(sim).fate)
            if landed.all() and np.abs(k_now[:, 2:4]).max() < 1e-3:
                break  # landed, and the layer is at rest again
            if batch == 1 and not landed[-1] and abs(k_now[-1, 1] - y_prev) < 1e-8:
                return m / limit, before / limit, k, sim  # it stays (on the roll or held)
            y_prev = k_now[-1, 1]
        else:
            raise AssertionError(f"toner {k}-{k + batch - 1} neither stopped nor developed")
        layer, before, charge = sim.kinematics(), m, sim.model.charge
        k += batch
    raise AssertionError(f"all {offered} offered toner developed")


def hold_field(y: np.ndarray, image_force: bool, width: float) -> np.ndarray:
    """E_y [V/m] that holds a lone toner at height y towards the roll: its periodic copies
    (a row every P in x) and their images, plus its own image if on (strip_field.self_field,
    the float64 series of the strip Green's function)."""
    geom = sf.StripGeometry(H, width)
    lam = Q / DEPTH
    e = np.array([sf.self_field(np.array([[0.0, v]]), np.array([lam]), geom)[0, 1] for v in y])
    return e if image_force else e - sf.self_image_field_y(y, lam, H)


def _listed(width: float, kin: np.ndarray, space_charge: str | None = None) -> list[str]:
    """uniform_bias overrides for 4 um toner at the positions kin[:, :2]."""
    return uniform_bias(
        width, toner_at(kin[:, :2]), "simulation.seed=null", space_charge=space_charge
    )


@pytest.mark.parametrize("image_force", [False, True])
@pytest.mark.slow
def test_supply_fed_to_the_roll_develops_to_the_space_charge_limit(image_force):
    """A supply of 3 x N_lim toner (N_lim: a hexagonal layer at M = eps0 dV, 36 in the 50 um
    box) offered at rest at the roll (4 um, 5.9 fC, dV = 1200 V, space charge on), one at a
    time from 0.6 eps0 dV on (in small batches before, _feed): each one that leaves crosses the
    gap and lands on the developed layer; development stops at the first toner that does not
    (it stays at the roll or is held in the gap).
    Reference (sheet formula and strip_field series): the gap field above the layer is
    (eps0 dV - M) / (eps0 h); a lone toner crossing it is held towards the roll by its own
    periodic row (copies every P) and their images, and by its own image if image_force is on:
    E_hold = max over y of that field (hold_field; 6.3 % of dV / h without the own image, 29 %
    with it in this 2D model, D = 8 um). Quasi-statically a toner develops while
    eps0 dV - M > eps0 h E_hold, so the layer stops at M_stop = eps0 (dV - h E_hold), reached
    when the last toner lands: M_before_last < M_stop <= M (the moment when the next one
    stays), within 1 % of eps0 dV (drag-damped motion, the layer settling). Without the own
    image this is M = 0.94-0.96 eps0 dV: the issue's limit eps0 dV within 10 %. Control: the
    same final state with space charge off develops the toner that stayed."""
    ys = np.linspace(H - R, H / 2, 400)
    e_hold = float(hold_field(ys, image_force, FEED_BOX).max())
    expect = 1.0 - H * e_hold / DV
    n_lim = hexagonal_limit_count(FEED_BOX)
    m, before, developed, sim = _feed(image_force, offered=3 * n_lim)
    print(f"\nimage force {image_force}: {developed} of {3 * n_lim} developed (N_lim {n_lim}), "
          f"M / eps0 dV = {m:.4f}, before the last {before:.4f}, "
          f"M_stop / eps0 dV = {expect:.4f}")  # fmt: skip
    assert before - 0.01 < expect <= m + 0.01
    if not image_force:
        assert abs(m - 1.0) < 0.1  # the criterion
    off = Simulation(TONER, overrides=_listed(FEED_BOX, sim.kinematics()))
    off.advance(30000)
    assert on_opc(fates(off).fate).all()
