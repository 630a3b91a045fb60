"""Toner's own field between two grounded electrodes, 2D (numpy float64 reference).

Model: docs/physics/space_charge.md.  The development gap is the strip ``0 < y < h`` between the
OPC surface (``y = 0``) and the development roll (``y = h``), periodic in ``x`` with period
``P`` (the simulation box; the paper's field has period ``2 L``).  The DEM is 2D: each disc of
charge ``q`` [C] stands for a row of toner along ``z`` with spacing ``D`` (the scene's depth
[m]), i.e. a line charge ``lambda = q / D`` [C/m].  For the toner's own (space-charge) field
both electrodes are grounded conductors; the applied field of Eqs. 32-38
(``taichi_dem.electrostatics``) is added by superposition.

Green's function of the grounded strip (potential [V] per unit line charge [C/m]), with
``z = x + i y`` and ``a = pi / (2 h)``::

    G(z, z0) = -1 / (2 pi eps0) ln| sinh(a (z - z0)) / sinh(a (z - conj(z0))) |          (G1)

It is ``-ln|z - z0| / (2 pi eps0)`` + harmonic near ``z0``, and vanishes on ``y = 0`` (the two
sinh arguments are complex conjugates) and on ``y = h`` (``sinh(w + i pi / 2) = i cosh(w)``).
The field ``E = -grad(lambda G)`` follows from ``E_x - i E_y = -d/dz (lambda G_complex)``::

    E_x - i E_y = K [coth(a (z - z0)) - coth(a (z - conj z0))],   K = lambda / (4 eps0 h)  (G2)

(``K = lambda a / (2 pi eps0)``).  With ``u = a (x - x0)``, ``v_d = a (y - y0)``,
``v_m = a (y + y0)``, ``t = tanh u`` and ``s2 = sech^2 u`` this is, free of cancellation for
near and far pairs alike (``|sinh(u + i v)|^2 = cosh^2 u (t^2 + s2 sin^2 v)``)::

    E_x = K t s2 sin(2 a y) sin(2 a y0) / (D_d D_m)
    E_y = K s2 sin(2 a y0) (s2 sin v_d sin v_m - t^2 cos(2 a y)) / (D_d D_m)             (G3)
    D_d = t^2 + s2 sin^2 v_d,   D_m = t^2 + s2 sin^2 v_m
    lambda G = -lambda / (4 pi eps0) log1p(-s2 sin(2 a y) sin(2 a y0) / D_m)

Self-image field of a line charge at height ``y0`` (the ``coth(a (z - conj z0))`` term at
``z = z0``; ``coth(2 i a y0) = -i cot(2 a y0)``)::

    E_y,self = -lambda / (4 eps0 h) cot(pi y0 / h),   F_y = -lambda^2 / (4 eps0 h) cot(pi y0 / h)

per unit depth, attractive to the nearer plate (``-lambda / (4 pi eps0 y0)`` near ``y = 0``,
the one-plate image force).  The force on a disc is ``q E`` (= ``lambda E D``).

Periodic copies.  A copy at horizontal distance ``d`` contributes at most
``|E| <= 4 K r / (1 - r)`` and ``|lambda G| <= |lambda| / (pi eps0) r / (1 - r)``,
``r = exp(-pi d / h)`` (from ``|coth w - 1| <= 2 r / (1 - r)`` for ``Re w = pi d / (2 h)``).
The minimum image ``|dx| <= P / 2`` plus ``m = -M..M`` further copies leaves a tail below
``8 K r_M / ((1 - r_M) (1 - exp(-pi P / h)))``, ``r_M = exp(-pi (M + 1/2) P / h)``
(``copy_truncation_bound``); ``copies_needed`` picks the smallest ``M`` under a tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "EPS0",
    "StripGeometry",
    "copies_needed",
    "copy_truncation_bound",
    "field",
    "field_at_particles",
    "layer_thickness_limit_m",
    "line_charge_C_per_m",
    "mass_per_area_limit_kg_per_m2",
    "potential",
    "self_field",
    "self_image_field_y",
    "sheet_charge_limit_C_per_m2",
    "sheet_field_y",
    "toner_charge_C",
    "toner_per_length_limit_per_m",
]

#: Vacuum permittivity [F/m] (CODATA 2018).
EPS0 = 8.8541878128e-12

FloatArray = npt.NDArray[np.float64]

#: Number of (target, source) pairs evaluated at once by the vectorised sums.
_CHUNK_PAIRS = 1 << 20


@dataclass(frozen=True)
class StripGeometry:
    """The grounded strip ``0 < y < h``, optionally periodic in ``x``.

    Attributes:
        gap_m: ``h`` [m], OPC (``y = 0``) to development roll (``y = h``).
        period_m: ``P`` [m], x-period of the box, or None for an infinite strip.
        tol: relative truncation tolerance of the periodic copies (``copies_needed``).
        layer: the OPC's dielectric layer over the grounded substrate
            (:class:`taichi_dem.layered_strip.Layer`; None: the bare conductor at ``y = 0``).
        row_spacing_m: ``T`` [m]: each disc is a row of point charges along z at this spacing
            (:mod:`taichi_dem.point_rows`; the line charge ``lambda = q / T`` is its far
            field); None: each disc is the line charge ``lambda`` itself.
    """

    gap_m: float
    period_m: float | None = None
    tol: float = 1e-15
    layer: Any = None
    row_spacing_m: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gap_m) and self.gap_m > 0.0):
            raise ValueError(f"StripGeometry.gap_m must be a positive length, got {self.gap_m!r}")
        if self.period_m is not None and not (math.isfinite(self.period_m) and self.period_m > 0.0):
            raise ValueError(
                f"StripGeometry.period_m must be a positive length or None, got {self.period_m!r}"
            )
        if not 0.0 < self.tol < 1.0:
            raise ValueError(f"StripGeometry.tol must satisfy 0 < tol < 1, got {self.tol!r}")
        if self.row_spacing_m is not None and not (
            math.isfinite(self.row_spacing_m) and self.row_spacing_m > 0.0
        ):
            raise ValueError(
                f"StripGeometry.row_spacing_m must be a positive length or None, got "
                f"{self.row_spacing_m!r}"
            )

    @property
    def plain(self) -> bool:
        """True for line charges over the bare conductor (the closed forms alone)."""
        return (self.layer is None or self.layer.conductor) and self.row_spacing_m is None

    @property
    def n_copies(self) -> int:
        """``M``: further copies on each side of the minimum image (0 if not periodic)."""
        if self.period_m is None:
            return 0
        return copies_needed(self.gap_m, self.period_m, self.tol)


# --------------------------------------------------------------------------------------------
# charges
# --------------------------------------------------------------------------------------------
def toner_charge_C(radius_m: npt.ArrayLike, density_kg_m3: float, q_over_m_C_kg: float) -> Any:
    """Charge ``q = (Q/M) 4/3 pi R^3 rho`` [C] of a spherical toner (constant Q/M, the paper's)."""
    r = np.asarray(radius_m, dtype=np.float64)
    return q_over_m_C_kg * (4.0 / 3.0) * math.pi * r**3 * density_kg_m3


def line_charge_C_per_m(q_C: npt.ArrayLike, depth_m: float) -> Any:
    """Line charge ``lambda = q / D`` [C/m] of a disc standing for a row with z-spacing ``D``."""
    if not (math.isfinite(depth_m) and depth_m > 0.0):
        raise ValueError(f"depth_m must be a positive length, got {depth_m!r}")
    return np.asarray(q_C, dtype=np.float64) / depth_m


# --------------------------------------------------------------------------------------------
# periodic copies
# --------------------------------------------------------------------------------------------
def copy_truncation_bound(gap_m: float, period_m: float, n_copies: int) -> float:
    """Bound on ``|E|`` of the copies ``|m| > M`` of one line charge, in units of ``K``.

    ``8 r_M / ((1 - r_M) (1 - exp(-pi P / h)))`` with ``r_M = exp(-pi (M + 1/2) P / h)``,
    ``K = |lambda| / (4 eps0 h)`` (the minimum image lies within ``P / 2``).
    """
    r_m = math.exp(-math.pi * (n_copies + 0.5) * period_m / gap_m)
    return 8.0 * r_m / ((1.0 - r_m) * (1.0 - math.exp(-math.pi * period_m / gap_m)))


def copies_needed(gap_m: float, period_m: float, tol: float) -> int:
    """Smallest ``M >= 0`` with ``copy_truncation_bound(h, P, M) <= tol``."""
    m = 0
    while copy_truncation_bound(gap_m, period_m, m) > tol:
        m += 1
    return m


# --------------------------------------------------------------------------------------------
# pair kernels (G3)
# --------------------------------------------------------------------------------------------
def _hyperbolic(u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(tanh u, sech^2 u)`` without overflow or loss of the tiny far-field ``sech^2``."""
    au = np.abs(u)
    em = np.exp(-2.0 * au)
    t = np.sign(u) * (-np.expm1(-2.0 * au)) / (1.0 + em)
    s2 = 4.0 * em / (1.0 + em) ** 2
    return t, s2


def _pair_field(
    dx: FloatArray, yt: FloatArray, ys: FloatArray, a: float
) -> tuple[FloatArray, FloatArray]:
    """``(E_x, E_y) / K`` of (G3) for broadcast ``dx = x - x0``, ``yt = y``, ``ys = y0``."""
    t, s2 = _hyperbolic(a * dx)
    sd = np.sin(a * (yt - ys))
    sm = np.sin(a * (yt + ys))
    st = np.sin(2.0 * a * yt)
    ss = np.sin(2.0 * a * ys)
    ct = np.cos(2.0 * a * yt)
    t2 = t * t
    inv = 1.0 / ((t2 + s2 * sd * sd) * (t2 + s2 * sm * sm))
    ex = t * s2 * st * ss * inv
    ey = s2 * ss * (s2 * sd * sm - t2 * ct) * inv
    return ex, ey


def _pair_potential(dx: FloatArray, yt: FloatArray, ys: FloatArray, a: float) -> FloatArray:
    """``ln|sinh(a (z - z0)) / sinh(a (z - conj z0))|^2`` (so that ``lambda G = -lambda /
    (4 pi eps0)`` times it), in the ``log1p`` form of (G3)."""
    t, s2 = _hyperbolic(a * dx)
    sm = np.sin(a * (yt + ys))
    dm = t * t + s2 * sm * sm
    return np.log1p(-s2 * np.sin(2.0 * a * yt) * np.sin(2.0 * a * ys) / dm)


def _as_points(xy: npt.ArrayLike, name: str, geom: StripGeometry) -> FloatArray:
    pts = np.asarray(xy, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2) [m], got {pts.shape}")
    y = pts[:, 1]
    if np.any(~np.isfinite(pts)) or np.any(y <= 0.0) or np.any(y >= geom.gap_m):
        raise ValueError(f"{name}: every y must satisfy 0 < y < h = {geom.gap_m!r} m")
    return pts


def _shifts(geom: StripGeometry) -> FloatArray:
    if geom.period_m is None:
        return np.zeros(1)
    m = geom.n_copies
    return geom.period_m * np.arange(-m, m + 1, dtype=np.float64)


def _min_image(dx: FloatArray, geom: StripGeometry) -> FloatArray:
    if geom.period_m is None:
        return dx
    return dx - geom.period_m * np.round(dx / geom.period_m)


def _sum_sources(
    targets: FloatArray,
    sources: FloatArray,
    lam: FloatArray,
    geom: StripGeometry,
    kind: str,
    exclude_self: bool,
) -> FloatArray:
    """Sum the pair kernel over sources and copies; ``exclude_self`` drops ``m = 0, j = i``."""
    a = math.pi / (2.0 * geom.gap_m)
    shifts = _shifts(geom)
    n_t, n_s = targets.shape[0], sources.shape[0]
    out = np.zeros((n_t, 2) if kind == "field" else n_t)
    step = max(1, _CHUNK_PAIRS // max(n_s * shifts.size, 1))
    with np.errstate(over="ignore", under="ignore"):
        for i0 in range(0, n_t, step):
            i1 = min(i0 + step, n_t)
            xt = targets[i0:i1, 0, None, None]
            yt = targets[i0:i1, 1, None, None]
            dx0 = _min_image(xt - sources[None, :, 0, None], geom)
            dx = dx0 + shifts
            ys = sources[None, :, 1, None]
            weight = np.broadcast_to(lam[None, :, None], dx.shape).copy()
            if exclude_self:
                ii = np.arange(i0, i1)
                zero = shifts == 0.0
                weight[ii - i0, ii, :] = np.where(zero, 0.0, weight[ii - i0, ii, :])
                dx[ii - i0, ii, :] = np.where(zero, 0.5 * geom.gap_m, dx[ii - i0, ii, :])
            if kind == "field":
                ex, ey = _pair_field(dx, yt, ys, a)
                out[i0:i1, 0] = np.sum(weight * ex, axis=(1, 2))
                out[i0:i1, 1] = np.sum(weight * ey, axis=(1, 2))
            else:
                out[i0:i1] = np.sum(weight * _pair_potential(dx, yt, ys, a), axis=(1, 2))
    if kind == "field":
        return out / (4.0 * EPS0 * geom.gap_m)
    return -out / (4.0 * math.pi * EPS0)


# --------------------------------------------------------------------------------------------
# public evaluators
# --------------------------------------------------------------------------------------------
def potential(
    targets_xy: npt.ArrayLike,
    sources_xy: npt.ArrayLike,
    lam_C_per_m: npt.ArrayLike,
    geom: StripGeometry,
) -> FloatArray:
    """Potential [V] at targets of line charges ``lam`` [C/m] at sources, Eq. (G1).

    Sums all sources and their periodic copies (``geom.n_copies`` per side beyond the minimum
    image).  Targets must not coincide with a source.  Shapes: ``(n_t, 2)``, ``(n_s, 2)`` [m],
    ``(n_s,)``; returns ``(n_t,)``.
    """
    t = _as_points(targets_xy, "targets_xy", geom)
    s = _as_points(sources_xy, "sources_xy", geom)
    lam = np.broadcast_to(np.asarray(lam_C_per_m, dtype=np.float64), (s.shape[0],))
    return _sum_sources(t, s, lam, geom, "potential", exclude_self=False)


def field(
    targets_xy: npt.ArrayLike,
    sources_xy: npt.ArrayLike,
    lam_C_per_m: npt.ArrayLike,
    geom: StripGeometry,
) -> FloatArray:
    """Field ``(E_x, E_y)`` [V/m] at targets of line charges at sources, Eqs. (G2)-(G3).

    Same conventions as ``potential``; returns ``(n_t, 2)``.
    """
    t = _as_points(targets_xy, "targets_xy", geom)
    s = _as_points(sources_xy, "sources_xy", geom)
    lam = np.broadcast_to(np.asarray(lam_C_per_m, dtype=np.float64), (s.shape[0],))
    if not geom.plain:
        return _general_sum(t, s, lam, geom, None)
    return _sum_sources(t, s, lam, geom, "field", exclude_self=False)


def self_image_field_y(y_m: npt.ArrayLike, lam_C_per_m: npt.ArrayLike, gap_m: float) -> Any:
    """``E_y = -lambda / (4 eps0 h) cot(pi y / h)`` [V/m]: a line charge's own image field."""
    y = np.asarray(y_m, dtype=np.float64)
    return (
        -np.asarray(lam_C_per_m, dtype=np.float64)
        / (4.0 * EPS0 * gap_m)
        / np.tan(math.pi * y / gap_m)
    )


def self_field(xy: npt.ArrayLike, lam_C_per_m: npt.ArrayLike, geom: StripGeometry) -> FloatArray:
    """Field [V/m] of each line charge on itself: its images plus its own periodic copies.

    ``E_y = -lambda / (4 eps0 h) cot(pi y / h)`` plus the copies at ``x + m P`` (``m != 0``;
    their ``E_x`` cancel in pairs).  Returns ``(n, 2)``.
    """
    pts = _as_points(xy, "xy", geom)
    lam = np.broadcast_to(np.asarray(lam_C_per_m, dtype=np.float64), (pts.shape[0],))
    out = np.zeros((pts.shape[0], 2))
    out[:, 1] = self_image_field_y(pts[:, 1], lam, geom.gap_m)
    shifts = _shifts(geom)
    shifts = shifts[shifts != 0.0]
    if shifts.size:
        a = math.pi / (2.0 * geom.gap_m)
        y = pts[:, 1, None]
        with np.errstate(under="ignore"):
            ex, ey = _pair_field(np.broadcast_to(shifts, (pts.shape[0], shifts.size)), y, y, a)
        k = lam / (4.0 * EPS0 * geom.gap_m)
        out[:, 0] += k * ex.sum(axis=1)
        out[:, 1] += k * ey.sum(axis=1)
    return out


def field_at_particles(
    xy: npt.ArrayLike,
    lam_C_per_m: npt.ArrayLike,
    geom: StripGeometry,
    targets: npt.ArrayLike | None = None,
) -> FloatArray:
    """Space-charge field [V/m] at each particle: all others and all copies, plus the images.

    Equals ``field`` from the other particles plus ``self_field`` (images and own copies).

    O(n_targets n) float64 reference, chunked.  ``targets``: optional indices of the particles
    to evaluate (default all).  Returns ``(n_targets, 2)``; the force on disc ``i`` is
    ``q_i E_i``.
    """
    pts = _as_points(xy, "xy", geom)
    lam = np.broadcast_to(np.asarray(lam_C_per_m, dtype=np.float64), (pts.shape[0],)).copy()
    idx = np.arange(pts.shape[0]) if targets is None else np.asarray(targets, dtype=np.int64)
    if not geom.plain:
        return _general_sum(pts[idx], pts, lam, geom, idx)
    out = np.empty((idx.size, 2))
    # exclude_self needs target i to be source i: evaluate in target-sorted blocks
    for k0 in range(0, idx.size, 256):
        sel = idx[k0 : k0 + 256]
        order = np.concatenate([sel, np.setdiff1d(np.arange(pts.shape[0]), sel)])
        out[k0 : k0 + sel.size] = _sum_sources(
            pts[sel], pts[order], lam[order], geom, "field", exclude_self=True
        )
    # the own periodic copies (m != 0) are already in the sum; add the images (cot term)
    out[:, 1] += self_image_field_y(pts[idx, 1], lam[idx], geom.gap_m)
    return out


# --------------------------------------------------------------------------------------------
# space-charge limit (toner-physics.md), per unit depth in 2D
# --------------------------------------------------------------------------------------------
def sheet_field_y(y_m: npt.ArrayLike, sigma_C_m2: float, y_c_m: float, gap_m: float) -> Any:
    """``E_y`` [V/m] of a uniform sheet ``sigma`` [C/m^2] at height ``y_c`` between grounded
    plates: ``-sigma (h - y_c) / (eps0 h)`` below it, ``+sigma y_c / (eps0 h)`` above it (the
    potential is piecewise linear, zero on both plates).  In 2D, ``sigma = n lambda = n q / D``
    for ``n`` discs per metre of x."""
    y = np.asarray(y_m, dtype=np.float64)
    below = -sigma_C_m2 * (gap_m - y_c_m) / (EPS0 * gap_m)
    above = sigma_C_m2 * y_c_m / (EPS0 * gap_m)
    return np.where(y < y_c_m, below, above)


def sheet_charge_limit_C_per_m2(dv_V: float, y_c_m: float) -> float:
    """Sheet charge ``sigma = eps0 dV / y_c`` [C/m^2] that cancels the bias ``dV / h`` above a
    layer whose charge centroid is at ``y_c`` (``sigma y_c = eps0 dV``)."""
    if not y_c_m > 0.0:
        raise ValueError(f"y_c_m must be positive, got {y_c_m!r}")
    return EPS0 * dv_V / y_c_m


def mass_per_area_limit_kg_per_m2(dv_V: float, rho_layer_kg_m3: float, q_over_m: float) -> float:
    """Space-charge-limited developed mass ``M/A = sqrt(2 eps0 dV rho_layer / (Q/M))`` [kg/m^2]
    for a uniform layer on the OPC (``y_c = t / 2``, layer potential
    ``(Q/M) (M/A)^2 / (2 eps0 rho_layer) = dV``)."""
    if dv_V <= 0.0 or rho_layer_kg_m3 <= 0.0 or q_over_m <= 0.0:
        raise ValueError(
            "dv_V, rho_layer_kg_m3 and q_over_m must be positive, got "
            f"{dv_V!r}, {rho_layer_kg_m3!r}, {q_over_m!r}"
        )
    return math.sqrt(2.0 * EPS0 * dv_V * rho_layer_kg_m3 / q_over_m)


def layer_thickness_limit_m(dv_V: float, rho_layer_kg_m3: float, q_over_m: float) -> float:
    """Thickness ``t = (M/A) / rho_layer`` [m] of the space-charge-limited layer."""
    return mass_per_area_limit_kg_per_m2(dv_V, rho_layer_kg_m3, q_over_m) / rho_layer_kg_m3


def toner_per_length_limit_per_m(sigma_C_m2: float, q_C: float, depth_m: float) -> float:
    """2D form: discs per metre of x, ``n = sigma D / q`` [1/m], that carry ``sigma``."""
    if not (math.isfinite(depth_m) and depth_m > 0.0):
        raise ValueError(f"depth_m must be a positive length, got {depth_m!r}")
    return sigma_C_m2 * depth_m / q_C


# --------------------------------------------------------------------------------------------
# the general model: a dielectric OPC layer and/or rows of point charges (float64 reference)
# --------------------------------------------------------------------------------------------
#: pairs closer than this in x get the layer's correction by quadrature, farther ones the
#: eigenmode series (L4) (both exact; they agree to 1e-14, tests/test_layered_strip.py)
_QUAD_X_M = 60e-6
#: the reference's reach of the rows' screened term, in row spacings (phi(6) ~ 1e-16)
_ROW_REACH_U = 6.0


def _line_field_general(
    targets: FloatArray, sources: FloatArray, lam: FloatArray, geom: StripGeometry,
    self_idx: np.ndarray | None,
) -> FloatArray:  # fmt: skip
    """Line-charge field of the strip with the layer: conductor closed form (G3) plus the
    layer's correction (quadrature) for the minimum image within ``_QUAD_X_M``, the
    eigenmode series (L4) for the rest and for every other periodic copy."""
    from . import layered_strip as ls

    layer = geom.layer if geom.layer is not None else ls.BARE
    h = geom.gap_m
    if layer.conductor:
        g0 = StripGeometry(h, geom.period_m, geom.tol)
        if self_idx is None:
            return _sum_sources(targets, sources, lam, g0, "field", exclude_self=False)
        return field_at_particles(sources, lam, g0, targets=self_idx)
    period = geom.period_m
    quad_x = _QUAD_X_M if period is None else min(_QUAD_X_M, 0.5 * period)
    n_modes = ls.modes_for_tolerance(h, layer, quad_x, 1e-15)
    k, norm = ls.eigenmodes(h, layer, n_modes)
    single = StripGeometry(h, None)
    out = np.zeros((targets.shape[0], 2))
    for i in range(targets.shape[0]):
        xt, yt = targets[i]
        dx = xt - sources[:, 0]
        if period is not None:
            dx = dx - period * np.round(dx / period)
        mine = np.zeros(sources.shape[0], dtype=bool)
        if self_idx is not None:
            mine[self_idx[i]] = True
        near = (np.abs(dx) < quad_x) & ~mine
        far = ~near & ~mine
        if near.any():
            pts = np.column_stack([xt - dx[near], sources[near, 1]])  # the minimum images
            e = _sum_sources(targets[i : i + 1], pts, lam[near], single, "field", False)[0]
            qx, qy = ls.delta_field(dx[near], yt, pts[:, 1], h, layer)
            out[i] += e + np.array([lam[near] @ qx, lam[near] @ qy])
        if far.any():
            ex, ey = ls.modal_field(dx[far], yt, sources[far, 1], h, layer, n_modes)
            out[i] += np.array([lam[far] @ ex, lam[far] @ ey])
        if mine.any():  # the own images: cot formula plus the layer's correction at dx = 0
            j = int(self_idx[i])  # type: ignore[index]
            out[i, 1] += float(self_image_field_y(yt, lam[j], h))
            qx, qy = ls.delta_field(0.0, yt, yt, h, layer)
            out[i, 1] += lam[j] * float(qy)
        if period is not None:  # every copy m != 0 by (L4), summed in closed form
            # sum over m >= 1 of e^{-k (m P + dx)} (copies left of the target, E_x > 0) and
            # e^{-k (m P - dx)} (right of it), |dx| <= P / 2
            one_r = -np.expm1(-k * period)
            e_left = np.exp(-np.outer(period + dx, k)) / one_r
            e_right = np.exp(-np.outer(period - dx, k)) / one_r
            sx = e_left - e_right
            sy = e_left + e_right
            p0 = np.sin(np.outer(h - sources[:, 1], k)) * lam[:, None] / (2.0 * EPS0 * norm)
            out[i, 0] += float(np.sum(np.sin(k * (h - yt)) * p0 * sx))
            out[i, 1] += float(np.sum(np.cos(k * (h - yt)) * p0 * sy))
    return out


def _row_term(
    targets: FloatArray, sources: FloatArray, q: FloatArray, geom: StripGeometry,
    self_idx: np.ndarray | None,
) -> FloatArray:  # fmt: skip
    """The rows' screened term (R3) of :mod:`taichi_dem.point_rows`: ``q phi(rho / T)
    rho_vec / (4 pi eps0 rho^3)`` for every image row (:func:`layered_strip.image_system`)
    within ``6 T`` of the target (the direct row of the target's own disc excluded)."""
    from . import layered_strip as ls
    from . import point_rows as pr

    t_row = float(geom.row_spacing_m)  # type: ignore[arg-type]
    layer = geom.layer if geom.layer is not None else ls.BARE
    reach = _ROW_REACH_U * t_row
    sig, off, wgt = ls.image_system(geom.gap_m, layer, reach)
    period = geom.period_m
    out = np.zeros((targets.shape[0], 2))
    shifts = [0.0]
    if period is not None:
        mmax = int(math.ceil(reach / period)) + 1
        shifts = [m * period for m in range(-mmax, mmax + 1)]
    for i in range(targets.shape[0]):
        xt, yt = targets[i]
        dx0 = xt - sources[:, 0]
        if period is not None:
            dx0 = dx0 - period * np.round(dx0 / period)
        for sh in shifts:
            dx = dx0 + sh
            for s_, o_, w_ in zip(sig, off, wgt):
                dy = yt - (s_ * sources[:, 1] + o_)
                r2 = dx * dx + dy * dy
                sel = r2 < reach * reach
                if self_idx is not None and s_ == 1.0 and o_ == 0.0 and sh == 0.0:
                    sel[self_idx[i]] = False
                if not sel.any():
                    continue
                r = np.sqrt(r2[sel])
                f = w_ * q[sel] * pr.phi(r / t_row) / (4.0 * math.pi * EPS0 * r**3)
                out[i, 0] += float(f @ dx[sel])
                out[i, 1] += float(f @ dy[sel])
    return out


def _general_sum(
    targets: FloatArray, sources: FloatArray, lam: FloatArray, geom: StripGeometry,
    self_idx: np.ndarray | None,
) -> FloatArray:  # fmt: skip
    """Field [V/m] at targets: the line-charge field of the strip with the layer, plus (for
    rows) the screened term; ``self_idx``: target i is source ``self_idx[i]`` (its own
    images and copies counted, itself not)."""
    out = _line_field_general(targets, sources, lam, geom, self_idx)
    if geom.row_spacing_m is not None:
        out += _row_term(targets, sources, lam * geom.row_spacing_m, geom, self_idx)
    return out
