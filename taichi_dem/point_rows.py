"""Rows of point charges along z: each disc of the 2D slice stands for toner at z = k T.

A disc of charge ``q`` [C] at ``(x0, y0)`` stands for a row of point charges ``q`` at
``(x0, y0, k T)``, ``k`` integer, ``T`` the row spacing (``forces.space_charge.depth``); the
slice is the plane ``z = 0``, where every row has a member. In free space the field of the
row at in-plane distance ``rho`` (the vector ``rho_vec`` from the row to the target, in the
slice) is, with ``u = rho / T``::

    E_row = q / (4 pi eps0 T^2) f(u) rho_vec / rho,   f(u) = sum_k u / (u^2 + k^2)^(3/2)      (R1)

Far from the row (``u >> 1``) it is the line charge ``lambda = q / T``:
``f(u) -> 2 / u``, ``E_line = lambda / (2 pi eps0) rho_vec / rho^2``. Near it (``u << 1``)
it is the point charge ``q / (4 pi eps0 rho^2)``. Their difference is short-ranged
(Poisson summation of (R1) over k)::

    f(u) - 2 / u = 8 pi sum_{m>=1} m K1(2 pi m u),                                         (R2)

which falls as ``exp(-2 pi u)``. This module writes the row as the line plus a screened
point charge::

    E_row = E_line + q / (4 pi eps0) phi(u) rho_vec / rho^3,   phi(u) = u^2 (f(u) - 2 / u)    (R3)

with ``phi(0) = 1`` (the point charge) and ``phi -> 0`` (the line) beyond a few ``T``.
Between the electrodes the same holds image by image: the rows' images (in the roll and in
the OPC, with the weights of :mod:`taichi_dem.layered_strip` for a dielectric layer) are rows
too, so the field of a row between the plates is the line-charge field of the strip (exact,
:mod:`taichi_dem.strip_field`, :mod:`taichi_dem.layered_strip`) plus (R3)'s screened term
of the direct row and of every image row within ``reach`` (``phi`` falls below the
tolerance beyond it; see :func:`reach_u`). The engine evaluates ``phi`` from a piecewise-cubic
table (:func:`phi_table`, error below 1e-10 of the point charge's field).

``phi`` itself is evaluated here (float64) by summing (R1) directly for ``|k| <= 2000`` plus
the integral of the rest (midpoint rule; absolute error below 1e-12 for ``u <= 4``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "PHI_TABLE_INTERVALS",
    "PHI_TABLE_U_MAX",
    "phi",
    "phi_derivative",
    "phi_table",
    "reach_u",
    "row_sum",
]

FloatArray = npt.NDArray[np.float64]

#: the table of phi covers 0 <= u <= PHI_TABLE_U_MAX (phi(8) ~ 1e-20) in this many intervals
PHI_TABLE_U_MAX = 4.0
PHI_TABLE_INTERVALS = 1024

_K_DIRECT = 2000


def _sums(u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``s3 = sum_{k != 0} (u^2 + k^2)^(-3/2)`` and ``s5`` (power -5/2) for ``u >= 0``: the
    terms ``|k| <= 2000`` summed, the rest by the integral from 2000.5 (midpoint rule,
    relative error below 1e-13)."""
    k = np.arange(1, _K_DIRECT + 1, dtype=np.float64)
    a = _K_DIRECT + 0.5
    s3 = np.empty_like(u)
    s5 = np.empty_like(u)
    for i0 in range(0, u.size, 1024):
        ub = u[i0 : i0 + 1024]
        r2 = ub[:, None] ** 2 + k * k
        root = np.sqrt(ub * ub + a * a)
        s3[i0 : i0 + 1024] = 2.0 * (r2**-1.5).sum(axis=1) + 2.0 / (root * (root + a))
        s5[i0 : i0 + 1024] = 2.0 * (r2**-2.5).sum(axis=1) + 1.0 / (2.0 * a**4)
    return s3, s5


def row_sum(u: npt.ArrayLike) -> Any:
    """``f(u) = sum_k u / (u^2 + k^2)^(3/2)`` of (R1), all integers ``k``, ``u > 0``."""
    uu = np.asarray(u, dtype=np.float64)
    s3, _ = _sums(uu.ravel())
    flat = uu.ravel()
    return (1.0 / flat**2 + flat * s3).reshape(uu.shape)


def phi(u: npt.ArrayLike) -> Any:
    """Screening function ``phi(u) = u^2 (f(u) - 2 / u) = 1 - 2 u + u^3 s3(u)`` of (R3),
    ``s3 = sum_{k != 0} (u^2 + k^2)^(-3/2)``; ``phi(0) = 1``. Absolute error below 1e-12 for
    ``u <= 4`` (the cancellation of ``2 u`` costs digits of ``phi`` where it is tiny, not of
    the field ``phi q / (4 pi eps0 rho^2)``)."""
    uu = np.asarray(u, dtype=np.float64)
    flat = uu.ravel()
    s3, _ = _sums(flat)
    return (1.0 - 2.0 * flat + flat**3 * s3).reshape(uu.shape)


def phi_derivative(u: npt.ArrayLike) -> Any:
    """``d phi / du = -2 + 3 u^2 s3 - 3 u^4 s5`` (``s3' = -3 u s5``)."""
    uu = np.asarray(u, dtype=np.float64)
    flat = uu.ravel()
    s3, s5 = _sums(flat)
    return (-2.0 + 3.0 * flat**2 * s3 - 3.0 * flat**4 * s5).reshape(uu.shape)


@lru_cache(maxsize=16)
def reach_u(tol: float) -> float:
    """Smallest ``u`` beyond which ``phi(u) / (2 u) <= tol``: there the screened term of (R3)
    is below ``tol`` of the line's own field at that distance (``q phi / (4 pi eps0 rho^2)``
    against ``lambda / (2 pi eps0 rho)``). About 1.8 for 1e-4, 2.6 for 1e-6."""
    if not 0.0 < tol < 1.0:
        raise ValueError(f"tol must satisfy 0 < tol < 1, got {tol!r}")
    u = np.linspace(0.05, PHI_TABLE_U_MAX, 4000)
    ratio = np.abs(phi(u)) / (2.0 * u)
    above = np.nonzero(ratio > tol)[0]
    if above.size == 0:
        return float(u[0])
    last = int(above[-1])
    if last + 1 >= u.size:
        raise ValueError(f"tol {tol!r} needs a reach beyond u = {PHI_TABLE_U_MAX}")
    return float(u[last + 1])


@lru_cache(maxsize=4)
def phi_table(n_intervals: int = PHI_TABLE_INTERVALS, u_max: float = PHI_TABLE_U_MAX) -> FloatArray:
    """Cubic Hermite pieces of ``phi`` on ``[0, u_max]``: ``(n_intervals, 4)`` coefficients
    ``c0..c3`` of ``phi(u) = c0 + t (c1 + t (c2 + t c3))``, ``t = u / du - i`` on interval
    ``i`` (``du = u_max / n_intervals``); values and slopes exact at the nodes. The error of
    the interpolant is below ``du^4 max|phi''''| / 384`` (3e-11 for the defaults)."""
    du = u_max / n_intervals
    nodes = np.arange(n_intervals + 1) * du
    v = phi(nodes)
    s = phi_derivative(nodes) * du
    v0, v1, s0, s1 = v[:-1], v[1:], s[:-1], s[1:]
    c0 = v0
    c1 = s0
    c2 = 3.0 * (v1 - v0) - 2.0 * s0 - s1
    c3 = 2.0 * (v0 - v1) + s0 + s1
    return np.stack([c0, c1, c2, c3], axis=1)


def eval_phi_table(u: npt.ArrayLike, table: FloatArray, u_max: float = PHI_TABLE_U_MAX) -> Any:
    """The table's interpolant at ``u`` (0 beyond ``u_max``): the numpy twin of the kernel's
    evaluation, for tests."""
    uu = np.asarray(u, dtype=np.float64)
    n = table.shape[0]
    x = uu / (u_max / n)
    i = np.clip(np.floor(x).astype(np.int64), 0, n - 1)
    t = x - i
    c = table[i]
    val = c[..., 0] + t * (c[..., 1] + t * (c[..., 2] + t * c[..., 3]))
    return np.where(uu < u_max, val, 0.0)
