"""Any latent image on the OPC: profiles along x, their Fourier series and their exact field.

The paper's OPC potential is one step profile (Eq. 32-33: 0 V on ``|x| < b``, ``V_ch``
elsewhere, period ``2 L``). Here a profile is any periodic, piecewise-linear surface
potential ``V(x)`` [V] over one period ``P = 2 L``, given by its knots (SI units): positions
``x_k`` in ``[-L, L)``, the jump ``J_k`` at each knot and the change of slope ``c_k`` there.
Patterns (:func:`profile_of`): image areas ``[x0, x1]`` on the charged background, lines of
``N`` pixels at a resolution in dpi (1 px = 25.4 mm / dpi) beside a solid area, a halftone
line screen (``coverage`` of each screen period), or a table ``(x, V)``.

**Exact field** of the potential ``V(x)`` on the OPC with the roll grounded (a strip with
Dirichlet data), summed over the knots and the periodic copies (:func:`closed_form_field`).
With ``u = pi (x - x_k) / h``, ``v = pi y / h``, ``w = u + i v``, a unit step at ``x_k``
(0 left of it, 1 right of it) and a unit ramp (``(x - x_k)_+``) give, from the conformal map
``exp(pi z / h)`` of the strip on the half plane::

    step:  E_x = -sin v / (2 h (cosh u - cos v)),  E_y = (e^u - cos v) / (2 h (cosh u - cos v))
    ramp:  E_x = (arg(e^w - 1) - pi) / pi,         E_y = log|e^w - 1| / pi           (S1), (S2)

and ``V(x)`` is the sum over the periodic copies of each period's segments (SEGMENTS): the
linear pieces ``[x_k, x_{k+1})``, each a pair of steps and ramps that switch it on and off,
so that its field falls off as ``exp(-pi |dx| / h)``. Grouped by knot this is
``sum_m sum_k [J_k step + c_k ramp](x - x_k - m P)`` over the copies ``m_lo .. m_hi``, plus
the first copy's value ``C`` and slope ``s_{K-1}`` just left of its first knot switched on
there and the last copy's switched off at its end. A copy farther than ``X`` adds less than
``exp(-pi X / h)`` of ``max|V| / h``, so copies beyond ``X = h ln(1/tol) / pi`` are dropped
(:func:`window_m`). The roll voltage adds ``-V_dev / (h + d / kappa)`` (a dielectric OPC of
thickness ``d`` and permittivity ``kappa`` in series with the gap).

**Fourier series** (Eqs. 32-38 generalised): ``V = a_0 + sum_n a_n cos(alpha_n x) + b_n
sin(alpha_n x)``, ``alpha_n = n pi / L``, exact for piecewise-linear profiles
(:func:`fourier_coefficients`: ``c_n = -(1 / (2 L alpha_n^2)) sum_k (c_k + i alpha_n J_k)
exp(-i alpha_n x_k)``; the paper's step gives Eq. 33). With a latent image given as surface
charge ``sigma(x)`` on a dielectric OPC (:func:`surface_charge_modes`), each mode's surface
potential with the roll grounded is ``V_n = sigma_n / (eps0 alpha_n (coth(alpha_n h) + kappa
coth(alpha_n d)))`` (continuity of ``phi`` and the jump of ``eps dphi/dy`` by ``sigma`` at
``y = 0``; ``V_0 = sigma_0 / (eps0 (1/h + kappa/d))``). The truncation error of ``N`` terms at
a height is reported by :func:`truncation_error` (the tail of the series, the field's
maximum over one period).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .strip_field import EPS0

__all__ = [
    "INCH_M",
    "Profile",
    "closed_form_field",
    "fourier_coefficients",
    "fourier_field",
    "profile_of",
    "surface_charge_modes",
    "truncation_error",
    "window_m",
]

FloatArray = npt.NDArray[np.float64]

#: one inch [m]: a pixel at R dpi is INCH_M / R wide (600 dpi: 42.33 um)
INCH_M = 25.4e-3


@dataclass(frozen=True)
class Profile:
    """A periodic piecewise-linear surface potential over one period ``[x0, x0 + P)``.

    Attributes:
        period_m: ``P = 2 L`` [m].
        x0_m: the period's left end ``-L`` [m].
        x_m: knot positions, sorted, in ``[x0, x0 + P)`` [m].
        value_V: ``V`` just right of each knot [V].
        slope_V_per_m: slope on ``[x_k, x_{k+1})`` [V/m] (the last to ``x_0 + P``).
        areas_m: the image areas ``(start, end)`` [m] (for the development results).
    """

    period_m: float
    x0_m: float
    x_m: FloatArray
    value_V: FloatArray
    slope_V_per_m: FloatArray
    areas_m: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if self.x_m.size == 0:
            raise ValueError("Profile: at least one knot is needed")
        if np.any(np.diff(self.x_m) <= 0.0):
            raise ValueError("Profile: knots must be strictly increasing")

    @property
    def jumps_V(self) -> FloatArray:
        """``J_k = V(x_k+) - V(x_k-)`` (periodic)."""
        nxt = np.append(self.x_m[1:], self.x_m[0] + self.period_m)
        end = self.value_V + self.slope_V_per_m * (nxt - self.x_m)  # V just left of next knot
        return self.value_V - np.roll(end, 1)

    @property
    def slope_changes_V_per_m(self) -> FloatArray:
        """``c_k = s_k - s_{k-1}`` (periodic)."""
        return self.slope_V_per_m - np.roll(self.slope_V_per_m, 1)

    @property
    def left_value_V(self) -> float:
        """``C``: the value just left of the first knot (the end of the last segment)."""
        return float(
            self.value_V[-1] + self.slope_V_per_m[-1] * (self.x_m[0] + self.period_m - self.x_m[-1])
        )

    def value(self, x: npt.ArrayLike) -> Any:
        """``V(x)`` [V] (periodic)."""
        xx = np.asarray(x, dtype=np.float64)
        u = self.x0_m + np.mod(xx - self.x0_m, self.period_m)
        k = np.searchsorted(self.x_m, u, side="right") - 1
        before = k < 0
        kk = np.where(before, self.x_m.size - 1, k)
        base = np.where(before, self.x_m[kk] - self.period_m, self.x_m[kk])
        return self.value_V[kk] + self.slope_V_per_m[kk] * (u - base)

    @property
    def mean_V(self) -> float:
        """``a_0``: the mean over a period [V]."""
        nxt = np.append(self.x_m[1:], self.x_m[0] + self.period_m)
        lengths = nxt - self.x_m  # the segments cover one period from the first knot
        total = np.sum(self.value_V * lengths + 0.5 * self.slope_V_per_m * lengths**2)
        return float(total / self.period_m)

    def image_mask(self, x: npt.ArrayLike) -> Any:
        """Whether ``x`` [m] (periodic) lies in one of the image areas."""
        xx = np.asarray(x, dtype=np.float64)
        u = self.x0_m + np.mod(xx - self.x0_m, self.period_m)
        inside = np.zeros(u.shape, dtype=bool)
        for a, b in self.areas_m:
            inside |= (u >= a) & (u < b)
        return inside

    def area_index(self, x: npt.ArrayLike) -> Any:
        """Index of the image area holding ``x`` (periodic), -1 outside every area."""
        xx = np.asarray(x, dtype=np.float64)
        u = self.x0_m + np.mod(xx - self.x0_m, self.period_m)
        out = np.full(u.shape, -1, dtype=np.int64)
        for i, (a, b) in enumerate(self.areas_m):
            out[(u >= a) & (u < b)] = i
        return out


# --------------------------------------------------------------------------------------------
# profiles from patterns
# --------------------------------------------------------------------------------------------
def areas_profile(
    half_period_m: float, areas: list[tuple[float, float]], v_background: float, v_image: float
) -> Profile:
    """Image areas ``[start, end)`` (in ``[-L, L)``, disjoint) at ``v_image`` on the
    ``v_background`` of the rest, sharp edges."""
    L = float(half_period_m)
    pts = sorted((float(a), float(b)) for a, b in areas)
    for a, b in pts:
        if not -L <= a < b <= L:
            raise ValueError(f"image area [{a}, {b}] must satisfy -L <= start < end <= L = {L}")
    for (_, b0), (a1, _) in zip(pts, pts[1:]):
        if a1 <= b0:
            raise ValueError(f"image areas overlap or touch at {a1}: keep a gap between them")
    xs, vs = [], []
    for a, b in pts:
        xs += [a, b]
        vs += [v_image, v_background]
    x = np.array(xs)
    v = np.array(vs)
    if x[-1] >= L:  # an area ending at the period's end: its end is the start of the next
        x, v = x[:-1], v[:-1]
    return Profile(2 * L, -L, x, v, np.zeros(x.size), tuple(pts))


def lines_layout(
    half_period_m: float, widths_m: list[float], gaps: float = 1.0
) -> list[tuple[float, float]]:
    """Areas of the given widths, each centred in its own equal slot of the period (in
    order from ``-L``): the slots keep the areas apart by at least ``gaps`` of their own
    width's room."""
    L = float(half_period_m)
    slot = 2 * L / len(widths_m)
    out = []
    for i, w in enumerate(widths_m):
        c = -L + (i + 0.5) * slot
        if w >= slot:
            raise ValueError(
                f"an area of {w * 1e6:.1f} um does not fit its slot of {slot * 1e6:.1f} um: "
                "widen the period (forces.electrostatic.half_period)"
            )
        out.append((c - 0.5 * w, c + 0.5 * w))
    return out


def halftone_areas(
    half_period_m: float, screen_lpi: float, coverage: float
) -> list[tuple[float, float]]:
    """A line screen through dot centres: at each screen pitch ``INCH_M / lpi`` one area of
    ``coverage`` of the pitch; the period must hold a whole number of pitches."""
    L = float(half_period_m)
    pitch = INCH_M / screen_lpi
    n = round(2 * L / pitch)
    if n < 1 or abs(n * pitch - 2 * L) > 1e-9 * 2 * L:
        raise ValueError(
            f"the period 2 L = {2 * L * 1e6:.2f} um must be a whole number of screen pitches "
            f"{pitch * 1e6:.3f} um ({screen_lpi:g} lpi)"
        )
    if not 0.0 < coverage < 1.0:
        raise ValueError(f"coverage must be in (0, 1), got {coverage!r}")
    w = coverage * pitch
    return [(-L + (i + 0.5) * pitch - 0.5 * w, -L + (i + 0.5) * pitch + 0.5 * w) for i in range(n)]


def table_profile(half_period_m: float, x: list[float], v: list[float]) -> Profile:
    """A table of ``(x, V)`` over one period, linear between points and periodic (the last
    point joins the first across the period's end); image areas where ``V`` is below the
    mean of its minimum and maximum."""
    L = float(half_period_m)
    xs = np.asarray(x, dtype=np.float64)
    vs = np.asarray(v, dtype=np.float64)
    if xs.size != vs.size or xs.size < 2:
        raise ValueError("a latent-image table needs x and v of the same length, at least 2")
    if np.any(np.diff(xs) <= 0) or xs[0] < -L or xs[-1] >= L:
        raise ValueError(f"table x must increase strictly within [-L, L) = [{-L}, {L})")
    nxt_x = np.append(xs[1:], xs[0] + 2 * L)
    nxt_v = np.append(vs[1:], vs[0])
    slope = (nxt_v - vs) / (nxt_x - xs)
    mid = 0.5 * (vs.min() + vs.max())
    grid = np.linspace(-L, L, 20001)[:-1]
    prof = Profile(2 * L, -L, xs, vs, slope, ())
    low = prof.value(grid) < mid
    areas: list[tuple[float, float]] = []
    i = 0
    while i < grid.size:
        if low[i]:
            j = i
            while j + 1 < grid.size and low[j + 1]:
                j += 1
            areas.append((float(grid[i]), float(grid[j] + grid[1] - grid[0])))
            i = j + 1
        else:
            i += 1
    return Profile(2 * L, -L, xs, vs, slope, tuple(areas))


def profile_of(es: Any) -> Profile:
    """The OPC profile of a ``forces.electrostatic`` section: its ``latent_image`` (areas,
    lines, halftone or table) or, without one, the paper's step (Eq. 32: 0 V on ``|x| < b``,
    ``v_charge`` elsewhere)."""
    L = float(es.half_period)
    li = getattr(es, "latent_image", None)
    if li is None:
        b = float(es.image_half_width)
        return areas_profile(L, [(-b, b)], float(es.v_charge), 0.0)
    bg, img = float(es.v_charge), float(li.v_image)
    if li.kind == "areas":
        return areas_profile(L, [tuple(a) for a in li.areas], bg, img)  # type: ignore[misc]
    if li.kind == "lines":
        px = INCH_M / float(li.dpi)
        widths = [n * px for n in li.lines_px] + ([float(li.solid_width)] if li.solid_width else [])
        return areas_profile(L, lines_layout(L, widths), bg, img)
    if li.kind == "halftone":
        screen = halftone_areas(L, float(li.screen_lpi), float(li.coverage))
        return areas_profile(L, screen, bg, img)
    return table_profile(L, list(li.x), list(li.v))


# --------------------------------------------------------------------------------------------
# Fourier series
# --------------------------------------------------------------------------------------------
def fourier_coefficients(p: Profile, n_terms: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(alpha_n, a_n, b_n)``, ``n = 1 .. n_terms``, of the profile (exact): ``V = a_0 +
    sum_n a_n cos(alpha_n x) + b_n sin(alpha_n x)``, ``a_0 = p.mean_V``."""
    L = 0.5 * p.period_m
    n = np.arange(1, n_terms + 1, dtype=np.float64)
    alpha = n * math.pi / L
    ph = np.exp(-1j * np.outer(alpha, p.x_m))
    c = -(ph @ (p.slope_changes_V_per_m + 0j) + 1j * alpha * (ph @ p.jumps_V)) / (2 * L * alpha**2)
    return alpha, 2.0 * c.real, -2.0 * c.imag


def surface_charge_modes(alpha: npt.ArrayLike, h: float, thickness_m: float, kappa: float) -> Any:
    """``Z(alpha)`` [V m^2/C]: the surface potential per unit surface charge of a mode on a
    dielectric OPC with the roll grounded, ``1 / (eps0 alpha (coth(alpha h) + kappa
    coth(alpha d)))`` (``alpha = 0``: ``1 / (eps0 (1/h + kappa/d))``)."""
    a = np.asarray(alpha, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = 1.0 / (EPS0 * a * (1.0 / np.tanh(a * h) + kappa / np.tanh(a * thickness_m)))
    z0 = 1.0 / (EPS0 * (1.0 / h + kappa / thickness_m))
    return np.where(a == 0.0, z0, z)


def fourier_field(
    x: npt.ArrayLike, y: npt.ArrayLike, a0: float, alpha: FloatArray, an: FloatArray,
    bn: FloatArray, h: float, v_dev: float, gain: float = 1.0,
) -> tuple[Any, Any]:  # fmt: skip
    """``(E_x, E_y)`` [V/m] of the series (Eq. 38 with sine terms), the roll at ``v_dev``
    (``E_y`` gets ``a_0 / h - gain v_dev / h``, ``gain = h / (h + d / kappa)``)."""
    xx, yy = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    xf, yf = xx.ravel()[:, None], yy.ravel()[:, None]
    with np.errstate(under="ignore"):
        e = np.exp(-alpha * yf)
        g = np.exp(-2.0 * alpha * (h - yf))
        dn = -np.expm1(-2.0 * alpha * h)
        ax = alpha * xf
        ex = (alpha * (an * np.sin(ax) - bn * np.cos(ax)) * e * (1.0 - g) / dn).sum(axis=1)
        ey = (alpha * (an * np.cos(ax) + bn * np.sin(ax)) * e * (1.0 + g) / dn).sum(axis=1)
    ey = ey + a0 / h - gain * v_dev / h
    return ex.reshape(xx.shape), ey.reshape(xx.shape)


def truncation_error(
    p: Profile, n_terms: int, y: float, h: float, n_ref: int | None = None, n_x: int = 4001
) -> dict[str, float]:
    """How far ``n_terms`` of the series are from the exact field at height ``y`` [m]: the
    largest ``|E_N - E|`` over one period (``n_x`` points plus the knots) and its ratio to
    ``max |E|`` (the exact field by :func:`closed_form_field`, roll grounded)."""
    xs = np.unique(np.concatenate([np.linspace(p.x0_m, p.x0_m + p.period_m, n_x), p.x_m]))
    alpha, an, bn = fourier_coefficients(p, n_terms)
    fx, fy = fourier_field(xs, y, p.mean_V, alpha, an, bn, h, 0.0)
    ex, ey = closed_form_field(p, xs, np.full(xs.size, y), h, 0.0)
    err = np.hypot(fx - ex, fy - ey)
    emax = float(np.max(np.hypot(ex, ey)))
    i = int(np.argmax(err))
    return {
        "y_m": float(y),
        "n_terms": int(n_terms),
        "abs_error_V_per_m": float(err[i]),
        "max_field_V_per_m": emax,
        "rel_error": float(err[i]) / emax,
        "x_at_max_m": float(xs[i]),
    }


def terms_for(p: Profile, y: float, h: float, tol: float, cap: int = 20000) -> int:
    """Fewest terms whose truncation error at height ``y`` is at most ``tol`` of the field's
    maximum (doubling, then bisection; at most ``cap``)."""
    n = 8
    while truncation_error(p, n, y, h)["rel_error"] > tol:
        if n >= cap:
            raise ValueError(f"more than {cap} Fourier terms needed for {tol:g} at y = {y:g} m")
        n *= 2
    lo, hi = n // 2, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if truncation_error(p, mid, y, h)["rel_error"] > tol:
            lo = mid
        else:
            hi = mid
    return hi


# --------------------------------------------------------------------------------------------
# the exact field (closed form)
# --------------------------------------------------------------------------------------------
def window_m(h: float, tol: float) -> float:
    """``X = h ln(1 / tol) / pi``: copies of knots farther than this are dropped."""
    return h * math.log(1.0 / tol) / math.pi


def _step_ramp(u: FloatArray, v: FloatArray, h: float) -> tuple[FloatArray, ...]:
    """(S1) and (S2) per unit jump and unit slope change, without overflow or cancellation
    for any ``u``: with ``e = exp(-|u|)``, ``cosh u - cos v = ((1 - e)^2 + 4 e sin^2(v/2)) /
    (2 e)``."""
    em = np.exp(-np.abs(u))
    om = -np.expm1(-np.abs(u))
    sv2 = np.sin(0.5 * v) ** 2
    den = om * om + 4.0 * em * sv2
    pos = u > 0.0
    sx = -np.sin(v) * em / (h * den)
    sy = np.where(pos, om + 2.0 * em * sv2, em * (2.0 * sv2 - om)) / (h * den)
    lg = 0.5 * np.log(den)
    arg_p = v + np.arctan2(em * np.sin(v), 1.0 - em * np.cos(v))
    arg_n = np.arctan2(em * np.sin(v), em * np.cos(v) - 1.0)
    rx = (np.where(pos, arg_p, arg_n) - math.pi) / math.pi
    ry = (np.where(pos, u, 0.0) + lg) / math.pi
    return sx, sy, rx, ry


def closed_form_field(
    p: Profile, x: npt.ArrayLike, y: npt.ArrayLike, h: float, v_dev: float,
    gain: float = 1.0, tol: float = 1e-12,
) -> tuple[Any, Any]:  # fmt: skip
    """``(E_x, E_y)`` [V/m] at ``(x, y)`` of the profile on the OPC and the roll at
    ``v_dev``: (S1)-(S2) over the knots and their copies within :func:`window_m`."""
    xx, yy = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    xf, yf = xx.ravel(), yy.ravel()
    jumps, dslope = p.jumps_V, p.slope_changes_V_per_m
    xw = window_m(h, tol)
    m_lo = math.floor((np.min(xf) - xw - p.x0_m) / p.period_m) - 1
    m_hi = math.ceil((np.max(xf) + xw - p.x0_m) / p.period_m) + 1
    ex = np.zeros(xf.size)
    ey = np.zeros(xf.size)
    v = math.pi * yf[:, None] / h
    for m in range(m_lo, m_hi + 1):
        u = math.pi * (xf[:, None] - p.x_m[None, :] - m * p.period_m) / h
        sx, sy, rx, ry = _step_ramp(u, np.broadcast_to(v, u.shape), h)
        ex += sx @ jumps + rx @ dslope
        ey += sy @ jumps + ry @ dslope
    # complete the first and the last period's segments (SEGMENTS): the value C and slope
    # s_{K-1} just left of the first knot, switched on at the low end and off at the high end
    c_v, c_s = p.left_value_V, float(p.slope_V_per_m[-1])
    for sign, m in ((1.0, m_lo), (-1.0, m_hi + 1)):
        u = math.pi * (xf[:, None] - p.x_m[0] - m * p.period_m) / h
        sx, sy, rx, ry = _step_ramp(u, v, h)
        ex += sign * (c_v * sx[:, 0] + c_s * rx[:, 0])
        ey += sign * (c_v * sy[:, 0] + c_s * ry[:, 0])
    ey -= gain * v_dev / h
    return ex.reshape(xx.shape), ey.reshape(xx.shape)
