"""Case 5: the development field alone (Kim 2008 Eq. 38) on a grid in the gap.

The Taichi field func the engine uses (``taichi_dem.electrostatics.field_series``, every
parameter a runtime value) against the converged float64 numpy sum (per height, every term
until exp(-alpha_n y) < 1e-17).
"""

# no ``from __future__ import annotations``: the Taichi kernel below needs real annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import taichi as ti

from taichi_dem.electrostatics import FieldParams, field, fourier_coefficients
from taichi_dem.field_kernels import field_points_kernel
from taichi_dem.runtime import init_taichi, numpy_real, taichi_real
from taichi_dem.timing import Timing, repeat

from ..common import (
    CaseResult,
    Row,
    e,
    fastest,
    fmt_time,
    g,
    log,
    md_table,
    meets,
    pct,
    plot_case,
    section,
)

PLOT = "field.png"
V_DEV = -300.0  # V
R_MIN = 2.5e-6  # m, the grid's distance to the OPC and the roll (the smallest toner radius)


def plan(quick: bool) -> dict[str, Any]:
    """n_terms, methods, precisions, grid size and kernel launches per timed repeat."""
    if quick:
        return {
            "n_terms": (10, 50),
            "methods": ("direct", "recurrence"),
            "precisions": ("float64",),
            "nx": 200,
            "ny": 100,
            "launches": 3,
        }
    return {
        "n_terms": (10, 25, 50, 100),
        "methods": ("direct", "recurrence"),
        "precisions": ("float64", "float32"),
        "nx": 400,
        "ny": 250,
        "launches": 5,
    }


def converged_field(
    x: np.ndarray, y: np.ndarray, v_dev: float, p: FieldParams, tail: float = 1e-17
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 38 in float64 with, per height y, every term until exp(-alpha_n y) < tail.

    The n-th term is bounded by 2 |k_n| exp(-alpha_n y) (k_n = a_n alpha_n / D_n, Eq. 33,
    35-36, independent of the truncation), so the omitted tail is below ~1e-16 of the field.
    At least 110 terms are kept (more than any truncation the report assesses).
    """
    xf, yf = np.ravel(x), np.ravel(y)
    ex, ey = np.empty_like(xf), np.empty_like(xf)
    ys, inv = np.unique(yf, return_inverse=True)
    for k, yy in enumerate(ys):
        n = max(110, math.ceil(-math.log(tail) * p.half_period_m / (math.pi * yy)))
        pk = FieldParams(p.half_period_m, p.image_half_width_m, p.gap_m, p.v_charge_V, n)
        idx = np.nonzero(inv == k)[0]
        ex[idx], ey[idx] = field(xf[idx], yf[idx], v_dev, pk)
    return ex.reshape(np.shape(x)), ey.reshape(np.shape(x))


class _Grid:
    """The grid points and the reference field on them."""

    def __init__(self, nx: int, ny: int) -> None:
        p0 = FieldParams()
        self.p0 = p0
        xs = np.linspace(-p0.half_period_m, p0.half_period_m, nx, endpoint=False)
        self.ys = np.linspace(R_MIN, p0.gap_m - R_MIN, ny)
        self.gx, self.gy = (a.ravel() for a in np.meshgrid(xs, self.ys))
        t0 = time.perf_counter()
        self.rx, self.ry = converged_field(self.gx, self.gy, V_DEV, p0)
        self.ref_s = time.perf_counter() - t0
        emag = np.hypot(self.rx, self.ry)
        self.emax, self.emean = float(emag.max()), float(emag.mean())

    def numpy_error(self, n: int, sel: Any = slice(None)) -> float:
        """Max |E - E_ref| / max |E_ref| of the float64 numpy sum of n terms on sel."""
        fx, fy = field(self.gx[sel], self.gy[sel], V_DEV, FieldParams(n_terms=n))
        return float(np.hypot(fx - self.rx[sel], fy - self.ry[sel]).max()) / self.emax

    def terms_for(self, tol: float, lo_n: int, hi_n: int = 4000) -> int | None:
        """Fewest terms whose float64 truncation error on the lowest row (where |E| and the
        error peak) is within tol of max |E|: bisection on n; None outside (lo_n, hi_n]."""
        low = self.gy == self.ys[0]
        if not (self.numpy_error(lo_n, low) > tol and self.numpy_error(hi_n, low) <= tol):
            return None
        while hi_n - lo_n > 1:
            mid = (lo_n + hi_n) // 2
            lo_n, hi_n = (lo_n, mid) if self.numpy_error(mid, low) <= tol else (mid, hi_n)
        return hi_n


def _launch_and_time(
    pts: tuple[Any, Any, Any], prec: str, method: str, n: int, batch: int, repeats: int
) -> tuple[Timing, np.ndarray]:
    """Compile (first launch, untimed), then time batches of launches; returns the timing
    per launch and the field of the last launch (float64)."""
    npr = numpy_real(prec)
    fp = FieldParams(n_terms=n)
    alpha, a_n, inv_d = fourier_coefficients(fp)
    coeff = ti.ndarray(taichi_real(prec), n)
    coeff.from_numpy((a_n * alpha * inv_d).astype(npr))  # k_n of Eq. 33, 35-36
    args = (*pts, coeff, n, math.pi / fp.half_period_m, fp.gap_m, fp.a0_V, V_DEV)
    rec = method == "recurrence"

    def launches(k: int) -> None:
        for _ in range(k):
            field_points_kernel(*args, rec)

    launches(1)  # compiles (once per precision and method: the rest are runtime values)
    ti.sync()
    timing = repeat(lambda: launches(batch), repeats, sync=ti.sync).per(batch)
    return timing, pts[2].to_numpy().astype(np.float64)


def _timed_rows(
    grid: _Grid, prec: str, p: dict[str, Any], repeats: int, tol: float, trunc: dict[int, float]
) -> list[Row]:
    """One precision: every method and n_terms, timed per launch, errors on the grid."""
    init_taichi("cpu", prec)
    real, npr = taichi_real(prec), numpy_real(prec)
    npts = grid.gx.size
    xs, ys = ti.ndarray(real, npts), ti.ndarray(real, npts)
    out = ti.ndarray(real, (npts, 2))
    xs.from_numpy(grid.gx.astype(npr))
    ys.from_numpy(grid.gy.astype(npr))
    rows = []
    for method in p["methods"]:
        for n in p["n_terms"]:
            timing, ef = _launch_and_time((xs, ys, out), prec, method, n, p["launches"], repeats)
            err = np.hypot(ef[:, 0] - grid.rx, ef[:, 1] - grid.ry)
            row: Row = {
                "knob": f"{method}, {prec}",
                "setting": str(n),
                "precision": prec,
                "method": method,
                "n_terms": n,
                "timing": timing.as_dict(),
                "values": {
                    "max_abs_V_per_m": float(err.max()),
                    "mean_abs_V_per_m": float(err.mean()),
                    "ns_per_point": timing.median_s / npts * 1e9,
                    "truncation_alone_max_rel": trunc[n],
                },
                "errors": {
                    "max_rel": float(err.max()) / grid.emax,
                    "mean_rel": float(err.mean()) / grid.emean,
                },
            }
            row["meets"] = row["errors"]["max_rel"] <= tol
            rows.append(row)
            log(
                f"field {method} {prec} n = {n}: max err {e(row['errors']['max_rel'])} of "
                f"max|E|, {row['values']['ns_per_point']:.1f} ns/point"
            )
    return rows


def run_case(p: dict[str, Any], repeats: int, tol: float) -> dict[str, Any]:
    """The Taichi field func on an nx x ny grid against the converged float64 sum."""
    grid = _Grid(p["nx"], p["ny"])
    log(f"field reference on {grid.gx.size} points: {grid.ref_s:.1f} s, max |E| {grid.emax:.3g}")
    terms_for_tol = grid.terms_for(tol, max(p["n_terms"]))
    trunc = {n: grid.numpy_error(n) for n in p["n_terms"]}
    rows: list[Row] = []
    for prec in p["precisions"]:
        rows += _timed_rows(grid, prec, p, repeats, tol, trunc)
    return {
        "points": grid.gx.size,
        "grid": {"nx": p["nx"], "ny": p["ny"], "y_min_m": R_MIN, "y_max_m": grid.p0.gap_m - R_MIN},
        "v_dev_V": V_DEV,
        "max_field_V_per_m": grid.emax,
        "terms_for_tol": terms_for_tol,
        "mean_field_V_per_m": grid.emean,
        "reference_seconds": grid.ref_s,
        "launches_per_repeat": p["launches"],
        "threads": int(ti.lang.impl.current_cfg().cpu_max_num_threads),
        "rows": rows,
    }


def table(res: dict[str, Any], tol: float) -> str:
    header = [
        "precision", "method", "n_terms",
        f"time per launch ({res['points']:,} points), median (min-max)", "ns / point",
        "max |dE| (V/m)", "mean |dE| (V/m)", "max |dE| / max |E|", "mean |dE| / mean |E|",
        "truncation alone: max / max |E|", f"max <= {pct(tol)}",
    ]  # fmt: skip
    body = [
        [
            r["precision"],
            r["method"],
            str(r["n_terms"]),
            fmt_time(r["timing"]),
            f"{r['values']['ns_per_point']:.1f}",
            g(r["values"]["max_abs_V_per_m"], 3),
            g(r["values"]["mean_abs_V_per_m"], 3),
            e(r["errors"]["max_rel"]),
            e(r["errors"]["mean_rel"]),
            e(r["values"]["truncation_alone_max_rel"]),
            meets(r),
        ]  # fmt: skip
        for r in res["rows"]
    ]
    return md_table(header, body)


def _accuracy_text(res: dict[str, Any], tol: float) -> str:
    """Which setting meets the tolerance, or how far the best is and why."""
    rows = res["rows"]
    fast = fastest(rows)
    if fast is not None:
        return (
            f" The fastest setting with max error <= {pct(tol)} is {fast['method']}, "
            f"{fast['precision']}, {fast['n_terms']} terms ({fast['values']['ns_per_point']:.1f}"
            " ns per point)."
        )
    b = min(rows, key=lambda r: r["errors"]["max_rel"])
    at_n = [r["errors"]["max_rel"] for r in rows if r["n_terms"] == b["n_terms"]]
    every = max(at_n) <= 1.01 * min(at_n)
    s = (
        f" No setting reaches {pct(tol)} in the max error: the best is "
        f"{e(b['errors']['max_rel'])} at {b['n_terms']} terms ("
        + ("every method and precision" if every else f"{b['method']}, {b['precision']}")
        + f"), of which truncation alone is {e(b['values']['truncation_alone_max_rel'])}:"
        " near the OPC the series converges like exp(-n pi y / L)."
    )
    if res.get("terms_for_tol"):
        s += (
            f" The float64 sum needs about {res['terms_for_tol']} terms for a max error of "
            f"{pct(tol)} at y = {res['grid']['y_min_m'] * 1e6:g} um."
        )
    return s


def text(res: dict[str, Any], tol: float) -> str:
    """The "What this means" paragraph, generated from the numbers."""
    rows = res["rows"]
    s = (
        f"Errors are measured on {res['points']:,} grid points with y in "
        f"[{res['grid']['y_min_m'] * 1e6:g}, {res['grid']['y_max_m'] * 1e6:g}] um (max |E| "
        f"{res['max_field_V_per_m']:.3g} V/m, near the image edges on the OPC)."
    )
    s += _accuracy_text(res, tol)
    mean_ok = sorted(
        (r for r in rows if r["errors"]["mean_rel"] <= tol), key=lambda r: r["n_terms"]
    )
    if mean_ok:
        s += (
            f" The mean error is within {pct(tol)} from {mean_ok[0]['n_terms']} terms "
            f"({mean_ok[0]['method']}, {mean_ok[0]['precision']})."
        )
    d = {(r["precision"], r["method"], r["n_terms"]): r["timing"]["median_s"] for r in rows}
    ratios = [
        d[(p, "direct", n)] / d[(p, "recurrence", n)]
        for (p, m, n) in d
        if m == "direct" and (p, "recurrence", n) in d
    ]
    if ratios:
        s += (
            f" Recurrence evaluation is {min(ratios):.1f}x to {max(ratios):.1f}x faster than "
            "direct evaluation for the same terms."
        )
    pr = [r for r in rows if r["precision"] == "float32"]
    if pr:
        big = max(pr, key=lambda r: r["n_terms"])
        s += (
            f" In float32 the max error at {big['n_terms']} terms is "
            f"{e(big['errors']['max_rel'])}, against "
            f"{e(big['values']['truncation_alone_max_rel'])} from truncation alone."
        )
    return s + (
        f" Timings use {res['threads']} CPU thread(s), {res['launches_per_repeat']} launches "
        "per repeat."
    )


def intro(p: dict[str, Any], res: dict[str, Any]) -> str:
    return (
        f"The Taichi field func the engine uses (Eq. 38, `field_series`, every parameter a "
        f"runtime value) on a {p['nx']} x {p['ny']} grid over one period, V_dev = "
        f"{res['v_dev_V']:g} V, against the float64 numpy sum with, per height, every term "
        "until exp(-alpha_n y) < 1e-17 (`converged_field`). The truncation column is the "
        "float64 numpy sum with the same number of terms: the part of the error no precision "
        "or method can remove."
    )


def run(p: dict[str, Any], repeats: int, tol: float, out: Path) -> CaseResult:
    """Run case 5, plot it into out and return its report entry and section."""
    log("case 5: development field")
    res = run_case(p, repeats, tol)
    plot_case(
        out / PLOT,
        "Field of Eq. 38 against the converged sum (labels: n_terms)",
        res["rows"],
        [
            ("max_rel", "max |E - E_ref| / max |E_ref|"),
            ("mean_rel", "mean |E - E_ref| / mean |E_ref|"),
        ],
        tol,
        xlabel="wall time per launch, s (median, bars min-max)",
    )
    md = section(
        "5. Development field alone",
        intro(p, res),
        table(res, tol),
        PLOT,
        "field",
        text(res, tol),
    )
    return CaseResult(res, md, PLOT)
