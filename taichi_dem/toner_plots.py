"""Figures of the non-contact development set-up (Kim 2008, section 3.2, Figs. 8 and 10).

Uses matplotlib's object API with the Agg canvas (no pyplot, no global backend switch), so it
works headless and does not disturb an interactive session.
"""

from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from taichi_dem.electrostatics import FieldParams, Waveform, field, potential, roll_voltage

__all__ = ["plot_potential", "plot_waveform", "profile_potential"]


def profile_potential(
    prof: Any, x: np.ndarray, y: np.ndarray, v_dev: float, h: float, gain: float = 1.0,
    n_terms: int = 600,
) -> np.ndarray:  # fmt: skip
    """Potential [V] of a latent image (its Fourier series, ``n_terms``, for the plots) with
    the roll at ``v_dev``: ``sum (a_n cos + b_n sin) sinh(alpha_n (h - y)) / sinh(alpha_n h)
    + a_0 (1 - y / h)`` plus the roll's ``v_dev (y + s) / (h + s)`` (``s = d / kappa``,
    ``gain = h / (h + s)``)."""
    from .latent_image import fourier_coefficients

    alpha, a_n, b_n = fourier_coefficients(prof, n_terms)
    out = prof.mean_V * (1.0 - y / h)
    s = h / gain - h
    out = out + v_dev * (y + s) / (h + s)
    with np.errstate(under="ignore"):
        for k in range(0, n_terms, 100):
            al = alpha[k : k + 100]
            shape = np.exp(-al * y[..., None]) * (-np.expm1(-2.0 * al * (h - y[..., None])))
            shape = shape / (-np.expm1(-2.0 * al * h))
            out = out + np.sum(
                (a_n[k : k + 100] * np.cos(al * x[..., None]) + b_n[k : k + 100]
                 * np.sin(al * x[..., None])) * shape, axis=-1)  # fmt: skip
    return out


_UM = 1e6  # metres -> micrometres
_US = 1e6  # seconds -> microseconds


def plot_potential(
    p: FieldParams,
    v_dev: float,
    path: str | PathLike[str],
    nx: int = 401,
    ny: int = 201,
    levels: int = 41,
    show_field_lines: bool = True,
    dpi: int = 150,
) -> Path:
    """Plot the potential ``phi(x, y)`` [V] of Eq. 34-37 in the development gap (cf. Fig. 10).

    Filled contours over one period ``-L <= x <= L`` and ``0 <= y <= h`` with a colour bar,
    axes in um; the image area ``|x| < b`` on the OPC (``y = 0``) is marked by a bar and dashed
    lines.  The paper's Fig. 10 uses ``h = 200 um, b = 30 um, L = 200 um, V_dev = -300 V,
    V_ch = 500 V`` (``FieldParams()`` with ``v_dev=-300``).  Optionally overlays the field
    lines of ``E = -grad phi`` (Eq. 38).

    Args:
        p: field parameters.
        v_dev: development-roll voltage [V].
        path: output image file (format from the suffix, e.g. ``.png``).
        nx, ny: grid points in ``x`` and ``y``.
        levels: number of filled-contour levels.
        show_field_lines: overlay streamlines of ``E``.
        dpi: raster resolution.

    Returns:
        The path written.
    """
    L, b, h = p.half_period_m, p.image_half_width_m, p.gap_m
    x = np.linspace(-L, L, nx)
    y = np.linspace(0.0, h, ny)
    X, Y = np.meshgrid(x, y)
    areas = [(-b, b)]
    if p.profile is None:
        phi = potential(X, Y, v_dev, p)
    else:
        phi = profile_potential(p.profile, X, Y, v_dev, h, p.gain)
        areas = list(p.profile.areas_m)

    fig = Figure(figsize=(7.0, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    cs = ax.contourf(X * _UM, Y * _UM, phi, levels=levels, cmap="jet")
    lv = list(cs.levels)[::4]
    ax.contour(X * _UM, Y * _UM, phi, levels=lv, colors="k", linewidths=0.4)
    cbar = fig.colorbar(cs, ax=ax)
    cbar.set_label(r"potential $\phi$ [V]")
    if show_field_lines:
        if p.profile is None:
            ex, ey = field(X, Y, v_dev, p)
        else:
            from .latent_image import closed_form_field

            ex, ey = closed_form_field(p.profile, X, np.maximum(Y, 1e-3 * h), h, v_dev, p.gain)
        ax.streamplot(
            x * _UM, y * _UM, ex, ey, color="w", density=0.8, linewidth=0.5, arrowsize=0.6
        )
    for a, e in areas:
        ax.plot([a * _UM, e * _UM], [0.0, 0.0], color="m", lw=6, solid_capstyle="butt")
        for xe in (a, e):
            ax.axvline(xe * _UM, color="m", ls="--", lw=0.8)
    ax.text(
        0.0,
        0.04 * h * _UM,
        "image area (0 V)",
        color="m",
        ha="center",
        va="bottom",
        fontsize=8,
        bbox={"facecolor": "w", "alpha": 0.7, "edgecolor": "none", "pad": 1.0},
    )
    ax.set_xlim(-L * _UM, L * _UM)
    ax.set_ylim(0.0, h * _UM)
    ax.set_xlabel(r"x [$\mu$m]  (OPC at y = 0)")
    ax.set_ylabel(r"y [$\mu$m]  (development roll at y = h)")
    what = f"b={b * _UM:g} $\\mu$m, N={p.n_terms}" if p.profile is None else "latent image"
    ax.set_title(
        rf"$\phi(x,y)$, $V_{{dev}}$={v_dev:g} V, $V_{{ch}}$={p.v_charge_V:g} V, "
        rf"h={h * _UM:g} $\mu$m, L={L * _UM:g} $\mu$m, " + what,
        fontsize=9,
    )
    out = Path(path)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    return out


def plot_waveform(w: Waveform, path: str | PathLike[str], periods: int = 2, dpi: int = 150) -> Path:
    """Plot the development-roll voltage ``V_dev(t)`` [V] against ``t`` [us] (cf. Fig. 8).

    The rectangular wave of Table 2 (``+1200 V`` for ``duty = 0.3`` of each 500 us period,
    ``-300 V`` otherwise) is drawn with exact vertical edges, with its time average dotted.

    Args:
        w: waveform.
        path: output image file.
        periods: number of periods shown (>= 1).
        dpi: raster resolution.

    Returns:
        The path written.
    """
    if periods < 1:
        raise ValueError(f"periods must be >= 1, got {periods!r}")
    period = w.period_s
    switch = w.duty if w.high_first else 1.0 - w.duty
    edges = np.concatenate(
        [np.array([k, k + switch]) * period for k in range(periods)] + [[periods * period]]
    )
    mids = 0.5 * (edges[:-1] + edges[1:])
    levels = roll_voltage(mids, w)
    t_plot = np.repeat(edges, 2)[1:-1]
    v_plot = np.repeat(levels, 2)

    fig = Figure(figsize=(6.5, 3.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t_plot * _US, v_plot, color="b", lw=1.5)
    ax.axhline(w.mean_V, color="gray", ls=":", lw=1.0, label=f"mean {w.mean_V:g} V")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlim(0.0, periods * period * _US)
    span = abs(w.v_high_V - w.v_low_V) or max(abs(w.v_high_V), 1.0)  # a DC roll: a flat line
    ax.set_ylim(
        min(w.v_low_V, w.v_high_V, 0.0) - 0.1 * span, max(w.v_low_V, w.v_high_V) + 0.1 * span
    )
    ax.set_xlabel(r"t [$\mu$s]")
    ax.set_ylabel(r"$V_{dev}$ [V]")
    ax.set_title(
        f"development-roll voltage: {w.frequency_Hz:g} Hz, duty {w.duty:g}, "
        f"{w.v_high_V:g} V / {w.v_low_V:g} V",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=8)
    out = Path(path)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    return out
