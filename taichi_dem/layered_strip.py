"""A dielectric photoconductor: the strip's Green's function with an OPC layer (2D, float64).

Geometry (SI units): a grounded substrate at ``y = -d``, the photoconductor layer
``-d < y < 0`` of relative permittivity ``kappa``, the air gap ``0 < y < h`` and the grounded
development roll at ``y = h``; periodic (or infinite) in ``x``. ``d = 0`` is the paper's bare
conductor at ``y = 0``. The latent image's charge and the roll voltage make the applied field
(:mod:`taichi_dem.latent_image`); this module is the toner's own field, i.e. the potential of
a line charge ``lambda`` [C/m] at ``(x0, y0)`` in the gap with every conductor grounded.

**Per Fourier mode in x** (``exp(i alpha x)``; every mode a closed form). The layer below the
gap acts through the ratio ``phi'(0+) / phi(0+) = kappa alpha coth(alpha d)`` (continuity of
``phi`` and of ``eps dphi/dy`` at ``y = 0``, ``phi = 0`` on the substrate), i.e. as the
reflection coefficient of a wave ``exp(-alpha |y - y0|)`` at the OPC::

    R(alpha) = -(beta + t) / (1 + beta t),  beta = (kappa - 1) / (kappa + 1),  t = exp(-2 alpha d)
             = -beta - (1 - beta^2) sum_{j>=1} (-beta)^(j-1) t^j                               (L1)

(``R = -1``: the conductor; ``R = -beta``: a dielectric half space). With the roll the mode of
the Green's function is, ``y<`` / ``y>`` the lower / upper of ``y, y0``::

    g(alpha) = (exp(alpha y<) + R exp(-alpha y<)) sinh(alpha (h - y>))
               / (eps0 alpha (exp(alpha h) + R exp(-alpha h)))                                 (L2)

and its difference from the bare conductor's ``sinh(alpha y<) sinh(alpha (h - y>)) / (eps0
alpha sinh(alpha h))`` factorises::

    dg(alpha) = Kt exp(-alpha Y+) (1 - exp(-2 alpha (h - y))) (1 - exp(-2 alpha (h - y0))),  (L3)
    Kt = (1 - beta) (1 - t) / (2 eps0 alpha (1 - q) [(1 - q t) + beta (t - q)]),
    q = exp(-2 alpha h)

with ``Y+ = y + y0``. At ``alpha = 0`` (L2) is the one-dimensional ``(y< + d/kappa) (h - y>) /
(eps0 (h + d/kappa))``: for uniform sheets the image plane lies ``d / kappa`` below the
surface, and a toner layer of charge ``sigma`` per area and centroid ``y_c`` cancels the bias
``dV`` above it when ``sigma (y_c + d / kappa) = eps0 dV``.

**How the images are computed.** In x-space the field of the line charge is

* the bare conductor's closed form (:mod:`taichi_dem.strip_field`, (G2)-(G3)), plus
* (L1)'s leading images of the OPC side as free-space lines at ``(x0, -y0 - 2 j d)``, weights
  ``w_0 = 1 - beta`` (turning the conductor's image -1 into the dielectric's -beta) and
  ``w_j = -(1 - beta^2) (-beta)^(j-1)`` (the substrate's images seen through the layer),
  ``j = 0 .. J``, plus
* the rest, ``dg`` less those images' spectra ``w_j exp(-alpha (Y+ + 2 j d)) / (2 eps0
  alpha)``: smooth, its nearest singularity ``2 (J + 1) d`` below the OPC or ``h`` away, so
  its Fourier integral converges fast. It is the sum of a function of ``(dx, Y+)`` and one of
  ``(dx, Y-)`` (``Y- = y - y0``), tabulated for the engine (:func:`near_tables`) and
  integrated by Gauss-Legendre quadrature here (:func:`delta_field`).

That is exact at any distance; far away (``|dx|`` beyond the engine's cut-off, and the
periodic copies) the engine uses instead the layer's eigenmodes in ``y`` (:func:`eigenmodes`):
``psi_m(y) = sin(k_m (h - y))`` in the gap, ``k_m`` the roots of
``kappa cos(k d) sin(k h) + sin(k d) cos(k h) = 0`` (``k_m = m pi / h`` for ``d = 0``), norm
``N_m = int eps_r psi_m^2 dy``, and::

    lambda G = sum_m lambda psi_m(y) psi_m(y0) exp(-k_m |dx|) / (2 eps0 k_m N_m)             (L4)
    E_x = sum_m lambda psi_m(y) psi_m(y0) sign(dx) exp(-k_m |dx|) / (2 eps0 N_m)
    E_y = sum_m lambda chi_m(y) psi_m(y0) exp(-k_m |dx|) / (2 eps0 N_m),  chi_m = cos(k_m (h - y))

(the (F1) series of the bare strip for ``d = 0``). Both representations are checked against
each other and against a finite-difference Poisson solve with the layer (tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from .strip_field import EPS0

__all__ = [
    "Layer",
    "NearTables",
    "delta_field",
    "eigenmodes",
    "free_image_weights",
    "modal_field",
    "modes_for_tolerance",
    "near_tables",
    "opc_image_weights",
    "reflection",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Layer:
    """The OPC's dielectric layer over the grounded substrate.

    Attributes:
        thickness_m: ``d`` [m]; 0 is the bare conductor at ``y = 0`` (the paper's OPC).
        permittivity: ``kappa``, its relative permittivity (about 3 for an OPC).
    """

    thickness_m: float = 0.0
    permittivity: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.thickness_m) and self.thickness_m >= 0.0):
            raise ValueError(f"Layer.thickness_m must be >= 0, got {self.thickness_m!r}")
        if not (math.isfinite(self.permittivity) and self.permittivity >= 1.0):
            raise ValueError(f"Layer.permittivity must be >= 1, got {self.permittivity!r}")

    @property
    def conductor(self) -> bool:
        """True for the bare conductor (no layer)."""
        return self.thickness_m == 0.0

    @property
    def beta(self) -> float:
        """``(kappa - 1) / (kappa + 1)``: minus the dielectric half space's image weight
        (1 for the conductor)."""
        if self.conductor:
            return 1.0
        return (self.permittivity - 1.0) / (self.permittivity + 1.0)

    @property
    def image_shift_m(self) -> float:
        """``d / kappa`` [m]: how far below the surface the image plane of uniform sheets lies."""
        return self.thickness_m / self.permittivity if not self.conductor else 0.0


BARE = Layer()


# --------------------------------------------------------------------------------------------
# per-mode closed forms
# --------------------------------------------------------------------------------------------
def reflection(alpha: npt.ArrayLike, layer: Layer) -> Any:
    """``R(alpha)`` of (L1) (``-1`` for the conductor)."""
    a = np.asarray(alpha, dtype=np.float64)
    if layer.conductor:
        return -np.ones_like(a)
    t = np.exp(-2.0 * a * layer.thickness_m)
    b = layer.beta
    return -(b + t) / (1.0 + b * t)


def opc_image_weights(layer: Layer, n: int) -> FloatArray:
    """Weights ``c_j`` of the OPC-side images at ``-y0 - 2 j d``, ``j = 0 .. n-1``, in the
    expansion (L1) of ``R`` (point or line charges alike): ``c_0 = -beta``,
    ``c_j = -(1 - beta^2) (-beta)^(j-1)``; the conductor: ``[-1]``."""
    if layer.conductor:
        return np.array([-1.0])
    b = layer.beta
    j = np.arange(n, dtype=np.float64)
    c = -(1.0 - b * b) * (-b) ** np.maximum(j - 1.0, 0.0)
    c[0] = -b
    return c


def free_image_weights(layer: Layer, n: int) -> FloatArray:
    """``w_j``: the OPC-side images relative to the conductor's (``c_j`` with ``c_0 + 1``)."""
    w = opc_image_weights(layer, n).copy()
    w[0] += 1.0
    return w


def _kt(alpha: FloatArray, h: float, layer: Layer) -> FloatArray:
    """``Kt(alpha)`` of (L3) [m/F], stable for small ``alpha`` (products of expm1)."""
    d, b = layer.thickness_m, layer.beta
    one_t = -np.expm1(-2.0 * alpha * d)
    one_q = -np.expm1(-2.0 * alpha * h)
    one_qt = -np.expm1(-2.0 * alpha * (h + d))
    lo = min(d, h)
    t_q = np.exp(-2.0 * alpha * lo) * (-np.expm1(-2.0 * alpha * abs(h - d)))
    t_q = t_q if d <= h else -t_q
    return (1.0 - b) * one_t / (2.0 * EPS0 * alpha * one_q * (one_qt + b * t_q))


# --------------------------------------------------------------------------------------------
# eigenmodes in y (far field)
# --------------------------------------------------------------------------------------------
def _phase(k: FloatArray, h: float, layer: Layer) -> FloatArray:
    """``k h + delta(k)``, strictly increasing, ``delta = arg(kappa cos kd + i sin kd)``
    (continuous): the roots of ``kappa cos(kd) sin(kh) + sin(kd) cos(kh)`` are where it
    equals ``m pi``."""
    if layer.conductor:
        return k * h
    kd = k * layer.thickness_m
    n = np.floor(kd / math.pi + 0.5)
    delta = n * math.pi + np.arctan(np.tan(kd - n * math.pi) / layer.permittivity)
    return k * h + delta


@lru_cache(maxsize=64)
def _eigenmodes_cached(h: float, d: float, kappa: float, n: int) -> tuple[FloatArray, FloatArray]:
    layer = Layer(d, kappa)
    m = np.arange(1, n + 1, dtype=np.float64)
    if layer.conductor:
        k = m * math.pi / h
        return k, np.full(n, 0.5 * h)
    # bisection on the monotone phase (|delta - k d| <= pi / 2, delta >= 0):
    # k_m in [(m - 1/2) pi / (h + d), min(m pi / h, (m + 1/2) pi / (h + d))]
    lo = (m - 0.5) * math.pi / (h + d)
    hi = np.minimum(m * math.pi / h, (m + 0.5) * math.pi / (h + d))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        below = _phase(mid, h, layer) < m * math.pi
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
        if np.all(hi - lo <= 1e-15 * hi):
            break
    k = 0.5 * (lo + hi)
    # layer amplitude B: continuity sin(kh) = B sin(kd), or flux -cos(kh) = kappa B cos(kd)
    skh, ckh, skd, ckd = np.sin(k * h), np.cos(k * h), np.sin(k * d), np.cos(k * d)
    use_sin = np.abs(skd) > np.abs(ckd)
    bamp = np.where(use_sin, skh / np.where(use_sin, skd, 1.0),
                    -ckh / (kappa * np.where(use_sin, 1.0, ckd)))  # fmt: skip
    gap = 0.5 * h - np.sin(2.0 * k * h) / (4.0 * k)
    lay = 0.5 * d - np.sin(2.0 * k * d) / (4.0 * k)
    return k, gap + kappa * bamp**2 * lay


def eigenmodes(h: float, layer: Layer, n: int) -> tuple[FloatArray, FloatArray]:
    """``(k_m [1/m], N_m [m])`` of the first ``n`` eigenmodes of (L4)."""
    k, norm = _eigenmodes_cached(float(h), float(layer.thickness_m), float(layer.permittivity),
                                 int(n))  # fmt: skip
    return k.copy(), norm.copy()


def modes_for_tolerance(h: float, layer: Layer, far_m: float, tol: float) -> int:
    """Smallest ``M`` such that the modes beyond ``M`` of (L4), for a source at least
    ``far_m`` away, sum to at most ``tol`` in units of ``K = lambda / (4 eps0 h)`` (each mode
    at most ``(2 h / N_m) exp(-k_m far)``; the tail summed to 2000 modes)."""
    k, norm = eigenmodes(h, layer, 2000)
    term = 2.0 * h / norm * np.exp(-k * far_m)
    tail = np.cumsum(term[::-1])[::-1]  # tail[M] = sum over m >= M (0-based)
    ok = np.nonzero(tail <= tol)[0]
    if ok.size == 0:
        raise ValueError(f"far distance {far_m!r} m too short for tolerance {tol!r}")
    return int(ok[0])


def modal_field(
    dx: npt.ArrayLike, y: npt.ArrayLike, y0: npt.ArrayLike, h: float, layer: Layer, n_modes: int
) -> tuple[Any, Any]:
    """``(E_x, E_y)`` [V/m per C/m] of (L4) for broadcast ``dx != 0``, ``y``, ``y0``."""
    k, norm = eigenmodes(h, layer, n_modes)
    dxa, ya, y0a = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (dx, y, y0)))
    shape = dxa.shape
    dxf, yf, y0f = dxa.ravel()[:, None], ya.ravel()[:, None], y0a.ravel()[:, None]
    with np.errstate(under="ignore"):
        e = np.exp(-k * np.abs(dxf)) / (2.0 * EPS0 * norm)
        p0 = np.sin(k * (h - y0f))
        ex = (np.sin(k * (h - yf)) * p0 * e).sum(axis=1) * np.sign(dxf[:, 0])
        ey = (np.cos(k * (h - yf)) * p0 * e).sum(axis=1)
    return ex.reshape(shape), ey.reshape(shape)


# --------------------------------------------------------------------------------------------
# the layer's correction in x-space (near field): free images + quadrature of the rest
# --------------------------------------------------------------------------------------------
def analytic_images(layer: Layer, h: float, smooth_m: float | None = None) -> int:
    """``J + 1``: how many OPC-side images (L1) are summed as free lines so that the rest's
    nearest singularity lies at least ``smooth_m`` (default ``min(40 um, h / 2)``) below the
    OPC: ``2 (J + 1) d >= smooth_m`` (at most 64 images: thinner layers get a shorter
    length, and finer tables). 0 for the conductor."""
    if layer.conductor:
        return 0
    smooth = min(40e-6, 0.5 * h) if smooth_m is None else smooth_m
    return max(1, min(64, math.ceil(smooth / (2.0 * layer.thickness_m))))


def _smooth_length(layer: Layer, h: float, n_img: int) -> float:
    """Distance to the rest's nearest singularity (``2 n_img d`` below the OPC, or ``h``)."""
    return min(2.0 * n_img * layer.thickness_m, h)


def _gauss_nodes(alpha_max: float, panels: int, order: int = 16) -> tuple[FloatArray, FloatArray]:
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, alpha_max, panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    nodes = (mid[:, None] + half[:, None] * x).ravel()
    weights = (half[:, None] * w).ravel()
    return nodes, weights


def _rest_spectra(
    alpha: FloatArray, y: FloatArray, y0: FloatArray, h: float, layer: Layer, n_img: int
) -> tuple[FloatArray, FloatArray]:
    """``alpha dg - sum_j w_j alpha img_j`` and ``-d/dy dg + sum_j d/dy img_j`` (the x and y
    field integrands, without sin/cos), shapes ``(n, n_alpha)``."""
    kt = _kt(alpha, h, layer)
    yp = (y + y0)[:, None]
    gy = -np.expm1(-2.0 * alpha * (h - y)[:, None])
    gy0 = -np.expm1(-2.0 * alpha * (h - y0)[:, None])
    ey = np.exp(-alpha * yp)
    fx = alpha * kt * ey * gy * gy0
    fy = alpha * kt * ey * (2.0 - gy) * gy0  # -d/dy dg = alpha Kt e (1 + exp(..)) (1 - ..)
    w = free_image_weights(layer, n_img)
    for j in range(n_img):
        ej = np.exp(-alpha * (yp + 2.0 * j * layer.thickness_m)) / (2.0 * EPS0)
        fx -= w[j] * ej
        fy -= w[j] * ej
    return fx, fy


def delta_field(
    dx: npt.ArrayLike,
    y: npt.ArrayLike,
    y0: npt.ArrayLike,
    h: float,
    layer: Layer,
    n_img: int | None = None,
) -> tuple[Any, Any]:
    """Field [V/m per C/m] of the layer's correction ``dg`` (L3) at ``(x0 + dx, y)`` of a
    line at ``(x0, y0)``, infinite strip: ``n_img`` free images (:func:`analytic_images`) in
    closed form plus the rest by Gauss-Legendre quadrature of its Fourier integral (16-point
    panels no wider than ``1 / h`` or ``2 / |dx|``, up to ``alpha = 38 / L``, ``L`` the
    rest's smoothness length). Zero for the conductor."""
    dxa, ya, y0a = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (dx, y, y0)))
    shape = dxa.shape
    if layer.conductor:
        return np.zeros(shape), np.zeros(shape)
    n_img = analytic_images(layer, h) if n_img is None else n_img
    dxf, yf, y0f = dxa.ravel(), ya.ravel(), y0a.ravel()
    ex = np.zeros(dxf.size)
    ey = np.zeros(dxf.size)
    w = free_image_weights(layer, n_img)
    for j in range(n_img):
        yy = yf + y0f + 2.0 * j * layer.thickness_m
        r2 = dxf * dxf + yy * yy
        ex += w[j] * dxf / r2 / (2.0 * math.pi * EPS0)
        ey += w[j] * yy / r2 / (2.0 * math.pi * EPS0)
    length = _smooth_length(layer, h, n_img)
    amax = 38.0 / length
    for i0 in range(0, dxf.size, 256):
        sl = slice(i0, i0 + 256)
        span = max(float(np.max(np.abs(dxf[sl]))), length)
        panels = max(8, math.ceil(amax * max(0.5 * span, h)))
        alpha, wq = _gauss_nodes(amax, panels)
        fx, fy = _rest_spectra(alpha, yf[sl], y0f[sl], h, layer, n_img)
        ex[sl] += (fx * np.sin(alpha * dxf[sl, None])) @ wq / math.pi
        ey[sl] += (fy * np.cos(alpha * dxf[sl, None])) @ wq / math.pi
    return ex.reshape(shape), ey.reshape(shape)


@dataclass(frozen=True)
class NearTables:
    """The rest of the layer's correction on grids, per unit line charge [V/m per C/m]:
    ``a[ix, iy, c]`` at ``dx = (ix - 1) step``, ``Y+ = (iy - 1) step`` and
    ``b[ix, iy, c]`` at ``Y- = (iy - 1) step`` (one node beyond each end for 4-point
    interpolation; ``c``: 0 = E_x, 1 = E_y). E_x is odd in dx; ``a``'s E_y even in dx;
    ``b``'s E_x even and E_y odd in ``Y-``. The field of the rest at ``(dx, y)`` from a line
    at ``y0`` is ``a(dx, y + y0) + b(dx, y - y0)``."""

    step_m: float
    n_images: int
    a: FloatArray
    b: FloatArray


def _split_spectra(
    alpha: FloatArray, yv: FloatArray, h: float, layer: Layer, n_img: int, which: str
) -> tuple[FloatArray, FloatArray]:
    """x and y integrands of the ``Y+`` part (``which = 'a'``) or ``Y-`` part (``'b'``) of
    the rest: ``dg = Kt [e^{-a Y+} + e^{-a (4h - Y+)} - e^{-a (2h - Y-)} - e^{-a (2h + Y-)}]``."""
    kt = _kt(alpha, h, layer)[None, :]
    v = yv[:, None]
    if which == "a":
        f = kt * (np.exp(-alpha * v) + np.exp(-alpha * (4.0 * h - v)))
        dfy = -kt * alpha * np.exp(-alpha * v) * (-np.expm1(-alpha * (4.0 * h - 2.0 * v)))
        w = free_image_weights(layer, n_img)
        for j in range(n_img):
            ej = np.exp(-alpha * (v + 2.0 * j * layer.thickness_m)) / (2.0 * EPS0 * alpha)
            f = f - w[j] * ej
            dfy = dfy + w[j] * alpha * ej
    else:
        e2 = np.exp(-2.0 * alpha * h)
        f = -2.0 * kt * e2 * np.cosh(alpha * v)
        dfy = -2.0 * kt * e2 * alpha * np.sinh(alpha * v)
    return alpha * f, -dfy


@lru_cache(maxsize=16)
def _near_tables_cached(h: float, d: float, kappa: float, x_max: float) -> NearTables:
    layer = Layer(d, kappa)
    n_img = analytic_images(layer, h)
    length = _smooth_length(layer, h, n_img)
    step = length / 32.0
    nx = math.ceil(x_max / step) + 3
    xs = (np.arange(nx) - 1.0) * step
    amax = 38.0 / length
    span = max(x_max, length)
    alpha, wq = _gauss_nodes(amax, max(8, math.ceil(amax * max(0.5 * span, h))))
    sinx = np.sin(np.outer(alpha, xs)) * wq[:, None] / math.pi
    cosx = np.cos(np.outer(alpha, xs)) * wq[:, None] / math.pi
    out = {}
    for which, ymax in (("a", 2.0 * h), ("b", h)):
        ny = math.ceil(ymax / step) + 3
        yv = (np.arange(ny) - 1.0) * step
        tab = np.empty((nx, ny, 2))
        for j0 in range(0, ny, 64):
            fx, fy = _split_spectra(alpha, yv[j0 : j0 + 64], h, layer, n_img, which)
            tab[:, j0 : j0 + 64, 0] = (fx @ sinx).T
            tab[:, j0 : j0 + 64, 1] = (fy @ cosx).T
        out[which] = tab
    return NearTables(step, n_img, out["a"], out["b"])


def near_tables(h: float, layer: Layer, x_max: float) -> NearTables:
    """Tables of the rest (see :class:`NearTables`) for ``0 <= dx <= x_max``, grid step
    ``L / 32`` (``L`` the rest's smoothness length, 1.25 um for a 20 um layer): 4-point
    Lagrange interpolation in each direction is then within about 3e-7 of the pair's field."""
    if layer.conductor:
        raise ValueError("near_tables: the conductor has no layer correction")
    return _near_tables_cached(float(h), float(layer.thickness_m), float(layer.permittivity),
                               float(x_max))  # fmt: skip


def lagrange4(f: FloatArray) -> FloatArray:
    """Weights of 4-point Lagrange interpolation at fraction ``f`` in ``[0, 1)`` between the
    second and third of four equally spaced nodes, shape ``(..., 4)``."""
    return np.stack(
        [
            -f * (f - 1.0) * (f - 2.0) / 6.0,
            (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
            -(f + 1.0) * f * (f - 2.0) / 2.0,
            (f + 1.0) * f * (f - 1.0) / 6.0,
        ],
        axis=-1,
    )


def eval_near_tables(
    t: NearTables, dx: npt.ArrayLike, y: npt.ArrayLike, y0: npt.ArrayLike
) -> tuple[Any, Any]:
    """The tables' interpolant (numpy twin of the kernel's): the rest's field [V/m per C/m]."""
    dxa, ya, y0a = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (dx, y, y0)))
    shape = dxa.shape
    ax = np.abs(dxa.ravel())
    sx = np.sign(dxa.ravel())
    ex = np.zeros(ax.size)
    ey = np.zeros(ax.size)
    for tab, v, odd in ((t.a, (ya + y0a).ravel(), False), (t.b, (ya - y0a).ravel(), True)):
        av = np.abs(v)
        gx = ax / t.step_m
        gy = av / t.step_m
        ix = np.floor(gx).astype(np.int64)
        iy = np.floor(gy).astype(np.int64)
        wx = lagrange4(gx - ix)
        wy = lagrange4(gy - iy)
        vx = np.zeros(ax.size)
        vy = np.zeros(ax.size)
        for p in range(4):
            for q in range(4):
                w = wx[:, p] * wy[:, q]
                vx += w * tab[ix + p, iy + q, 0]
                vy += w * tab[ix + p, iy + q, 1]
        ex += sx * vx
        ey += (np.sign(v) if odd else 1.0) * vy
    return ex.reshape(shape), ey.reshape(shape)


# --------------------------------------------------------------------------------------------
# the image system of the strip, for short-ranged kernels (the rows' screened term)
# --------------------------------------------------------------------------------------------
def image_system(
    h: float, layer: Layer, reach_m: float, min_weight: float = 1e-16
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Images of a charge at height ``y0`` in the gap that lie within ``reach_m`` of the gap
    for some ``0 <= y0 <= h``: arrays ``(sigma, offset, weight)`` with the image at
    ``y = sigma y0 + offset`` (the charge itself first: ``(1, 0, 1)``). Built by alternating
    reflections in the roll (``y -> 2h - y``, weight -1) and in the OPC (``y -> -y - 2 j d``,
    weights :func:`opc_image_weights`, (L1)); exact for point and line charges alike, so for
    any kernel that falls off within ``reach_m`` this finite set is the whole image sum."""
    n_opc = 1
    if not layer.conductor:
        b = layer.beta
        n_opc = 1
        while (
            n_opc < 400
            and (1.0 - b * b) * b ** max(n_opc - 1, 0) > min_weight
            and (2.0 * n_opc * layer.thickness_m <= reach_m + h)
        ):
            n_opc += 1
    c = opc_image_weights(layer, n_opc)
    found: dict[tuple[int, float], float] = {}
    # frontier: (sigma, offset, weight, last plate: 0 none, 1 opc, 2 roll)
    frontier = [(1, 0.0, 1.0, 0)]
    found[(1, 0.0)] = 1.0

    def near(sig: int, off: float) -> bool:
        # distance of sigma y0 + off from [0, h] over y0 in [0, h]
        lo, hi = (off, h + off) if sig > 0 else (off - h, off)
        return not (lo > h + reach_m or hi < -reach_m)

    for _ in range(64):
        nxt = []
        for sig, off, w, last in frontier:
            if last != 2:  # reflect in the roll
                s2, o2, w2 = -sig, 2.0 * h - off, -w
                if near(s2, o2) and abs(w2) > min_weight:
                    key = (s2, round(o2, 15))
                    found[key] = found.get(key, 0.0) + w2
                    nxt.append((s2, o2, w2, 2))
            if last != 1:  # reflect in the OPC
                for j in range(n_opc):
                    s2, o2, w2 = -sig, -off - 2.0 * j * layer.thickness_m, w * c[j]
                    if near(s2, o2) and abs(w2) > min_weight:
                        key = (s2, round(o2, 15))
                        found[key] = found.get(key, 0.0) + w2
                        nxt.append((s2, o2, w2, 1))
        if not nxt:
            break
        frontier = nxt
    keys = sorted(found, key=lambda k: (abs(k[1]), k[0]))
    keys.remove((1, 0.0))
    keys.insert(0, (1, 0.0))
    sig_a = np.array([k[0] for k in keys], dtype=np.float64)
    off_a = np.array([k[1] for k in keys], dtype=np.float64)
    wgt_a = np.array([found[k] for k in keys], dtype=np.float64)
    keep = np.abs(wgt_a) > min_weight
    keep[0] = True
    return sig_a[keep], off_a[keep], wgt_a[keep]
