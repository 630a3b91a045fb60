"""Rows of point charges along z (taichi_dem.point_rows and the strip's row model, float64).

References, independent of the code under test: the Bessel series (R2) (Poisson summation,
scipy's K1), and the field of the 3D point charges themselves, copies along z at the row
spacing T, with their images: between conductors the image series (charges +-q at
+-y0 + 2 n h, Richardson-extrapolated), with the dielectric OPC the layered strip's 3D
eigenmode series sum_m psi_m psi_m K0(k_m rho) (eigenvalues by scipy's brentq). ``-s`` prints
the figures.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize
import scipy.special

from taichi_dem import layered_strip as ls
from taichi_dem import point_rows as pr
from taichi_dem import strip_field as sf

EPS0 = sf.EPS0
H = 200e-6
R = 3.2e-6  # toner radius: T = 2 R (one diameter) and 20 R (ten)
Q = 5.9e-15  # C


def test_phi_matches_the_bessel_series():
    """``phi(u) = u^2 (f(u) - 2/u)`` against ``8 pi u^2 sum_m m K1(2 pi m u)`` (scipy), to
    1e-12 absolute for 0.05 <= u <= 3 (measured 4e-13); ``phi(0) = 1`` (the point charge)."""
    u = np.array([0.05, 0.2, 0.5, 1.0, 1.5, 2.0, 3.0])
    m = np.arange(1, 400)
    ref = np.array([x * x * 8 * math.pi * np.sum(m * scipy.special.k1(2 * math.pi * m * x))
                    for x in u])  # fmt: skip
    assert np.max(np.abs(pr.phi(u) - ref)) < 1e-12
    assert pr.phi(np.array([0.0]))[0] == pytest.approx(1.0, abs=1e-15)
    assert pr.reach_u(1e-4) == pytest.approx(1.81, abs=0.01)


def test_phi_table_interpolates_phi():
    """The engine's table (cubic Hermite, 1024 intervals on [0, 4]) within 1e-9 of phi
    (measured 6e-11)."""
    t = pr.phi_table()
    u = np.linspace(0.0, 3.99, 4001)
    assert np.max(np.abs(pr.eval_phi_table(u, t) - pr.phi(u))) < 1e-9


def conductor_rows(zt, zs, t_row, n_img=500):
    """Field [V/m] at ``zt`` (plane z = 0) of point charges Q at ``(zs, k T)`` between grounded
    plates: images +Q at ``y0 + 2nh``, -Q at ``-y0 + 2nh``, ``|n| <= N``, copies
    ``|k T| <= 9 h``; Richardson over N, 2N, 4N (the pair sum's error falls as 1/N^2)."""
    k_max = int(math.ceil(9.0 * H / t_row))
    zz = np.arange(-k_max, k_max + 1) * t_row

    def partial(n_max: int) -> np.ndarray:
        n = np.arange(-n_max, n_max + 1)
        e = np.zeros(2)
        dx = zt[0] - zs[0]
        for sign, ys in ((1.0, zs[1] + 2 * n * H), (-1.0, -zs[1] + 2 * n * H)):
            dy = zt[1] - ys[:, None]
            r2 = dx * dx + dy * dy + zz[None, :] ** 2
            r2 = np.where(r2 < 1e-30, np.inf, r2)
            f = sign / r2**1.5
            e += [np.sum(dx * f), np.sum(dy * f)]
        return Q / (4 * math.pi * EPS0) * e

    s1, s2, s4 = (partial(k * n_img) for k in (1, 2, 4))
    r1, r2 = (4 * s2 - s1) / 3, (4 * s4 - s2) / 3
    return (16 * r2 - r1) / 15


D = 2 * R
ROW_CASES = [  # (target, source): touching to 3 h, near each electrode and mid-gap
    ((D, R), (0.0, R)),  # touching on the OPC
    ((0.0, 3 * R), (0.0, R)),  # stacked on the OPC
    ((D, H / 2), (0.0, H / 2)),  # touching mid-gap
    ((D, H - R), (0.0, H - R)),  # touching on the roll
    ((0.0, H - 3 * R), (0.0, H - R)),  # stacked under the roll
    ((20e-6, 40e-6), (0.0, 30e-6)),
    ((50e-6, H / 2), (0.0, H / 2)),
    ((H, 30e-6), (0.0, 60e-6)),
    ((2 * H, R), (0.0, H - R)),
    ((3 * H, H / 2), (0.0, H / 2)),
]


@pytest.mark.parametrize("t_row", [D, 10 * D])
@pytest.mark.parametrize("zt,zs", ROW_CASES)
def test_rows_between_conductors_match_the_point_charge_image_series(zt, zs, t_row):
    """A row of point charges (spacing one diameter and ten) acting on a member of another:
    the line field (G2) plus the screened term (R3) of the row and its images equals the 3D
    point charges with their images and copies along z. Tolerance 1e-8 relative (issue:
    1e-4); measured 1e-15 to 1e-13 below h, the reference's own 5e-9 at 3 h (absolute 1e-5
    of the touching pair's field there)."""
    geom = sf.StripGeometry(H, None, row_spacing_m=t_row)
    got = sf.field(np.array([zt]), np.array([zs]), Q / t_row, geom)[0]
    ref = conductor_rows(zt, zs, t_row)
    rel = np.linalg.norm(got - ref) / np.linalg.norm(ref)
    line = sf.field(np.array([zt]), np.array([zs]), Q / t_row, sf.StripGeometry(H))[0]
    ratio = np.linalg.norm(line) / np.linalg.norm(ref)
    print(f"\nT = {t_row * 1e6:.1f} um, {zt} <- {zs}: |E| = {np.linalg.norm(ref):.4e} V/m, "
          f"rel err {rel:.1e}; line model / rows {ratio:.3f}")  # fmt: skip
    assert rel < 1e-8 or np.linalg.norm(got - ref) < 1e-5 * 1.3e6


def layered_k(n: int, layer: ls.Layer) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (brentq on the sign changes of the eigenvalue function) and norms
    ``int eps_r psi^2 dy`` (elementary integrals of sin^2) of the layered strip, derived here
    independently of taichi_dem.layered_strip."""
    d, kap = layer.thickness_m, layer.permittivity

    def f(x):
        return kap * np.cos(x * d) * np.sin(x * H) + np.sin(x * d) * np.cos(x * H)

    top = (n + 1) * math.pi / H
    grid = np.linspace(1.0, top, 40 * n)
    vals = f(grid)
    change = np.nonzero(np.sign(vals[1:]) != np.sign(vals[:-1]))[0]
    ks = np.array([scipy.optimize.brentq(f, grid[i], grid[i + 1], xtol=1e-16 * top)
                   for i in change])[:n]  # fmt: skip
    # psi = sin(k (h - y)) in the gap, B sin(k (y + d)) in the layer: B from the continuity
    # of psi at y = 0, or (where sin(kd) is small) of kappa dpsi/dy
    skd, ckd = np.sin(ks * d), np.cos(ks * d)
    b = np.where(np.abs(skd) > np.abs(ckd), np.sin(ks * H) / skd, -np.cos(ks * H) / (kap * ckd))
    gap = H / 2 - np.sin(2 * ks * H) / (4 * ks)
    lay = d / 2 - np.sin(2 * ks * d) / (4 * ks)
    return ks, gap + kap * b**2 * lay


@pytest.mark.parametrize("t_row", [D, 10 * D])
@pytest.mark.parametrize(
    "zt,zs",
    [((D, R), (0.0, R)), ((D, H / 2), (0.0, H / 2)), ((D, H - R), (0.0, H - R)),
     ((0.5e-6, 3 * R), (0.0, R)), ((50e-6, 20e-6), (0.0, 10e-6)), ((H, R), (0.0, 3 * R))],
)  # fmt: skip
def test_rows_over_the_dielectric_opc_match_the_3d_eigenmode_series(zt, zs, t_row):
    """Rows of point charges over the 20 um, kappa = 3 OPC layer: the layered line field plus
    the screened term of the row and of its images (the OPC's dielectric and substrate images
    (L1), the roll's) against the 3D point charges and their copies along z, each copy by the
    layered strip's 3D eigenmode series ``E = sum_m q psi_m(y0) k_m [psi_m(y) K1, chi_m(y) K0]
    (k_m rho) / (2 pi eps0 N_m)`` (eigenvalues by brentq, here). Tolerance 1e-8 relative
    (issue: 1e-4); measured 2e-15 to 2e-12."""
    layer = ls.Layer(20e-6, 3.0)
    geom = sf.StripGeometry(H, None, layer=layer, row_spacing_m=t_row)
    got = sf.field(np.array([zt]), np.array([zs]), Q / t_row, geom)[0]
    rho_min = math.hypot(zt[0] - zs[0], 0.0)
    n_modes = int(min(6000, 45.0 * H / (math.pi * max(rho_min, 1e-7)) + 50))
    k, norm = layered_k(n_modes, layer)
    k_max = int(math.ceil(12.0 * H / t_row))
    zz = np.arange(-k_max, k_max + 1) * t_row
    rho = np.hypot(zt[0] - zs[0], zz)
    amp = Q * np.sin(k * (H - zs[1])) * k / (2 * math.pi * EPS0 * norm)
    kr = np.outer(rho, k)
    e_rho = scipy.special.k1e(kr) * np.exp(-kr) @ (amp * np.sin(k * (H - zt[1])))
    e_y = scipy.special.k0e(kr) * np.exp(-kr) @ (amp * np.cos(k * (H - zt[1])))
    ref = np.array([np.sum(e_rho * (zt[0] - zs[0]) / rho), np.sum(e_y)])
    rel = np.linalg.norm(got - ref) / np.linalg.norm(ref)
    print(f"\nlayer, T = {t_row * 1e6:.1f} um, {zt} <- {zs}: |E| = {np.linalg.norm(ref):.4e}, "
          f"rel err {rel:.1e}")  # fmt: skip
    assert rel < 1e-8
