"""Tests of the development-gap electrostatics (Kim 2008, section 3.2, Eqs. 32-38, Fig. 8).

Run with ``python -m pytest tests/test_electrostatics.py -q -s`` to see the printed reports
(truncation error of the 50-term field, finite-difference comparison, round-off figures).
"""

import contextlib
import math
from collections.abc import Iterator

import numpy as np
import pytest
import scipy.integrate
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import taichi as ti

from taichi_dem import electrostatics as es
from taichi_dem import toner_plots
from taichi_dem.runtime import init_taichi

P = es.PAPER_FIELD_PARAMS  # L = h = 200 um, b = 30 um, V_ch = 500 V, N = 50 (Table 2, Fig. 10)
V_DEV = -300.0  # Fig. 10
EPS32 = float(np.finfo(np.float32).eps)
EPS64 = float(np.finfo(np.float64).eps)
N_TERMS = (10, 50, 100, 500)


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
@contextlib.contextmanager
def taichi_precision(precision: str) -> Iterator[None]:
    """Re-initialise Taichi (CPU) with ``default_fp`` = ``precision`` ('float32'/'float64')
    through taichi_dem.runtime.init_taichi, and restore the session's float64 runtime after."""
    init_taichi("cpu", precision)
    try:
        yield
    finally:
        init_taichi("cpu", "float64")


def gap_points(p: es.FieldParams) -> tuple[np.ndarray, np.ndarray]:
    """A grid over one period and the whole gap, including both walls and the image edges."""
    L, b, h = p.half_period_m, p.image_half_width_m, p.gap_m
    x = np.unique(np.concatenate([np.linspace(-L, L, 81), [-b, b, b + 1e-9, 0.5e-6]]))
    y = np.unique(np.concatenate([np.linspace(0.0, h, 41), [1e-9, 1e-7, 2.5e-6, 4e-6, h - 1e-9]]))
    return np.meshgrid(x, y)


def roundoff_scale(x: np.ndarray, y: np.ndarray, p: es.FieldParams, v_dev: float) -> np.ndarray:
    """Pointwise round-off yardstick [V/m] for the field sum (Eq. 38).

    ``sum_n n |k_n| exp(-alpha_n y) (1 + exp(-2 alpha_n (h - y))) + |q|``: the magnitude of the
    n-th term times ``n``, because the phase ``alpha_n x`` (direct) or ``n t`` (recurrence) of
    the n-th harmonic carries a relative rounding error that grows like ``n eps``.
    """
    alpha = es.fourier_coefficients(p)[0]
    k = np.abs(es._field_coefficients(p))
    n = np.arange(1, p.n_terms + 1)
    yy = y[..., None]
    w = k * np.exp(-alpha * yy) * (1.0 + np.exp(-2.0 * alpha * (p.gap_m - yy)))
    return (n * w).sum(axis=-1) + abs(p.q_V_per_m(v_dev))


def max_err_ratio(
    got: tuple[np.ndarray, np.ndarray], ref: tuple[np.ndarray, np.ndarray], scale: np.ndarray
) -> float:
    err = np.maximum(np.abs(got[0] - ref[0]), np.abs(got[1] - ref[1]))
    return float(np.max(err / scale))


def solve_laplace_fd(p: es.FieldParams, v_dev: float, nx: int, ny: int) -> dict[str, np.ndarray]:
    """Second-order finite-difference solution of Laplace's equation in the gap.

    5-point stencil on ``x_i = -L + i 2L/nx`` (periodic, ``nx`` points) and ``y_j = j h/ny``;
    Dirichlet ``phi = V_opc`` (the same *truncated* Fourier series, Eq. 32) at ``y = 0`` and
    ``phi = V_dev`` at ``y = h``; sparse LU (SuperLU).  The field is taken by central
    differences.  Returns values on the interior rows ``j = 1 .. ny-1``.
    """
    L, h = p.half_period_m, p.gap_m
    dx, dy = 2.0 * L / nx, h / ny
    x = -L + dx * np.arange(nx)
    y = dy * np.arange(ny + 1)
    ones = np.ones(nx)
    d2x = sp.diags([ones[:-1], -2.0 * ones, ones[:-1]], [-1, 0, 1], format="lil")
    d2x[0, nx - 1] = 1.0
    d2x[nx - 1, 0] = 1.0
    m = ny - 1
    onesy = np.ones(m)
    d2y = sp.diags([onesy[:-1], -2.0 * onesy, onesy[:-1]], [-1, 0, 1])
    # unknown (j, i) -> j * nx + i, j = 1 .. ny-1
    neg_lap = -(sp.kron(sp.eye(m), d2x.tocsr() / dx**2) + sp.kron(d2y / dy**2, sp.eye(nx)))
    v_opc = es.opc_potential(x, p)
    rhs = np.zeros((m, nx))
    rhs[0] += v_opc / dy**2
    rhs[-1] += v_dev / dy**2
    u = spla.splu(neg_lap.tocsc(), permc_spec="MMD_AT_PLUS_A").solve(rhs.ravel())
    phi = np.vstack([v_opc[None, :], u.reshape(m, nx), np.full((1, nx), v_dev)])
    ex = -(np.roll(phi, -1, axis=1) - np.roll(phi, 1, axis=1)) / (2.0 * dx)
    ey = -(phi[2:] - phi[:-2]) / (2.0 * dy)
    X, Y = np.meshgrid(x, y[1:-1])
    return {"x": X, "y": Y, "phi": phi[1:-1], "ex": ex[1:-1], "ey": ey}


# --------------------------------------------------------------------------------------------
# parameters and Fourier coefficients (Eq. 32-33)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"half_period_m": 0.0}, "half_period_m"),
        ({"image_half_width_m": -1e-6}, "image_half_width_m"),
        ({"gap_m": float("nan")}, "gap_m"),
        ({"image_half_width_m": 250e-6}, "image_half_width_m"),
        ({"n_terms": 0}, "n_terms"),
        ({"n_terms": 2.5}, "n_terms"),
    ],
)
def test_field_params_validation(kwargs: dict, name: str) -> None:
    """Invalid geometry (non-positive lengths, b >= L) or n_terms < 1 raise ValueError naming
    the offending field."""
    with pytest.raises(ValueError, match=name):
        es.FieldParams(**kwargs)


def test_fourier_coefficients_match_quadrature() -> None:
    """Eq. 33 are the Fourier coefficients of the OPC step potential (0 V for |x| < b, V_ch
    elsewhere, period 2L): a_0 = (1/2L) int V dx = V_ch (L-b)/L and a_n = (1/L) int V cos(alpha_n
    x) dx.  Reference: direct numerical quadrature (scipy.integrate.quad) of the step."""
    L, b, v = P.half_period_m, P.image_half_width_m, P.v_charge_V
    assert P.a0_V == pytest.approx(v * (L - b) / L, rel=1e-15)
    alpha, a_n, inv_d = es.fourier_coefficients(P)
    for n in (1, 2, 7, 50):
        quad = scipy.integrate.quad(
            lambda s: 1.0, b, L, weight="cos", wvar=n * math.pi / L, epsabs=1e-14 * L
        )[0]
        ref = 2.0 * v * quad / L  # even integrand: (1/L) * 2 * int_b^L
        assert a_n[n - 1] == pytest.approx(ref, rel=1e-10, abs=1e-12 * v)
    assert np.all(np.isfinite(inv_d)) and np.all(inv_d >= 1.0)
    assert alpha[0] == pytest.approx(math.pi / L, rel=1e-15)


def test_opc_series_converges_to_step() -> None:
    """With many terms the Fourier series of Eq. 32 approaches the step of Fig. 9 (0 V in the
    image area, V_ch outside) away from the discontinuities at x = +-b; the partial-sum error
    decays like 1/(N * distance).  Reference: the step itself."""
    p = es.FieldParams(n_terms=4000)
    L, b, v = p.half_period_m, p.image_half_width_m, p.v_charge_V
    inside = np.linspace(-b + 10e-6, b - 10e-6, 41)
    outside = np.linspace(b + 10e-6, L, 41)
    assert np.max(np.abs(es.opc_potential(inside, p))) < 0.5
    assert np.max(np.abs(es.opc_potential(outside, p) - v)) < 0.5
    assert np.max(np.abs(es.opc_potential(-outside, p) - v)) < 0.5


# --------------------------------------------------------------------------------------------
# potential and field (Eq. 34-38)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n_terms", N_TERMS)
def test_boundary_conditions(n_terms: int) -> None:
    """phi(x, 0) equals the Fourier sum V_opc(x) of Eq. 32 and phi(x, h) = V_dev (Eq. 34-37),
    both to round-off.  Reference: opc_potential (Eq. 32) and the roll voltage."""
    p = es.FieldParams(n_terms=n_terms)
    x = np.linspace(-p.half_period_m, p.half_period_m, 401)
    scale = np.abs(es.fourier_coefficients(p)[1]).sum() + P.v_charge_V
    bottom = es.potential(x, 0.0, V_DEV, p)
    np.testing.assert_allclose(bottom, es.opc_potential(x, p), rtol=0, atol=16 * EPS64 * scale)
    for v_dev in (V_DEV, 1200.0):
        top = es.potential(x, p.gap_m, v_dev, p)
        np.testing.assert_allclose(top, v_dev, rtol=0, atol=16 * EPS64 * abs(v_dev))


def test_stable_form_equals_printed_eq34() -> None:
    """The overflow-free rewrite equals Eq. 34-37 as printed (phi_n = a_n / (1 + B_n),
    B_n = -exp(2 alpha_n h)) wherever the printed form can be evaluated in float64 (N = 100:
    exp(2 alpha_100 h) = exp(628) is still representable), and the printed form does overflow
    for N = 500 in float64 (exp(3142)) and for the paper's N = 50 in float32 (exp(314)).
    Reference: literal Eq. 34-37."""
    p = es.FieldParams(n_terms=100)
    X, Y = gap_points(p)
    alpha, a_n, _ = es.fourier_coefficients(p)
    b_n = -np.exp(2.0 * alpha * p.gap_m)
    phi_n = a_n / (1.0 + b_n)
    yy, xx = Y[..., None], X[..., None]
    printed = phi_n * np.cos(alpha * xx) * (np.exp(alpha * yy) + b_n * np.exp(-alpha * yy))
    printed = printed.sum(axis=-1) + p.a0_V + (V_DEV - p.a0_V) / p.gap_m * Y
    np.testing.assert_allclose(es.potential(X, Y, V_DEV, p), printed, rtol=0, atol=1e-10)
    with np.errstate(over="ignore"):
        alpha500 = es.fourier_coefficients(es.FieldParams(n_terms=500))[0][-1]
        assert not np.isfinite(np.exp(2.0 * alpha500 * P.gap_m))
        assert not np.isfinite(
            np.exp(np.float32(2.0 * es.fourier_coefficients(P)[0][-1] * P.gap_m))
        )
    phi500 = es.potential(X, Y, V_DEV, es.FieldParams(n_terms=500))
    assert np.all(np.isfinite(phi500))


def test_field_is_minus_gradient_of_potential() -> None:
    """E = -grad phi (Eq. 38): the analytic field equals central differences of the potential
    with step d = 1 nm, within the difference formula's own error, bounded pointwise by
    d^2/6 sum_n |k_n| alpha_n^2 exp(-alpha_n y) (1 + exp(-2 alpha_n (h-y))) (third derivative)
    plus the round-off 4 eps64 max|phi| / d.  Reference: numerical differentiation of
    potential()."""
    d = 1e-9
    X, Y = gap_points(P)
    Y = np.clip(Y, d, P.gap_m - d)
    ex, ey = es.field(X, Y, V_DEV, P)
    phi = es.potential(X, Y, V_DEV, P)
    fx = -(es.potential(X + d, Y, V_DEV, P) - es.potential(X - d, Y, V_DEV, P)) / (2 * d)
    fy = -(es.potential(X, Y + d, V_DEV, P) - es.potential(X, Y - d, V_DEV, P)) / (2 * d)
    alpha = es.fourier_coefficients(P)[0]
    k = np.abs(es._field_coefficients(P))
    yy = Y[..., None]
    third = (k * alpha**2 * np.exp(-alpha * yy) * (1 + np.exp(-2 * alpha * (P.gap_m - yy)))).sum(-1)
    # 1.25: the third derivative is bounded at the stencil centre, not over [x-d, x+d]
    tol = 1.25 * d**2 / 6.0 * third + 4 * EPS64 * np.max(np.abs(phi)) / d
    assert np.all(np.abs(ex - fx) <= tol)
    assert np.all(np.abs(ey - fy) <= tol)
    print(
        f"\nmax |E - (-grad_FD phi)| = {np.max(np.abs(ex - fx)):.3g} (x), "
        f"{np.max(np.abs(ey - fy)):.3g} (y) V/m; max tolerance {np.max(tol):.3g} V/m; "
        f"max |E| {np.max(np.hypot(ex, ey)):.3g} V/m"
    )


@pytest.mark.slow
def test_field_matches_finite_difference_laplace() -> None:
    """The series solution (Eq. 34-38, N = 50) solves Laplace's equation with the truncated
    V_opc (Eq. 32) at y = 0 and V_dev at y = h.  Reference: an independent 5-point finite-
    difference solution (scipy.sparse, periodic in x) on two grids, dx = dy = 1.25 um and
    0.625 um.  Away from the image edge (y >= 8 um, ||x| - b| >= 10 um) the FD error must be
    second order (observed order 2 +- 0.2), the analytic solution must lie within 1.5x the
    Richardson error bar |E_fine - E_coarse| / 3 of the fine grid, and the Richardson
    extrapolation (4 E_fine - E_coarse) / 3 must be >= 4x closer to the series than E_fine."""
    coarse = solve_laplace_fd(P, V_DEV, 320, 160)
    fine = solve_laplace_fd(P, V_DEV, 640, 320)
    sub = (slice(1, None, 2), slice(None, None, 2))  # fine nodes coinciding with coarse nodes
    X, Y = coarse["x"], coarse["y"]
    np.testing.assert_allclose(fine["x"][sub], X, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fine["y"][sub], Y, rtol=0, atol=1e-15)
    ex, ey = es.field(X, Y, V_DEV, P)
    exact = {"phi": es.potential(X, Y, V_DEV, P), "ex": ex, "ey": ey}
    mask = (Y >= 8e-6) & (np.abs(np.abs(X) - P.image_half_width_m) >= 10e-6)
    print()
    for key in ("phi", "ex", "ey"):
        c, f, a = coarse[key][mask], fine[key][sub][mask], exact[key][mask]
        err_c = np.max(np.abs(c - a))
        err_f = np.max(np.abs(f - a))
        bar_f = np.max(np.abs(f - c)) / 3.0
        err_rich = np.max(np.abs((4.0 * f - c) / 3.0 - a))
        order = math.log2(err_c / err_f)
        print(
            f"FD vs series {key:3s}: max|series|={np.max(np.abs(a)):.3e} err(1.25um)={err_c:.3e} "
            f"err(0.625um)={err_f:.3e} order={order:.2f} richardson bar={bar_f:.3e} "
            f"err(richardson)={err_rich:.3e}"
        )
        assert 1.8 < order < 2.2
        assert err_f <= 1.5 * bar_f
        assert err_rich <= 0.25 * err_f
        assert err_f < 2e-3 * np.max(np.abs(a))


# --------------------------------------------------------------------------------------------
# precision, finiteness, recurrence (numpy and Taichi)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n_terms", N_TERMS)
def test_numpy_precision_and_finiteness(n_terms: int) -> None:
    """Everywhere in the gap (0 <= y <= h, including both walls and the image edges) the numpy
    field (direct and recurrence) is finite in float32 and float64; float32 agrees with float64
    to float32 round-off (<= 8 eps32 * sum_n n |term_n|, see roundoff_scale) and the two float64
    methods agree to float64 round-off (<= 64 eps64 * the same).  Reference: float64 direct."""
    p = es.FieldParams(n_terms=n_terms)
    X, Y = gap_points(p)
    scale = roundoff_scale(X, Y, p, V_DEV)
    ref = es.field(X, Y, V_DEV, p)
    rec = es.field_recurrence(X, Y, V_DEV, p)
    assert all(np.all(np.isfinite(c)) for c in ref + rec)
    assert max_err_ratio(rec, ref, scale) <= 64 * EPS64
    for fn in (es.field, es.field_recurrence):
        got = fn(X, Y, V_DEV, p, dtype=np.float32)
        assert got[0].dtype == np.float32 and got[1].dtype == np.float32
        assert all(np.all(np.isfinite(c)) for c in got)
        assert max_err_ratio(got, ref, scale) <= 8 * EPS32
    phi32 = es.potential(X, Y, V_DEV, p, dtype=np.float32)
    assert phi32.dtype == np.float32 and np.all(np.isfinite(phi32))
    phi_scale = np.abs(es.fourier_coefficients(p)[1]).sum() + 2 * abs(V_DEV) + p.v_charge_V
    assert np.max(np.abs(phi32 - es.potential(X, Y, V_DEV, p))) <= 8 * n_terms * EPS32 * phi_scale


def test_numpy_rejects_points_outside_gap() -> None:
    """The numpy evaluators are defined on 0 <= y <= h only (outside it the stable form is not
    bounded) and raise ValueError; the dtype must be float32 or float64."""
    with pytest.raises(ValueError, match="gap"):
        es.field(0.0, -1e-6, V_DEV, P)
    with pytest.raises(ValueError, match="gap"):
        es.potential(0.0, P.gap_m * 1.01, V_DEV, P)
    with pytest.raises(ValueError, match="dtype"):
        es.field(0.0, 1e-6, V_DEV, P, dtype=np.float16)


@pytest.mark.parametrize("n_terms", N_TERMS)
def test_taichi_float64_matches_numpy(ti_cpu: None, n_terms: int) -> None:
    """The Taichi funcs (direct and recurrence, default_fp = f64) are finite everywhere in the
    gap and equal the numpy float64 field (Eq. 38) to round-off (<= 64 eps64 sum_n n|term_n|);
    direct and recurrence agree with each other to the same bound.  Reference: numpy field."""
    p = es.FieldParams(n_terms=n_terms)
    X, Y = gap_points(p)
    scale = roundoff_scale(X, Y, p, V_DEV)
    ref = es.field(X, Y, V_DEV, p)
    got = {m: es.field_on_points(X, Y, V_DEV, p, method=m) for m in ("direct", "recurrence")}
    for m, e in got.items():
        assert e[0].dtype == np.float64
        assert all(np.all(np.isfinite(c)) for c in e), m
        assert max_err_ratio(e, ref, scale) <= 64 * EPS64, m
    diff = max(np.max(np.abs(a - b)) for a, b in zip(got["direct"], got["recurrence"], strict=True))
    print(f"\nN={n_terms}: max |direct - recurrence| (Taichi f64) = {diff:.3e} V/m")
    assert max_err_ratio(got["direct"], got["recurrence"], scale) <= 64 * EPS64


def test_taichi_float32_finite_and_accurate(ti_cpu: None) -> None:
    """With default_fp = f32 both Taichi methods are finite for every point of the gap and
    n_terms in (10, 50, 100, 500) and agree with the numpy float64 field to float32 round-off
    (<= 8 eps32 sum_n n|term_n|).  Reference: numpy field in float64."""
    with taichi_precision("float32"):
        for n_terms in N_TERMS:
            p = es.FieldParams(n_terms=n_terms)
            X, Y = gap_points(p)
            scale = roundoff_scale(X, Y, p, V_DEV)
            ref = es.field(X, Y, V_DEV, p)
            for m in ("direct", "recurrence"):
                got = es.field_on_points(X, Y, V_DEV, p, method=m)
                assert got[0].dtype == np.float32
                assert all(np.all(np.isfinite(c)) for c in got), (n_terms, m)
                ratio = max_err_ratio(got, ref, scale)
                assert ratio <= 8 * EPS32, (n_terms, m, ratio / EPS32)


def test_taichi_clamps_y_to_gap(ti_cpu: None) -> None:
    """A particle centre slightly outside the gap (overlapping a wall) sees the wall's field:
    the Taichi func clamps y to [0, h], so its values stay finite (no exp overflow)."""
    p = es.FieldParams(n_terms=500)
    x = np.array([-P.image_half_width_m, 0.0, 50e-6])
    for m in ("direct", "recurrence"):
        below = es.field_on_points(x, -20e-6, V_DEV, p, method=m)
        at0 = es.field_on_points(x, 0.0, V_DEV, p, method=m)
        above = es.field_on_points(x, p.gap_m + 20e-6, V_DEV, p, method=m)
        at_h = es.field_on_points(x, p.gap_m, V_DEV, p, method=m)
        np.testing.assert_array_equal(below[0], at0[0])
        np.testing.assert_array_equal(below[1], at0[1])
        np.testing.assert_array_equal(above[0], at_h[0])
        np.testing.assert_array_equal(above[1], at_h[1])
        assert all(np.all(np.isfinite(c)) for c in below + above)


def test_make_taichi_field_rejects_unknown_method(ti_cpu: None) -> None:
    """Only the 'direct' and 'recurrence' methods exist."""
    with pytest.raises(ValueError, match="method"):
        es.make_taichi_field(P, method="chebyshev")


# --------------------------------------------------------------------------------------------
# truncation error report
# --------------------------------------------------------------------------------------------
def test_truncation_error_report() -> None:
    """Report how far the paper's 50-term field is from the converged series at the heights of
    toner centres resting on the OPC (y = r = 4 um and 2.5 um, Table 2).  The worst point is at
    the image edge x = +-b, where the tail is ~ (V_ch/L) exp(-alpha_{N+1} y) / (1 - exp(-alpha_1
    y)) (each term ~ (2 V_ch / L) sin^2(alpha_n b), mean 1/2); the measurement must agree with
    this estimate to 20 %, decrease with N, and the reference must be converged (doubling n_ref
    changes nothing)."""
    print()
    for y in (4e-6, 2.5e-6):
        res = {}
        for n in (50, 100, 150):
            r = es.truncation_error(y, es.FieldParams(n_terms=n), V_DEV, n_x=2001)
            res[n] = r
            print(
                f"y={y * 1e6:.1f} um N={n:3d}: max|E_N - E_conv| = {r.abs_error_V_per_m:.4e} V/m "
                f"at x={r.x_at_max_m * 1e6:+.2f} um, max|E_conv| = {r.max_field_V_per_m:.4e} V/m,"
                f" relative {r.rel_error:.3%} (n_ref={r.n_ref})"
            )
        r50 = res[50]
        a1 = math.pi / P.half_period_m
        estimate = P.v_charge_V / P.half_period_m * math.exp(-51 * a1 * y) / -math.expm1(-a1 * y)
        assert r50.abs_error_V_per_m == pytest.approx(estimate, rel=0.2)
        assert abs(abs(r50.x_at_max_m) - P.image_half_width_m) < 1e-6
        assert res[50].abs_error_V_per_m > res[100].abs_error_V_per_m > res[150].abs_error_V_per_m
        again = es.truncation_error(y, P, V_DEV, n_ref=2 * r50.n_ref, n_x=2001)
        assert again.abs_error_V_per_m == pytest.approx(r50.abs_error_V_per_m, rel=1e-9)
        # the tail sum used by truncation_error equals the explicit difference of two fields
        p_ref = es.FieldParams(n_terms=r50.n_ref)
        xm = r50.x_at_max_m
        d = np.hypot(*np.subtract(es.field(xm, y, V_DEV, P), es.field(xm, y, V_DEV, p_ref)))
        assert float(d) == pytest.approx(r50.abs_error_V_per_m, rel=1e-9)
    with pytest.raises(ValueError):
        es.truncation_error(0.0, P, V_DEV)


# --------------------------------------------------------------------------------------------
# development-roll waveform (Fig. 8, Table 2)
# --------------------------------------------------------------------------------------------
def test_waveform_levels_duty_phase() -> None:
    """Fig. 8 / Table 2: +1200 V for the first 30 % of each 500 us period (2 kHz), -300 V for
    the remaining 70 %; mean 150 V; periodic, also for t < 0; high_first=False moves the
    high part to the end of the period.  Reference: Table 2 values."""
    w = es.PAPER_WAVEFORM
    T = w.period_s
    assert T == pytest.approx(500e-6)
    t = (np.arange(200_000) + 0.5) / 200_000 * T  # cell centres of one period
    v = es.roll_voltage(t, w)
    assert set(np.unique(v)) == {1200.0, -300.0}
    assert np.mean(v == 1200.0) == pytest.approx(0.3, abs=1e-5)
    assert np.mean(v) == pytest.approx(w.mean_V, abs=0.01) and w.mean_V == pytest.approx(150.0)
    probe = np.array([0.0, 0.001, 0.299, 0.301, 0.5, 0.999]) * T
    np.testing.assert_array_equal(es.roll_voltage(probe, w), [1200, 1200, 1200, -300, -300, -300])
    np.testing.assert_array_equal(es.roll_voltage(probe + 3 * T, w), es.roll_voltage(probe, w))
    np.testing.assert_array_equal(es.roll_voltage(probe - 2 * T, w), es.roll_voltage(probe, w))
    assert float(es.roll_voltage(0.2 * T, w)) == 1200.0
    late = es.Waveform(high_first=False)
    np.testing.assert_array_equal(
        es.roll_voltage(probe, late), [-300, -300, -300, -300, -300, 1200]
    )
    assert es.roll_voltage(0.75 * T, late) == 1200.0 and es.roll_voltage(0.65 * T, late) == -300
    for kwargs in ({"duty": 0.0}, {"duty": 1.0}, {"frequency_Hz": -1.0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            es.Waveform(**kwargs)


def _voltage_sampler(w: es.Waveform):
    """A kernel evaluating make_taichi_roll_voltage(w) on an array of times."""
    voltage = es.make_taichi_roll_voltage(w)

    @ti.kernel
    def sample(ts: ti.types.ndarray(ndim=1), out: ti.types.ndarray(ndim=1)):
        for i in range(ts.shape[0]):
            out[i] = voltage(ts[i])

    return sample


def test_taichi_roll_voltage_matches_numpy(ti_cpu: None) -> None:
    """The Taichi voltage(t) func reproduces roll_voltage (Fig. 8) away from the switching
    instants, for both phase conventions.  Reference: numpy roll_voltage."""
    for w in (es.PAPER_WAVEFORM, es.Waveform(high_first=False, duty=0.25)):
        sample = _voltage_sampler(w)
        frac = np.linspace(-1.0, 3.0, 4001)
        edge = w.duty if w.high_first else 1.0 - w.duty
        frac = frac[(np.abs(frac % 1.0 - edge) > 1e-6) & (np.abs(frac - np.round(frac)) > 1e-6)]
        ts = frac * w.period_s
        out = np.zeros_like(ts)
        sample(ts, out)
        np.testing.assert_array_equal(out, es.roll_voltage(ts, w))


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------
def test_plots_are_written(tmp_path) -> None:
    """Smoke test: Fig. 10-like potential map (V_dev = -300 V) and Fig. 8-like waveform are
    written as non-empty PNG files."""
    f1 = toner_plots.plot_potential(P, V_DEV, tmp_path / "potential.png", nx=121, ny=61)
    f2 = toner_plots.plot_waveform(es.PAPER_WAVEFORM, tmp_path / "waveform.png", periods=2)
    for f in (f1, f2):
        assert f.exists() and f.stat().st_size > 1000
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
