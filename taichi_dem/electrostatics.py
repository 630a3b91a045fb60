"""Electrostatic field of the non-contact development gap (Kim 2008, section 3.2).

Geometry (SI units throughout): the region is periodic in ``x`` with period ``2 L``; the
organic photoconductor (OPC) surface lies at ``y = 0`` and the development roll at ``y = h``.
On the OPC the image area ``|x| < b`` is at 0 V and the rest is at the charging voltage
``V_ch``; its truncated Fourier series is Eq. 32-33::

    V_opc(x) = a_0 + sum_{n=1}^{N} a_n cos(alpha_n x),   alpha_n = n pi / L,
    a_0 = (L - 2 b) / (2 L) V_ch + V_ch / 2,   a_n = -2 sin(alpha_n b) V_ch / (pi n).

The potential in the gap (Eq. 34-37) is::

    phi(x, y) = sum_n phi_n cos(alpha_n x) (exp(alpha_n y) + B_n exp(-alpha_n y)) + p + q y,
    phi_n = a_n / (1 + B_n),  B_n = -exp(2 alpha_n h),  p = a_0,  q = (V_dev - p) / h.

As printed, Eq. 34-36 overflow: with the paper's ``L = h = 200 um``,
``exp(2 alpha_n h) = exp(2 pi n)`` is ``exp(314)`` for ``n = 50``, beyond float32 from
``n = 15`` and beyond float64 from ``n = 113``.  Every function here uses the algebraically
identical stable form of the n-th term::

    a_n cos(alpha_n x) S_n(y),
    S_n(y) = exp(-alpha_n y) (1 - exp(-2 alpha_n (h - y))) / (1 - exp(-2 alpha_n h))
           = sinh(alpha_n (h - y)) / sinh(alpha_n h),

whose exponentials are all ``<= 1`` for ``0 <= y <= h``.  The field (Eq. 38, ``E = -grad
phi``) follows by analytic differentiation::

    E_x = sum_n a_n alpha_n sin(alpha_n x) exp(-alpha_n y) (1 - exp(-2 alpha_n (h - y))) / D_n
    E_y = sum_n a_n alpha_n cos(alpha_n x) exp(-alpha_n y) (1 + exp(-2 alpha_n (h - y))) / D_n - q
    D_n = 1 - exp(-2 alpha_n h).

The roll voltage is the rectangular wave of Fig. 8 / Table 2 (``+1200 V`` for 30 % of each
``1 / (2 kHz) = 500 us`` period, ``-300 V`` otherwise).

Numpy evaluators (``opc_potential``, ``potential``, ``field``, ``field_recurrence``) serve as
references and for plotting; the Taichi versions (``field_series``, the ``@ti.func`` the
engine uses with every parameter a runtime value, ``make_taichi_field``, ``field_on_points``)
are in :mod:`taichi_dem.field_kernels` (also reachable from here).
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "PAPER_FIELD_PARAMS",
    "PAPER_WAVEFORM",
    "FieldParams",
    "TruncationError",
    "Waveform",
    "field",
    "field_recurrence",
    "fourier_coefficients",
    "opc_potential",
    "potential",
    "roll_voltage",
    "truncation_error",
]

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.floating[Any]]

#: Terms whose decay factor ``exp(-alpha_n y)`` has fallen below this are skipped (the Taichi
#: funcs and ``field_recurrence`` stop the sum there).  The discarded tail is bounded by
#: ``2 max|a_n alpha_n / D_n| * cutoff / (1 - exp(-pi y / L))``, i.e. below ``1e-28`` of the
#: field scale, and the cutoff is a normal number in float32 (no denormal arithmetic).
_DECAY_CUTOFF = 1.0e-30

#: Number of (point, term) pairs evaluated at once by the vectorised numpy functions.
_CHUNK_ELEMENTS = 1 << 21


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FieldParams:
    """Geometry and OPC charge of the development gap (Kim 2008, Eqs. 32-37, Table 2, Fig. 10).

    Attributes:
        half_period_m: ``L`` [m], half the x-period of the (periodic) simulation region.
        image_half_width_m: ``b`` [m], half width of the exposed image area ``|x| < b`` (0 V).
        gap_m: ``h`` [m], OPC-to-development-roll gap; the OPC is at ``y = 0``, the roll at
            ``y = h``.
        v_charge_V: ``V_ch`` [V], OPC surface potential outside the image area.
        n_terms: ``N``, number of Fourier terms kept in Eq. 32 and Eq. 34.

    The defaults are the paper's values (Fig. 10 caption and Table 2): ``L = 200 um``,
    ``b = 30 um`` (image width 60 um), ``h = 200 um``, ``V_ch = 500 V``, ``N = 50``.
    ``profile``, ``gain``: see the attributes' comments (for the plots of a scene).
    """

    half_period_m: float = 200e-6
    image_half_width_m: float = 30e-6
    gap_m: float = 200e-6
    v_charge_V: float = 500.0
    n_terms: int = 50
    #: a latent image (:class:`taichi_dem.latent_image.Profile`) replacing the step of Eq. 32
    #: in the plots (the field functions here are Eqs. 32-38's own), and the share of the roll
    #: voltage across the gap with a dielectric OPC
    profile: Any = None
    gain: float = 1.0

    def __post_init__(self) -> None:
        for name in ("half_period_m", "image_half_width_m", "gap_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"FieldParams.{name} must be a positive length, got {value!r}")
        if not self.image_half_width_m < self.half_period_m:
            raise ValueError(
                "FieldParams.image_half_width_m (b) must be smaller than half_period_m (L), "
                f"got b={self.image_half_width_m!r}, L={self.half_period_m!r}"
            )
        if not math.isfinite(self.v_charge_V):
            raise ValueError(f"FieldParams.v_charge_V must be finite, got {self.v_charge_V!r}")
        if isinstance(self.n_terms, bool) or not isinstance(self.n_terms, (int, np.integer)):
            raise ValueError(f"FieldParams.n_terms must be an int, got {self.n_terms!r}")
        if self.n_terms < 1:
            raise ValueError(f"FieldParams.n_terms must be >= 1, got {self.n_terms!r}")

    @property
    def a0_V(self) -> float:
        """``a_0 = p`` [V] of Eq. 33 / Eq. 37: the mean OPC potential ``V_ch (L - b) / L``."""
        L, b, v = self.half_period_m, self.image_half_width_m, self.v_charge_V
        return (L - 2.0 * b) / (2.0 * L) * v + v / 2.0

    def q_V_per_m(self, v_dev: float) -> float:
        """Uniform-field slope ``q = (V_dev - p) / h`` [V/m] of Eq. 37."""
        return (v_dev - self.a0_V) / self.gap_m


PAPER_FIELD_PARAMS = FieldParams()


@dataclass(frozen=True)
class Waveform:
    """Rectangular development-roll voltage of Fig. 8 (Kim 2008, Table 2).

    Attributes:
        v_high_V: level [V] during the first ``duty`` fraction of each period (Table 2:
            max. development voltage 1200 V).
        v_low_V: level [V] for the rest of the period (Table 2: min. development voltage
            -300 V).
        frequency_Hz: repetition frequency [Hz] (Table 2: 2 kHz, period 500 us).
        duty: fraction of the period spent at ``v_high_V`` (Table 2: 0.3), ``0 < duty < 1``.
        high_first: if True each period starts with the ``v_high_V`` part, otherwise it ends
            with it.
    """

    v_high_V: float = 1200.0
    v_low_V: float = -300.0
    frequency_Hz: float = 2000.0
    duty: float = 0.3
    high_first: bool = True

    def __post_init__(self) -> None:
        for name in ("v_high_V", "v_low_V"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Waveform.{name} must be finite, got {getattr(self, name)!r}")
        if not (math.isfinite(self.frequency_Hz) and self.frequency_Hz > 0.0):
            raise ValueError(f"Waveform.frequency_Hz must be positive, got {self.frequency_Hz!r}")
        if not 0.0 < self.duty < 1.0:
            raise ValueError(f"Waveform.duty must satisfy 0 < duty < 1, got {self.duty!r}")

    @property
    def period_s(self) -> float:
        """Period ``1 / f`` [s]."""
        return 1.0 / self.frequency_Hz

    @property
    def mean_V(self) -> float:
        """Time-averaged roll voltage [V] (150 V for the paper's waveform)."""
        return self.duty * self.v_high_V + (1.0 - self.duty) * self.v_low_V


PAPER_WAVEFORM = Waveform()


@dataclass(frozen=True)
class TruncationError:
    """Distance of the ``n_terms`` field from the converged series along ``y = const``.

    Attributes:
        y_m: height [m] of the line.
        n_terms: number of terms of the truncated field.
        n_ref: number of terms of the reference ("converged") field.
        abs_error_V_per_m: ``max_x |E_N(x, y) - E_ref(x, y)|`` [V/m] (Euclidean norm of the
            vector difference).
        max_field_V_per_m: ``max_x |E_ref(x, y)|`` [V/m].
        rel_error: ``abs_error_V_per_m / max_field_V_per_m``.
        x_at_max_m: ``x`` [m] where the absolute error is largest.
    """

    y_m: float
    n_terms: int
    n_ref: int
    abs_error_V_per_m: float
    max_field_V_per_m: float
    rel_error: float
    x_at_max_m: float


# --------------------------------------------------------------------------------------------
# Numpy reference implementation
# --------------------------------------------------------------------------------------------
def fourier_coefficients(p: FieldParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-term constants of Eqs. 33 and 36 in float64, for ``n = 1 .. p.n_terms``.

    Returns:
        ``(alpha_n [1/m], a_n [V], 1 / D_n [-])`` with ``alpha_n = n pi / L``,
        ``a_n = -2 sin(alpha_n b) V_ch / (pi n)`` (Eq. 33) and
        ``1 / D_n = 1 / (1 - exp(-2 alpha_n h))`` (the stable rewrite of ``1 / (1 + B_n)``
        with ``B_n = -exp(2 alpha_n h)``, Eq. 35-36).
    """
    n = np.arange(1, p.n_terms + 1, dtype=np.float64)
    alpha = n * (np.pi / p.half_period_m)
    a_n = -2.0 * np.sin(alpha * p.image_half_width_m) * p.v_charge_V / (np.pi * n)
    inv_d = 1.0 / (-np.expm1(-2.0 * alpha * p.gap_m))
    return alpha, a_n, inv_d


def _field_coefficients(p: FieldParams) -> FloatArray:
    """``k_n = a_n alpha_n / D_n`` [V/m], the amplitude of the n-th term of Eq. 38 (float64)."""
    alpha, a_n, inv_d = fourier_coefficients(p)
    return a_n * alpha * inv_d


def _prepare(
    x: ArrayLike, y: ArrayLike | None, p: FieldParams, dtype: npt.DTypeLike
) -> tuple[FloatArray, FloatArray, tuple[int, ...]]:
    """Broadcast and flatten ``x`` (and ``y``), cast to ``dtype`` and check ``0 <= y <= h``."""
    dt = np.dtype(dtype)
    if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype must be float32 or float64, got {dt}")
    if y is None:
        xb = np.asarray(x, dtype=np.float64)
        yb = np.zeros_like(xb)
    else:
        xb, yb = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, np.float64))
        if np.any(~np.isfinite(yb)) or np.any(yb < 0.0) or np.any(yb > p.gap_m):
            raise ValueError(f"y must lie in the gap 0 <= y <= h = {p.gap_m!r} m")
    shape = xb.shape
    return xb.astype(dt).ravel(), yb.astype(dt).ravel(), shape


def _chunks(n_points: int, n_terms: int) -> list[slice]:
    step = max(1, _CHUNK_ELEMENTS // max(n_terms, 1))
    return [slice(i, min(i + step, n_points)) for i in range(0, max(n_points, 1), step)]


def opc_potential(x: ArrayLike, p: FieldParams, dtype: npt.DTypeLike = np.float64) -> FloatArray:
    """Truncated Fourier series of the OPC surface potential ``V_opc(x)`` [V], Eq. 32-33.

    Args:
        x: positions [m] (any shape).
        p: field parameters; ``p.n_terms`` terms are summed.
        dtype: ``np.float64`` (default) or ``np.float32`` arithmetic.
    """
    xf, _, shape = _prepare(x, None, p, dtype)
    dt = xf.dtype
    alpha, a_n, _ = fourier_coefficients(p)
    alpha, a_n = alpha.astype(dt), a_n.astype(dt)
    out = np.empty(xf.shape, dtype=dt)
    for sl in _chunks(xf.size, p.n_terms):
        out[sl] = np.cos(xf[sl, None] * alpha) @ a_n
    return (out + dt.type(p.a0_V)).reshape(shape)


def potential(
    x: ArrayLike,
    y: ArrayLike,
    v_dev: float,
    p: FieldParams,
    dtype: npt.DTypeLike = np.float64,
) -> FloatArray:
    """Potential ``phi(x, y)`` [V] in the gap, Eq. 34-37, in the overflow-free form.

    ``phi = sum_n a_n cos(alpha_n x) exp(-alpha_n y) (1 - exp(-2 alpha_n (h - y))) / D_n
    + p + q y`` with ``D_n = 1 - exp(-2 alpha_n h)``, ``p = a_0``, ``q = (V_dev - p) / h``.

    Args:
        x: positions [m]; broadcast against ``y``.
        y: heights [m] above the OPC, ``0 <= y <= h`` (ValueError otherwise).
        v_dev: development-roll voltage ``V_dev`` [V] (the boundary value at ``y = h``).
        p: field parameters.
        dtype: ``np.float64`` (default) or ``np.float32`` arithmetic.
    """
    xf, yf, shape = _prepare(x, y, p, dtype)
    dt = xf.dtype
    alpha, a_n, inv_d = fourier_coefficients(p)
    alpha, amp = alpha.astype(dt), (a_n * inv_d).astype(dt)
    h = dt.type(p.gap_m)
    out = np.empty(xf.shape, dtype=dt)
    with np.errstate(under="ignore"):
        for sl in _chunks(xf.size, p.n_terms):
            xs, ys = xf[sl, None], yf[sl, None]
            s_n = np.exp(-alpha * ys) * (-np.expm1(dt.type(-2.0) * alpha * (h - ys)))
            out[sl] = (np.cos(alpha * xs) * s_n) @ amp
    q = dt.type(p.q_V_per_m(v_dev))
    return (out + dt.type(p.a0_V) + q * yf).reshape(shape)


def field(
    x: ArrayLike,
    y: ArrayLike,
    v_dev: float,
    p: FieldParams,
    dtype: npt.DTypeLike = np.float64,
) -> tuple[FloatArray, FloatArray]:
    """Electric field ``(E_x, E_y)`` [V/m] = ``-grad phi`` (Eq. 38), vectorised over terms.

    Analytic derivative of the stable form of Eq. 34 (``k_n = a_n alpha_n / D_n``)::

        E_x = sum_n k_n sin(alpha_n x) exp(-alpha_n y) (1 - exp(-2 alpha_n (h - y)))
        E_y = sum_n k_n cos(alpha_n x) exp(-alpha_n y) (1 + exp(-2 alpha_n (h - y))) - q

    Args:
        x: positions [m]; broadcast against ``y``.
        y: heights [m] above the OPC, ``0 <= y <= h`` (ValueError otherwise).
        v_dev: development-roll voltage ``V_dev`` [V].
        p: field parameters.
        dtype: ``np.float64`` (default) or ``np.float32`` arithmetic.
    """
    xf, yf, shape = _prepare(x, y, p, dtype)
    dt = xf.dtype
    alpha = fourier_coefficients(p)[0].astype(dt)
    k = _field_coefficients(p).astype(dt)
    h = dt.type(p.gap_m)
    ex = np.empty(xf.shape, dtype=dt)
    ey = np.empty(xf.shape, dtype=dt)
    with np.errstate(under="ignore"):
        for sl in _chunks(xf.size, p.n_terms):
            xs, ys = xf[sl, None], yf[sl, None]
            e_n = np.exp(-alpha * ys)
            g_n = np.exp(dt.type(-2.0) * alpha * (h - ys))
            ax = alpha * xs
            ex[sl] = (np.sin(ax) * e_n * (-np.expm1(dt.type(-2.0) * alpha * (h - ys)))) @ k
            ey[sl] = (np.cos(ax) * e_n * (dt.type(1.0) + g_n)) @ k
    q = dt.type(p.q_V_per_m(v_dev))
    return ex.reshape(shape), (ey - q).reshape(shape)


def field_recurrence(
    x: ArrayLike,
    y: ArrayLike,
    v_dev: float,
    p: FieldParams,
    dtype: npt.DTypeLike = np.float64,
) -> tuple[FloatArray, FloatArray]:
    """Numpy twin of the Taichi ``"recurrence"`` method for ``(E_x, E_y)`` [V/m], Eq. 38.

    Per point only ``cos t, sin t`` (``t = pi x / L``), ``e_1 = exp(-alpha_1 y)`` and
    ``g_1 = exp(-2 alpha_1 (h - y))`` are evaluated; then, term by term::

        cos((n+1) t) = cos(n t) cos t - sin(n t) sin t      (angle addition)
        sin((n+1) t) = sin(n t) cos t + cos(n t) sin t
        e_{n+1} = e_n e_1,   g_{n+1} = g_n g_1              (running products)

    so that ``exp(-alpha_n y) = e_n`` and ``exp(-2 alpha_n (h - y)) = g_n``.  The sum stops once
    ``e_n < 1e-30`` for every point (the tail is negligible).  Same arguments as ``field``.
    """
    xf, yf, shape = _prepare(x, y, p, dtype)
    dt = xf.dtype
    k = _field_coefficients(p).astype(dt)
    a1 = dt.type(np.pi / p.half_period_m)
    h = dt.type(p.gap_m)
    t = a1 * xf
    c1, s1 = np.cos(t), np.sin(t)
    e1 = np.exp(-a1 * yf)
    g1 = np.exp(dt.type(-2.0) * a1 * (h - yf))
    c, s, e, g = c1.copy(), s1.copy(), e1.copy(), g1.copy()
    ex = np.zeros_like(xf)
    ey = np.zeros_like(xf)
    one = dt.type(1.0)
    cutoff = dt.type(_DECAY_CUTOFF)
    with np.errstate(under="ignore"):
        for n in range(p.n_terms):
            live = e >= cutoff
            if not np.any(live):
                break
            ke = np.where(live, k[n] * e, dt.type(0.0))
            ex += ke * s * (one - g)
            ey += ke * c * (one + g)
            c, s = c * c1 - s * s1, s * c1 + c * s1
            e = e * e1
            g = g * g1
    q = dt.type(p.q_V_per_m(v_dev))
    return ex.reshape(shape), (ey - q).reshape(shape)


def roll_voltage(t: ArrayLike, w: Waveform = PAPER_WAVEFORM) -> FloatArray:
    """Development-roll voltage ``V_dev(t)`` [V] at times ``t`` [s], Fig. 8 / Table 2.

    With ``phase = frac(t f)`` the voltage is ``v_high_V`` for ``phase < duty`` (``high_first``)
    or ``phase >= 1 - duty`` (otherwise) and ``v_low_V`` for the rest of the period.  Works on
    arrays (any shape) and on negative times; returns float64.
    """
    tt = np.asarray(t, dtype=np.float64)
    phase = np.mod(tt * w.frequency_Hz, 1.0)
    high = phase < w.duty if w.high_first else phase >= 1.0 - w.duty
    return np.where(high, w.v_high_V, w.v_low_V).astype(np.float64)


def truncation_error(
    y: float,
    p: FieldParams,
    v_dev: float,
    n_ref: int | None = None,
    n_x: int = 4001,
) -> TruncationError:
    """How far the ``p.n_terms`` field (Eq. 38) is from the converged series at height ``y``.

    The maximum over ``x`` in one period ``[-L, L]`` (``n_x`` uniform points plus the image
    edges ``x = +-b``) of ``|E_N - E_ref|`` [V/m] is returned together with its ratio to
    ``max_x |E_ref|``.

    Args:
        y: height [m], ``0 < y <= h``.
        p: field parameters; ``p.n_terms`` is the truncation being assessed.
        v_dev: development-roll voltage [V] (only the uniform part of the field depends on it).
        n_ref: terms of the reference sum.  Default: enough terms that
            ``exp(-alpha_n y) < 1e-17`` at the last one (and at least ``4 p.n_terms``).
        n_x: number of uniform sample points in ``x``.
    """
    if not 0.0 < y <= p.gap_m:
        raise ValueError(f"y must satisfy 0 < y <= h = {p.gap_m!r} m, got {y!r}")
    if n_ref is None:
        n_ref = max(4 * p.n_terms, math.ceil(39.2 * p.half_period_m / (math.pi * y)))
    if n_ref <= p.n_terms:
        raise ValueError(f"n_ref ({n_ref}) must exceed p.n_terms ({p.n_terms})")
    L, b = p.half_period_m, p.image_half_width_m
    xs = np.unique(np.concatenate([np.linspace(-L, L, n_x), [-b, b]]))
    ex, ey = field(xs, y, v_dev, p)
    # E_ref - E_N is the tail n = N+1 .. n_ref of Eq. 38 (the k_n do not depend on N)
    p_ref = FieldParams(L, b, p.gap_m, p.v_charge_V, int(n_ref))
    alpha = fourier_coefficients(p_ref)[0][p.n_terms :]
    k = _field_coefficients(p_ref)[p.n_terms :]
    with np.errstate(under="ignore"):
        e_n = np.exp(-alpha * y)
        g_n = np.exp(-2.0 * alpha * (p.gap_m - y))
        ax = np.outer(xs, alpha)
        tail_x = np.sin(ax) @ (k * e_n * (1.0 - g_n))
        tail_y = np.cos(ax) @ (k * e_n * (1.0 + g_n))
    rx, ry = ex + tail_x, ey + tail_y
    err = np.hypot(tail_x, tail_y)
    i = int(np.argmax(err))
    emax = float(np.max(np.hypot(rx, ry)))
    return TruncationError(
        y_m=float(y),
        n_terms=p.n_terms,
        n_ref=int(n_ref),
        abs_error_V_per_m=float(err[i]),
        max_field_V_per_m=emax,
        rel_error=float(err[i]) / emax if emax > 0.0 else float("inf"),
        x_at_max_m=float(xs[i]),
    )


def __getattr__(name: str) -> Any:
    """The Taichi functions of :mod:`taichi_dem.field_kernels`, reachable from here too."""
    if name in ("field_series", "square_wave", "make_taichi_field", "make_taichi_roll_voltage",
                "field_on_points"):  # fmt: skip
        from . import field_kernels

        return getattr(field_kernels, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
