"""Taichi versions of the development field of Eqs. 32-38 (see :mod:`taichi_dem.electrostatics`).

``field_series`` is the ``@ti.func`` the engine evaluates per particle with every parameter a
runtime value (:class:`taichi_dem.forces.DevelopmentField`); ``make_taichi_field`` wraps it
with the parameters as constants; ``field_on_points`` evaluates it at numpy points.
"""

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import taichi as ti

from .electrostatics import (
    _DECAY_CUTOFF,
    PAPER_WAVEFORM,
    ArrayLike,
    FieldParams,
    FloatArray,
    Waveform,
    _field_coefficients,
)


def _taichi_np_dtype() -> type[np.floating[Any]]:
    """Numpy dtype matching the current Taichi runtime's ``default_fp``."""
    return np.float64 if ti.lang.impl.current_cfg().default_fp == ti.f64 else np.float32


@ti.func
def field_series(
    coeff: ti.template(), off, n_terms, alpha1, h, a0, x, y, v_dev, recurrence: ti.template(),
    sine: ti.template(), gain,
):  # fmt: skip
    """Field ``(E_x, E_y)`` [V/m] of Eq. 38 in the overflow-free form, all values runtime.

    ``coeff[off + i]`` holds ``k_n = a_n alpha_n / (1 - exp(-2 alpha_n h))`` for ``n = i + 1``
    (Eq. 33, 35-36); ``alpha1 = pi / L`` [1/m], ``h`` [m], ``a0 = p`` [V] (Eq. 37), ``v_dev``
    [V]. ``y`` is clamped to ``[0, h]`` so that the sum stays bounded for particles that overlap
    a wall slightly. ``recurrence`` (compile-time): build ``cos(n t), sin(n t)`` and the
    exponentials from their first powers (4 transcendentals per point) instead of evaluating
    every term directly; both stop once ``exp(-alpha_n y) < 1e-30``. ``sine`` (compile-time):
    the profile also has sine terms ``b_n sin(alpha_n x)`` (any latent image,
    :mod:`taichi_dem.latent_image`): ``coeff[off + 2 i]``, ``coeff[off + 2 i + 1]`` hold the
    cos and sin amplitudes ``a_n alpha_n / D_n``, ``b_n alpha_n / D_n``. ``gain``: the share
    ``h / (h + d / kappa)`` of the roll voltage across the gap with a dielectric OPC (1: the
    paper's conductor).
    """
    yc = ti.min(ti.max(y, 0.0), h)
    ex = 0.0 * x
    ey = 0.0 * x
    if ti.static(sine):
        t = alpha1 * x
        c1 = ti.cos(t)
        s1 = ti.sin(t)
        e1 = ti.exp(-alpha1 * yc)
        g1 = ti.exp(-2.0 * alpha1 * (h - yc))
        c = c1
        s = s1
        e = e1
        g = g1
        for i in range(n_terms):
            if e < _DECAY_CUTOFF:
                break
            kc = coeff[off + 2 * i] * e
            ks = coeff[off + 2 * i + 1] * e
            ex += (kc * s - ks * c) * (1.0 - g)
            ey += (kc * c + ks * s) * (1.0 + g)
            c_next = c * c1 - s * s1
            s = s * c1 + c * s1
            c = c_next
            e *= e1
            g *= g1
    elif ti.static(recurrence):
        t = alpha1 * x
        c1 = ti.cos(t)
        s1 = ti.sin(t)
        e1 = ti.exp(-alpha1 * yc)
        g1 = ti.exp(-2.0 * alpha1 * (h - yc))
        c = c1
        s = s1
        e = e1
        g = g1
        for i in range(n_terms):
            if e < _DECAY_CUTOFF:
                break
            ke = coeff[off + i] * e
            ex += ke * s * (1.0 - g)
            ey += ke * c * (1.0 + g)
            c_next = c * c1 - s * s1
            s = s * c1 + c * s1
            c = c_next
            e *= e1
            g *= g1
    else:
        for i in range(n_terms):
            an = alpha1 * (i + 1)
            e = ti.exp(-an * yc)
            if e < _DECAY_CUTOFF:
                break
            g = ti.exp(-2.0 * an * (h - yc))
            ke = coeff[off + i] * e
            ex += ke * ti.sin(an * x) * (1.0 - g)
            ey += ke * ti.cos(an * x) * (1.0 + g)
    q = (v_dev * gain - a0) / h
    return ti.Vector([ex, ey - q])


@ti.func
def _step_ramp(u, v, h):
    """Fields (S1), (S2) of :mod:`taichi_dem.latent_image` of a unit step and a unit ramp
    on the OPC at ``u = pi (x - x_k) / h``, ``v = pi y / h``: ``(s_x, s_y, r_x, r_y)``, in a
    form without overflow or cancellation for any ``u`` (``e = exp(-|u|)``, ``cosh u - cos v
    = (1 / (2 e)) ((1 - e)^2 + 4 e sin^2(v / 2))``)."""
    em = ti.exp(-ti.abs(u))
    om = 1.0 - em
    sv = ti.sin(0.5 * v)
    sv2 = sv * sv
    den = om * om + 4.0 * em * sv2
    sinv = ti.sin(v)
    cosv = ti.cos(v)
    sx = -sinv * em / (h * den)
    sy = (om + 2.0 * em * sv2) / (h * den)
    lg = 0.5 * ti.log(den)
    rx = 0.0 * u
    ry = lg / ti.math.pi
    if u > 0.0:
        ry += u / ti.math.pi
        rx = (v + ti.atan2(em * sinv, 1.0 - em * cosv) - ti.math.pi) / ti.math.pi
    else:
        sy = em * (2.0 * sv2 - om) / (h * den)
        rx = (ti.atan2(em * sinv, em * cosv - 1.0) - ti.math.pi) / ti.math.pi
    return sx, sy, rx, ry


@ti.func
def profile_field(aux: ti.template(), off, n_knots, h, period, x0k, c_v, c_s, window, x, y):
    """Exact field ``(E_x, E_y)`` [V/m] of a piecewise-linear OPC profile with the roll
    grounded (:func:`taichi_dem.latent_image.closed_form_field`): the knots ``aux[off + 3 k ..
    off + 3 k + 2] = (x_k, J_k, c_k)`` (position [m], jump [V], change of slope [V/m]) over the
    periodic copies within ``window`` [m] of ``x``, plus the first copy's value ``c_v`` [V] and
    slope ``c_s`` [V/m] left of its first knot ``x0k`` switched on and the last copy's switched
    off. Ramps are evaluated only where the slope changes (patterns of image areas: steps
    alone)."""
    yc = ti.min(ti.max(y, 1e-3 * h), h)
    v = ti.math.pi * yc / h
    m_lo = ti.cast(ti.floor((x - window - x0k) / period), ti.i32)
    m_hi = ti.cast(ti.floor((x + window - x0k) / period), ti.i32)
    ex = 0.0 * x
    ey = 0.0 * x
    for m in range(m_lo, m_hi + 1):
        for k in range(n_knots):
            o = off + 3 * k
            u = ti.math.pi * (x - aux[o] - m * period) / h
            sx, sy, rx, ry = _step_ramp(u, v, h)
            jk = aux[o + 1]
            ck = aux[o + 2]
            ex += jk * sx
            ey += jk * sy
            if ck != 0.0:
                ex += ck * rx
                ey += ck * ry
    for side in range(2):
        m = m_lo if side == 0 else m_hi + 1
        sg = 1.0 if side == 0 else -1.0
        u = ti.math.pi * (x - x0k - m * period) / h
        sx, sy, rx, ry = _step_ramp(u, v, h)
        ex += sg * (c_v * sx + c_s * rx)
        ey += sg * (c_v * sy + c_s * ry)
    return ti.Vector([ex, ey])


@ti.func
def square_wave(t, v_high, v_low, frequency, duty, high_first):
    """Roll voltage ``V_dev(t)`` [V] of Fig. 8 at time ``t`` [s], same convention as
    ``roll_voltage``; ``high_first`` is 1 or 0. In float32 the phase ``frac(t f)`` keeps about
    ``7 - log10(t f)`` significant digits (~1e-4 of a period after 1000 periods)."""
    tf = t * frequency
    phase = tf - ti.floor(tf)
    v = v_low
    if high_first != 0:
        if phase < duty:
            v = v_high
    else:
        if phase >= 1.0 - duty:
            v = v_high
    return v


def make_taichi_field(p: FieldParams, method: str = "recurrence") -> Callable[..., Any]:
    """Build a ``@ti.func efield(x, y, v_dev) -> ti.Vector([E_x, E_y])`` [V/m] (Eq. 38).

    A convenience around :func:`field_series` with the geometry, ``V_ch`` and ``n_terms`` of
    ``p`` baked in as constants (the engine passes them as runtime values instead). The
    amplitudes are stored in a ``ti.field`` of ``default_fp``, so call this after ``ti.init``.

    Args:
        p: field parameters.
        method: ``"recurrence"`` (default) or ``"direct"`` (see :func:`field_series`).
    """
    if method not in ("direct", "recurrence"):
        raise ValueError(f"method must be 'direct' or 'recurrence', got {method!r}")
    n_terms = int(p.n_terms)
    alpha1 = math.pi / p.half_period_m
    h = float(p.gap_m)
    a0 = float(p.a0_V)
    use_recurrence = method == "recurrence"
    coeff = ti.field(dtype=float, shape=n_terms)
    coeff.from_numpy(_field_coefficients(p).astype(_taichi_np_dtype()))

    @ti.func
    def efield(x, y, v_dev):
        return field_series(coeff, 0, n_terms, alpha1, h, a0, x, y, v_dev, use_recurrence, False,
                            1.0)  # fmt: skip

    return efield


def make_taichi_roll_voltage(w: Waveform = PAPER_WAVEFORM) -> Callable[..., Any]:
    """Build a ``@ti.func voltage(t) -> V_dev`` [V] of time ``t`` [s] (Fig. 8, Table 2)."""
    f, duty = float(w.frequency_Hz), float(w.duty)
    v_hi, v_lo, first = float(w.v_high_V), float(w.v_low_V), int(w.high_first)

    @ti.func
    def voltage(t):
        return square_wave(t, v_hi, v_lo, f, duty, first)

    return voltage


@ti.kernel
def field_points_kernel(
    xs: ti.types.ndarray(ndim=1),  # type: ignore[valid-type]
    ys: ti.types.ndarray(ndim=1),  # type: ignore[valid-type]
    out: ti.types.ndarray(ndim=2),  # type: ignore[valid-type]
    coeff: ti.types.ndarray(ndim=1),  # type: ignore[valid-type]
    n_terms: ti.i32,
    alpha1: float,
    h: float,
    a0: float,
    v_dev: float,
    recurrence: ti.template(),
):
    """Eq. 38 (:func:`field_series`, every parameter a runtime value) at every point
    ``(xs[i], ys[i])`` [m] into ``out[i]`` [V/m]: one compile per precision and method
    (``recurrence``), used by :func:`field_on_points` and by the field benchmarks."""
    for i in range(xs.shape[0]):
        e = field_series(
            coeff, 0, n_terms, alpha1, h, a0, xs[i], ys[i], v_dev, recurrence, False, 1.0
        )
        out[i, 0] = e[0]
        out[i, 1] = e[1]


def field_on_points(
    x: ArrayLike,
    y: ArrayLike,
    v_dev: float,
    p: FieldParams,
    method: str = "recurrence",
) -> tuple[FloatArray, FloatArray]:
    """Evaluate the Taichi field (:func:`field_series`) at numpy points, Eq. 38.

    Uses the current Taichi runtime (``ti.init`` must have been called; this function never
    calls it) and its ``default_fp``; one kernel per method, compiled once (the parameters are
    runtime values). Returns ``(E_x, E_y)`` [V/m] with the broadcast shape of ``x`` [m] and
    ``y`` [m] and the runtime's float dtype. ``y`` is clamped to ``[0, h]``.
    """
    if method not in ("direct", "recurrence"):
        raise ValueError(f"method must be 'direct' or 'recurrence', got {method!r}")
    dt = _taichi_np_dtype()
    xb, yb = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, np.float64))
    shape = xb.shape
    xs = np.ascontiguousarray(xb.ravel(), dtype=dt)
    ys = np.ascontiguousarray(yb.ravel(), dtype=dt)
    out = np.zeros((xs.size, 2), dtype=dt)
    coeff = _field_coefficients(p).astype(dt)
    if xs.size:
        field_points_kernel(
            xs,
            ys,
            out,
            coeff,
            int(p.n_terms),
            math.pi / p.half_period_m,
            float(p.gap_m),
            float(p.a0_V),
            float(v_dev),
            method == "recurrence",
        )
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)
