"""Any latent image (taichi_dem.latent_image, forces.electrostatic.latent_image/photoconductor).

References, independent of the code under test: Eq. 33's coefficients (electrostatics), the
exact Fourier series of a profile against its closed form (two formulas), a finite-difference
Poisson solve with the dielectric layer and a surface charge on it (tests/fd_poisson), the
pixel arithmetic of 600 dpi, and the engine's applied force against both numpy forms.
"""

from __future__ import annotations

import math

import fd_poisson
import numpy as np
import pytest
from test_space_charge_engine import TONER, applied_force

from taichi_dem import Simulation, load_scene
from taichi_dem import electrostatics as es
from taichi_dem import latent_image as li
from taichi_dem.config import SceneError
from taichi_dem.forces.development import gain, profile

H = 200e-6
L = 200e-6


def test_step_profile_reproduces_eq_33_and_its_converged_series():
    """The paper's image area as a profile: its exact coefficients are Eq. 33's
    (``-2 sin(alpha_n b) V_ch / (pi n)``, mean ``a_0``) to 1e-13 relative, and its closed-form
    field equals the 2000-term series (Eq. 38, float64) at 10 um to 1e-14 of the maximum."""
    p = li.areas_profile(L, [(-30e-6, 30e-6)], 500.0, 0.0)
    _, a_n, b_n = li.fourier_coefficients(p, 50)
    _, ref, _ = es.fourier_coefficients(es.FieldParams())
    assert np.max(np.abs(a_n - ref)) < 1e-13 * np.max(np.abs(ref))
    assert np.max(np.abs(b_n)) == 0.0 and p.mean_V == pytest.approx(425.0, rel=1e-14)
    x = np.linspace(-L, L, 81)
    ex, ey = li.closed_form_field(p, x, np.full(81, 10e-6), H, -300.0)
    rx, ry = es.field(x, 10e-6, -300.0, es.FieldParams(n_terms=2000))
    assert np.max(np.hypot(ex - rx, ey - ry)) < 1e-14 * np.max(np.hypot(rx, ry))


def test_table_profile_closed_form_equals_its_fourier_series():
    """A random piecewise-linear table (7 points, ramps and a slope across the period's end):
    the closed form (steps and ramps over the copies) against the profile's exact Fourier
    series of 4000 terms at 5, 30 and 150 um: 1e-11 of the maximum (measured 2e-13 to 3e-12);
    the series at y = 0 is the table's potential."""
    rng = np.random.default_rng(1)
    xs = np.sort(rng.uniform(-L, L, 7))
    vs = np.random.default_rng(2).uniform(0, 600, 7)
    t = li.table_profile(L, list(xs), list(vs))
    alpha, a_n, b_n = li.fourier_coefficients(t, 4000)
    x = np.linspace(-L, L, 41)
    for y in (5e-6, 30e-6, 150e-6):
        fx, fy = li.fourier_field(x, y, t.mean_V, alpha, a_n, b_n, H, 100.0)
        cx, cy = li.closed_form_field(t, x, np.full(41, y), H, 100.0)
        assert np.max(np.hypot(fx - cx, fy - cy)) < 1e-11 * np.max(np.hypot(cx, cy))
    x0 = np.linspace(-0.9 * L, 0.9 * L, 7)
    v0 = t.mean_V + np.cos(np.outer(x0, alpha)) @ a_n + np.sin(np.outer(x0, alpha)) @ b_n
    assert np.max(np.abs(v0 - t.value(x0))) < 1.0


def test_surface_charge_on_the_dielectric_opc_matches_fd_poisson():
    """A latent image as surface charge on a 20 um, kappa = 3 layer (three Fourier modes and
    a mean), the roll at 400 V: the per-mode surface potential ``Z(alpha) sigma`` with the roll
    grounded plus the roll's share ``h / (h + d / kappa)`` (latent_image, fourier_field)
    against the FD solve with the layer and the surface charge (fd_poisson.solve_layered), on
    grids of 4, 2, 1 um: second order, the finest within 2e-4 of the largest field, Richardson
    within 2e-5 (measured)."""
    d, kap, v_roll = 20e-6, 3.0, 400.0
    modes = [(0, 1.0e-4, 0.0), (1, 4.0e-5, 1.0e-5), (3, -2.0e-5, 0.0), (5, 0.0, 1.5e-5)]
    alpha = np.array([n * math.pi / L for n, _, _ in modes[1:]])
    z = li.surface_charge_modes(alpha, H, d, kap)
    a_n = np.array([a for _, a, _ in modes[1:]]) * z
    b_n = np.array([b for _, _, b in modes[1:]]) * z
    a0 = modes[0][1] * float(li.surface_charge_modes(np.array([0.0]), H, d, kap)[0])
    g = H / (H + d / kap)
    ix, iy = np.meshgrid(np.arange(0, 100, 4), np.arange(2, 50, 4))
    ix, iy = ix.ravel(), iy.ravel()
    px, py = ix * 4e-6 - L, iy * 4e-6
    ex, ey = li.fourier_field(px, py, a0, alpha, a_n, b_n, H, v_roll, g)
    scale = np.max(np.hypot(ex, ey))
    errs, sols = [], []
    for k in (1, 2, 4):
        nx = 100 * k
        xg = np.arange(nx) * (2 * L / nx) - L
        sigma = modes[0][1] + sum(
            a * np.cos(n * math.pi * xg / L) + b * np.sin(n * math.pi * xg / L)
            for n, a, b in modes[1:]
        )
        sol = fd_poisson.solve_layered(
            np.zeros((0, 2)), np.zeros(0), 2 * L, H, d, kap, nx, 50 * k, 1e-6,
            sigma_surface=sigma, v_roll=v_roll,
        )  # fmt: skip
        e = sol.at_nodes(ix * k, iy * k)[1]
        sols.append(e)
        errs.append(np.max(np.hypot(e[:, 0] - ex, e[:, 1] - ey)) / scale)
    rich = (4 * sols[2] - sols[1]) / 3
    err_r = np.max(np.hypot(rich[:, 0] - ex, rich[:, 1] - ey)) / scale
    print(f"\nsurface charge on the layer vs FD: {errs[0]:.1e} {errs[1]:.1e} {errs[2]:.1e}, "
          f"Richardson {err_r:.1e}")  # fmt: skip
    assert 3.0 < errs[0] / errs[1] < 5.0 and 3.0 < errs[1] / errs[2] < 5.0
    assert errs[2] < 2e-4 and err_r < 2e-5


def test_patterns_at_600_dpi():
    """Lines of 1, 2, 4, 8 px at 600 dpi are 42.33, 84.67, 169.33, 338.67 um wide (1 px =
    25.4 mm / 600), each centred in its fifth of the period beside a solid area; a halftone
    screen needs whole pitches; overlapping areas are refused."""
    s = load_scene(TONER, [
        "forces.electrostatic.latent_image={kind: lines, lines_px: [1, 2, 4, 8], "
        "solid_width: 5.0e-4}", "forces.electrostatic.image_half_width=null",
        "forces.electrostatic.half_period=1.6e-3", "domain.xmin=-1.6e-3", "domain.xmax=1.6e-3",
        "particles.0.x_range=[-1.6e-3, 1.6e-3]",
    ])  # fmt: skip
    p = profile(s)
    widths = [b - a for a, b in p.areas_m]
    assert widths == pytest.approx([42.333e-6, 84.667e-6, 169.333e-6, 338.667e-6, 500e-6],
                                   abs=1e-9)  # fmt: skip
    centres = [(a + b) / 2 for a, b in p.areas_m]
    assert np.allclose(np.diff(centres), 3.2e-3 / 5)
    assert p.image_mask(np.array([centres[0], centres[0] + 30e-6])).tolist() == [True, False]
    assert li.halftone_areas(L, 25.4e-3 / 100e-6, 0.3)[0][1] - li.halftone_areas(
        L, 25.4e-3 / 100e-6, 0.3)[0][0] == pytest.approx(30e-6)  # fmt: skip
    with pytest.raises(ValueError, match="whole number of screen pitches"):
        li.halftone_areas(L, 150.0, 0.5)
    with pytest.raises(ValueError, match="overlap"):
        li.areas_profile(L, [(-50e-6, 10e-6), (0.0, 40e-6)], 500.0, 0.0)
    with pytest.raises(SceneError, match="latent_image.coverage"):
        load_scene(TONER, ["forces.electrostatic.latent_image={kind: halftone, "
                           "screen_lpi: 127.0, coverage: 1.5}"])  # fmt: skip


def test_truncation_error_and_terms_needed():
    """The report of a truncated series: the paper's 50 terms at the smallest toner radius
    (2.5 um) are 14 % off near the image edge (the exact field is the closed form); the
    fewest terms for 1e-3 there are 176, and more terms always do better."""
    p = li.areas_profile(L, [(-30e-6, 30e-6)], 500.0, 0.0)
    r = li.truncation_error(p, 50, 2.5e-6, H)
    assert r["rel_error"] == pytest.approx(0.136, abs=0.002)
    assert abs(abs(r["x_at_max_m"]) - 30e-6) < 2e-6
    n = li.terms_for(p, 2.5e-6, H, 1e-3)
    assert n == 176
    assert li.truncation_error(p, n, 2.5e-6, H)["rel_error"] <= 1e-3
    assert li.truncation_error(p, n - 1, 2.5e-6, H)["rel_error"] > 1e-3


ONE = ["particles=[{kind: list, material: toner, charge_to_mass: 0.02, items: "
       "[{x: 0.0, y: 5.0e-5, radius: 4.0e-6}]}]", "forces.electrostatic.periods=null",
       "simulation.steps=1", "simulation.seed=null"]  # fmt: skip
TABLE = ("forces.electrostatic.latent_image={kind: table, x: [-1.5e-4, -2.0e-5, 5.0e-5], "
         "v: [500.0, 0.0, 300.0]}")  # fmt: skip


@pytest.mark.parametrize(
    "extra",
    [["forces.electrostatic.method=closed_form", TABLE,
      "forces.electrostatic.photoconductor={thickness: 2.0e-5}"],
     [TABLE, "forces.electrostatic.n_terms=60"]],
)  # fmt: skip
def test_engine_applies_the_profile_field(extra):
    """One toner at rest at four places (mid-gap, near the OPC at the period's seam, near the
    roll): the force one step applies is q E of the numpy closed form (method closed_form,
    with a 20 um OPC layer: the roll's share h / (h + d / kappa)) or of the 60-term series
    with sine terms (recurrence) at +1200 V, within 1e-9 (measured 5e-11 and 6e-16; the
    engine drops copies beyond exp(-pi X / h) = 1e-10)."""
    sim = Simulation(TONER, overrides=ONE + extra)
    s = sim.scene
    c = s.forces.electrostatic
    p = profile(s)
    q = sim.model.charge[0]
    for x, y in [(0.0, 50e-6), (-180e-6, 5e-6), (120e-6, 190e-6), (30e-6, 4.1e-6)]:
        f = applied_force(sim, np.array([x]), np.array([y]))[0]
        if c.method == "closed_form":
            ex, ey = li.closed_form_field(p, x, y, c.gap, 1200.0, gain(s))
        else:
            alpha, a_n, b_n = li.fourier_coefficients(p, c.n_terms)
            ex, ey = li.fourier_field(x, y, p.mean_V, alpha, a_n, b_n, c.gap, 1200.0, gain(s))
        ref = q * np.array([float(ex), float(ey)])
        assert np.abs(f - ref).max() < 1e-9 * np.abs(ref).max()
