"""The dielectric photoconductor's Green's function (taichi_dem.layered_strip, numpy float64).

References, each independent of the code under test: a finite-difference Poisson solve with
the layer (tests/fd_poisson.solve_layered: piecewise permittivity, grounded substrate), the
eigenvalue equation solved by scipy's brentq, the closed form of the shifted conductor strip
(kappa = 1), the one-dimensional limit of uniform sheets, and the two exact representations
of the module checked against each other. ``-s`` shows the printed figures.
"""

from __future__ import annotations

import math

import fd_poisson
import numpy as np
import pytest
import scipy.optimize

from taichi_dem import layered_strip as ls
from taichi_dem import strip_field as sf

H = 200e-6
P = 400e-6
OPC = ls.Layer(20e-6, 3.0)  # 20 um, kappa = 3: toner-physics.md's photoconductor


def test_eigenvalues_match_brentq():
    """k_m of the layered strip: the roots of ``kappa cos(kd) sin(kh) + sin(kd) cos(kh)``
    found independently (sign changes on a 1e5-point grid, refined by scipy's brentq), the
    first 60, to 1e-12 relative; for d = 0 they are ``m pi / h``."""
    k, _ = ls.eigenmodes(H, OPC, 60)
    d, kap = OPC.thickness_m, OPC.permittivity

    def f(x: float) -> float:
        return kap * math.cos(x * d) * math.sin(x * H) + math.sin(x * d) * math.cos(x * H)

    grid = np.linspace(1.0, k[-1] * 1.001, 100001)
    vals = np.array([f(x) for x in grid])
    roots = [
        scipy.optimize.brentq(f, grid[i], grid[i + 1], xtol=1e-14 * grid[i])
        for i in np.nonzero(np.sign(vals[1:]) != np.sign(vals[:-1]))[0]
    ]
    assert len(roots) == 60
    assert np.max(np.abs(np.array(roots) - k) / k) < 1e-12
    kc, nc = ls.eigenmodes(H, ls.Layer(), 5)
    assert np.allclose(kc, np.arange(1, 6) * math.pi / H, rtol=1e-15)
    assert np.allclose(nc, 0.5 * H)


@pytest.mark.parametrize(
    "dx,y,y0",
    [(60e-6, 3e-6, 3e-6), (80e-6, 50e-6, 10e-6), (100e-6, 190e-6, 5e-6), (70e-6, 100e-6, 150e-6),
     (60e-6, 196e-6, 196e-6), (150e-6, 4e-6, 120e-6)],
)  # fmt: skip
def test_quadrature_and_eigenmodes_agree(dx, y, y0):
    """The two exact forms of the layered strip's field, the conductor closed form plus the
    layer's correction (free images and Fourier quadrature of (L3)) and the eigenmode series
    (L4), at distances where both converge: 1e-12 relative (measured 2e-15 to 1e-14)."""
    ex, ey = ls.modal_field(dx, y, y0, H, OPC, 400)
    g = sf.field(np.array([[dx, y]]), np.array([[0.0, y0]]), 1.0, sf.StripGeometry(H))[0]
    qx, qy = ls.delta_field(dx, y, y0, H, OPC)
    rel = math.hypot(g[0] + qx - ex, g[1] + qy - ey) / math.hypot(ex, ey)
    assert rel < 1e-12


def test_unit_permittivity_is_the_shifted_conductor_strip():
    """kappa = 1 (the layer is air): the strip from the substrate y = -d to the roll, i.e. the
    bare-conductor closed form (G2) with gap h + d and y shifted by d. Periodic box, near and
    far pairs, the own image (to 1e-11)."""
    air = ls.Layer(20e-6, 1.0)
    rng = np.random.default_rng(5)
    xy = np.column_stack([rng.uniform(0, P, 25), rng.uniform(2e-6, 198e-6, 25)])
    lam = rng.uniform(-1.0, 1.0, 25) * 7e-10
    got = sf.field_at_particles(xy, lam, sf.StripGeometry(H, P, layer=air))
    ref = sf.field_at_particles(xy + [0.0, 20e-6], lam, sf.StripGeometry(H + 20e-6, P))
    assert np.max(np.linalg.norm(got - ref, axis=1) / np.linalg.norm(ref, axis=1)) < 1e-11


def test_fd_poisson_with_the_layer_converges_second_order():
    """12 line charges (four 7-12 um above the OPC), field at ~230 probe nodes of a 400 um
    periodic box against the finite-difference solve with the 20 um, kappa = 3 layer
    (tests/fd_poisson.solve_layered) on grids of 4, 2, 1 um: the error falls by ~4 per halving
    (second order) to 1.6e-3 of the largest field, and the Richardson extrapolation of the two
    finest is within 1.5e-4 (measured; tolerances 2x)."""
    rng = np.random.default_rng(3)
    n, s = 12, 6e-6
    xy = np.column_stack([rng.uniform(0, P, n), rng.uniform(8e-6, 192e-6, n)])
    xy[:4, 1] = rng.uniform(7e-6, 12e-6, 4)
    lam = rng.uniform(-1, 1, n) * 7e-10
    nxc, nyc = 100, 50
    ix, iy = np.meshgrid(np.arange(0, nxc, 5), np.arange(2, nyc - 1, 4))
    ix, iy = ix.ravel(), iy.ravel()
    pts = np.column_stack([ix * P / nxc, iy * H / nyc])
    keep = np.min(np.linalg.norm(pts[:, None, :] - xy[None], axis=2), axis=1) > s + 4e-6
    ix, iy, pts = ix[keep], iy[keep], pts[keep]
    ref = sf.field(pts, xy, lam, sf.StripGeometry(H, P, layer=OPC))
    scale = np.max(np.linalg.norm(ref, axis=1))
    errs, sols = [], []
    for k in (1, 2, 4):
        sol = fd_poisson.solve_layered(xy, lam, P, H, 20e-6, 3.0, nxc * k, nyc * k, s)
        e = sol.at_nodes(ix * k, iy * k)[1]
        sols.append(e)
        errs.append(np.max(np.linalg.norm(e - ref, axis=1)) / scale)
    rich = (4 * sols[2] - sols[1]) / 3
    err_rich = np.max(np.linalg.norm(rich - ref, axis=1)) / scale
    print(f"\nFD with the layer, dx = 4, 2, 1 um: {errs[0]:.1e} {errs[1]:.1e} {errs[2]:.1e}, "
          f"Richardson {err_rich:.1e}")  # fmt: skip
    assert 3.0 < errs[0] / errs[1] < 5.0 and 3.0 < errs[1] / errs[2] < 5.0
    assert errs[2] < 3.2e-3
    assert err_rich < 3e-4


def test_one_dimensional_limit_of_a_uniform_layer():
    """A dense row of line charges (1 um apart, 400 per period) at y_c acts as the sheet
    sigma: above it ``E_y = sigma (y_c + d/kappa) / (eps0 (h + d/kappa))``, below it
    ``-sigma (h - y_c) / (eps0 (h + d/kappa))`` (one-dimensional series capacitor: the image
    plane d / kappa below the surface). With the bias's field ``-dV / (h + d/kappa)`` the
    field above the layer vanishes at ``sigma (y_c + d/kappa) = eps0 dV``. Reference: that
    closed form; tolerance 1e-9 of the field (the row's ripple is exp(-2 pi * 3) there)."""
    y_c, dv = 8e-6, 150.0
    s = OPC.image_shift_m
    sigma = sf.EPS0 * dv / (y_c + s)
    xs = np.arange(400) * 1e-6
    src = np.column_stack([xs, np.full(400, y_c)])
    probes = np.array([[0.3e-6, 2e-6], [150.7e-6, 30e-6], [399e-6, 120e-6], [55e-6, 190e-6]])
    e = sf.field(probes, src, sigma * 1e-6, sf.StripGeometry(H, P, layer=OPC))
    above = sigma * (y_c + s) / (sf.EPS0 * (H + s))
    below = -sigma * (H - y_c) / (sf.EPS0 * (H + s))
    ref = np.where(probes[:, 1] > y_c, above, below)
    assert np.max(np.abs(e[:, 1] - ref)) < 1e-9 * abs(below)
    assert np.max(np.abs(e[:, 0])) < 1e-9 * abs(below)
    drive = -dv / (H + s)
    assert abs(e[1:, 1] + drive).max() < 1e-9 * abs(drive)  # cancelled above the layer
    # the limit falls by a third at 150 V for 20 uC/g and 660 kg/m^3 (toner-physics.md)
    q_m, rho = 0.02, 660.0
    m_bare = math.sqrt(2 * sf.EPS0 * dv * rho / q_m)
    m_layer = layer_limit(dv, rho, q_m, s)
    assert m_bare * 100 == pytest.approx(0.94, abs=0.005)
    assert m_layer * 100 == pytest.approx(0.59, abs=0.005)


def layer_limit(dv: float, rho: float, q_m: float, s: float) -> float:
    """M/A [kg/m^2] of a uniform layer (y_c = t / 2 = M / (2 rho)) at the limit: the positive
    root of ``(Q/M) M (M / (2 rho) + s) = eps0 dV``."""
    a, b, c = q_m / (2 * rho), q_m * s, -sf.EPS0 * dv
    return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)


def test_near_tables_interpolate_the_rest():
    """The engine's tables of the rest (4-point Lagrange on a 1.25 um grid) against the
    quadrature (delta_field less the free images) at 400 random near pairs, 100 of them both
    near the OPC and 100 near the roll: within 1e-6 of the pair's total field (measured
    3e-7), for a 20 um and a 5 um layer."""
    rng = np.random.default_rng(0)
    for layer in (OPC, ls.Layer(5e-6, 3.0)):
        t = ls.near_tables(H, layer, 45e-6)
        n = 400
        dx = rng.uniform(-45e-6, 45e-6, n)
        y, y0 = rng.uniform(2e-6, 198e-6, (2, n))
        y[:100], y0[:100] = rng.uniform(2e-6, 10e-6, (2, 100))
        y[100:200], y0[100:200] = rng.uniform(190e-6, 198e-6, (2, 100))
        qx, qy = ls.delta_field(dx, y, y0, H, layer)
        w = ls.free_image_weights(layer, t.n_images)
        fx, fy = np.zeros(n), np.zeros(n)
        for j in range(t.n_images):
            yy = y + y0 + 2 * j * layer.thickness_m
            r2 = dx * dx + yy * yy
            fx += w[j] * dx / r2 / (2 * math.pi * sf.EPS0)
            fy += w[j] * yy / r2 / (2 * math.pi * sf.EPS0)
        tx, ty = ls.eval_near_tables(t, dx, y, y0)
        g = np.array(
            [
                sf.field(
                    np.array([[dx[i], y[i]]]), np.array([[0, y0[i]]]), 1.0, sf.StripGeometry(H)
                )[0]
                for i in range(n)
            ]  # fmt: skip
        )
        total = np.hypot(g[:, 0] + qx, g[:, 1] + qy)
        err = np.hypot(fx + tx - qx, fy + ty - qy) / total
        print(f"\nnear tables, d = {layer.thickness_m * 1e6:g} um: max err {err.max():.1e}")
        assert err.max() < 1e-6
