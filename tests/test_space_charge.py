"""Tests of the Taichi space-charge evaluator (taichi_dem.space_charge) against the float64
O(N^2) reference of taichi_dem.strip_field (itself checked against the image series, the cot
formula and an FD Poisson solve in test_strip_field.py).  ``-s`` prints the measured errors.
"""

import math

import numpy as np
import pytest
import taichi as ti

from taichi_dem import space_charge as sc
from taichi_dem import strip_field as sf
from taichi_dem.runtime import init_taichi

H = 200e-6


def toner_rows(n: int, period: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` toner (radii 2.5-4 um, 20 uC/g, D = 8 um) in three rows on each plate (8 um
    cells, no overlaps) and a few in flight; positions [m], line charges [C/m]."""
    rng = np.random.default_rng(seed)
    ncol = int(round(period / 8e-6))
    rows = np.array([4e-6, 12e-6, 20e-6, H - 20e-6, H - 12e-6, H - 4e-6])
    n_fly = max(1, n // 50)
    cells = rng.choice(ncol * rows.size, size=n - n_fly, replace=False)
    r = rng.uniform(2.5e-6, 4e-6, n)
    slack = 4e-6 - r[: n - n_fly]
    x = (cells % ncol + 0.5) * 8e-6 + rng.uniform(-1, 1, n - n_fly) * slack
    y = rows[cells // ncol] + rng.uniform(-1, 1, n - n_fly) * slack
    x = np.concatenate([x, rng.uniform(0, period, n_fly)])
    y = np.concatenate([y, rng.uniform(30e-6, H - 30e-6, n_fly)])
    lam = sf.line_charge_C_per_m(sf.toner_charge_C(r, 1100.0, 0.02), 8e-6)
    return np.column_stack([x, y]), lam


@pytest.fixture(scope="module")
def scene():
    period = 1200e-6  # three field periods 2L
    xy, lam = toner_rows(700, period)
    ref = sf.field_at_particles(xy, lam, sf.StripGeometry(H, period))
    return xy, lam, period, ref


def rel_errors(e: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.linalg.norm(e - ref, axis=1) / np.linalg.norm(ref, axis=1)


@pytest.mark.parametrize("n_sub,symmetric", [(1, True), (2, True), (1, False)])
def test_near_far_matches_reference(scene, n_sub, symmetric):
    """Near bins exact + the modes for a far bound of 1e-12 K per source (96 at 20 um)
    reproduce the reference field at every one of 700 toner (two layers, flyers, three field
    periods) to 2e-13 relative per particle (float64; measured 3e-14-5e-14), with 1 or 2
    bins per cut-off and with the near pairs evaluated once per pair (symmetric) or per target."""
    xy, lam, period, ref = scene
    m = sc.modes_for_tolerance(H, 20e-6, 1e-12)
    f = sc.SpaceChargeField(len(lam), H, period, 20e-6, m, n_sub=n_sub, symmetric=symmetric)
    err = rel_errors(f.evaluate_numpy(xy, lam), ref)
    print(f"\nn_sub={n_sub}: max rel err {err.max():.1e}, bound {f.error_bound_per_source:.1e}")
    assert err.max() < 2e-13


@pytest.mark.parametrize(
    "cutoff,n_modes", [(20e-6, 0), (100e-6, 0), (200e-6, 0), (20e-6, 10), (20e-6, 30), (50e-6, 8)]
)
def test_error_is_within_the_truncation_bound(scene, cutoff, n_modes):
    """The error at each particle stays below ``far_truncation_bound(h, d, M) * sum_j |K_j|``
    (every source at least the far distance d away; M = 0 is a plain cut-off pair sum), and the
    bound is not vacuous: the error is at least 1e-4 of it.  Reference: field_at_particles."""
    xy, lam, period, ref = scene
    f = sc.SpaceChargeField(len(lam), H, period, cutoff, n_modes, n_sub=1)
    e = f.evaluate_numpy(xy, lam)
    err = np.linalg.norm(e - ref, axis=1)
    bound = f.error_bound_per_source * np.sum(np.abs(lam)) / (4.0 * sf.EPS0 * H)
    rel = rel_errors(e, ref)
    print(f"\nw={cutoff * 1e6:g} um M={n_modes}: max rel {rel.max():.1e}, err/bound "
          f"{err.max() / bound:.1e}")  # fmt: skip
    assert err.max() <= bound
    assert err.max() >= 1e-4 * bound


def test_single_particle_feels_its_images_and_copies():
    """One particle: the field is the cot image field plus its own periodic copies
    (strip_field.self_field; closed form checked against the image series) to 1e-12, for
    heights from 3 um to mid-gap, in a 400 um box (copies matter) and 2 mm box."""
    for period in (400e-6, 2000e-6):
        for y in (3e-6, 30e-6, 100e-6, 185e-6):
            xy = np.array([[123e-6, y]])
            ref = sf.self_field(xy, 1e-9, sf.StripGeometry(H, period))[0]
            f = sc.SpaceChargeField(1, H, period, period / 5, 20, n_sub=1)
            e = f.evaluate_numpy(xy, np.array([1e-9]))[0]
            scale = 1e-9 / (4.0 * sf.EPS0 * H)
            assert np.max(np.abs(e - ref)) < 1e-12 * max(np.abs(ref).max(), scale)


def test_periodic_seam_and_wrapping():
    """Pairs across the seam of a 400 um box, positions given outside [x0, x0 + P), and a
    shifted box origin x0 all give the reference field (strip_field with copies) to 1e-10."""
    period = 400e-6
    rng = np.random.default_rng(5)
    xy = np.column_stack(
        [np.concatenate([rng.uniform(0, 15e-6, 10), rng.uniform(385e-6, 400e-6, 10)]),
         rng.uniform(3e-6, H - 3e-6, 20)]
    )  # fmt: skip
    lam = rng.uniform(-1, 1, 20) * 1e-9
    ref = sf.field_at_particles(xy, lam, sf.StripGeometry(H, period))
    shifted = xy.copy()
    shifted[::3, 0] += period * np.array([1, -1, 3, -2, 1, -1, 2])
    for x0, pts in ((0.0, xy), (0.0, shifted), (-137e-6, xy)):
        f = sc.SpaceChargeField(20, H, period, 40e-6, 41, n_sub=2, x0_m=x0)
        err = rel_errors(f.evaluate_numpy(pts, lam), ref)
        assert err.max() < 1e-10


@pytest.mark.slow
def test_float32_runtime(scene):
    """In a float32 Taichi runtime the same evaluator (cut-off 20 um, 40 modes: bound 2e-7)
    stays within 6e-5 of the float64 reference at every particle (measured 1.4e-5: float32
    round-off of sin(a y) and exp(a dx) enters the near pairs as eps / (a r))."""
    xy, lam, period, ref = scene
    init_taichi("cpu", "float32")
    try:
        f = sc.SpaceChargeField(len(lam), H, period, 20e-6, 40)
        err = rel_errors(f.evaluate_numpy(xy, lam), ref)
    finally:
        init_taichi("cpu", "float64")
    print(f"\nfloat32: max rel err {err.max():.1e}")
    assert err.max() < 6e-5


def test_modes_for_tolerance_and_bound():
    """``modes_for_tolerance`` returns the smallest M meeting the closed-form bound
    ``4 r^(M+1) / (1 - r)``, ``r = exp(-pi d / h)``."""
    for d in (10e-6, 20e-6, 40e-6):
        for tol in (1e-2, 1e-6):
            m = sc.modes_for_tolerance(H, d, tol)
            r = math.exp(-math.pi * d / H)
            assert 4 * r ** (m + 1) / (1 - r) <= tol < 4 * r**m / (1 - r)


def test_bad_parameters_are_rejected():
    """Too long a cut-off for the period, n_sub out of 1..2, negative modes, arrays of the
    wrong size: one clear ValueError each."""
    with pytest.raises(ValueError, match="cutoff_m"):
        sc.SpaceChargeField(10, H, 400e-6, 200e-6, 10)
    with pytest.raises(ValueError, match="n_sub"):
        sc.SpaceChargeField(10, H, 400e-6, 20e-6, 10, n_sub=0)
    with pytest.raises(ValueError, match="n_modes"):
        sc.SpaceChargeField(10, H, 400e-6, 20e-6, -1)
    with pytest.raises(ValueError, match="n_sub"):
        sc.SpaceChargeField(10, H, 4000e-6, 20e-6, 10, n_sub=3)
    with pytest.raises(ValueError, match="tol"):
        sc.modes_for_tolerance(H, 20e-6, 0.0)
    f = sc.SpaceChargeField(10, H, 400e-6, 20e-6, 10)
    with pytest.raises(ValueError, match="xy must have shape"):
        f.evaluate_numpy(np.zeros((11, 2)), 0.0)
    vec2 = ti.types.vector(2, ti.f64)
    with pytest.raises(ValueError, match="pos holds 11 particles"):
        f.evaluate(ti.ndarray(vec2, 11), ti.ndarray(ti.f64, 10), ti.ndarray(vec2, 10))
