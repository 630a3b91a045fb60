"""Independent finite-difference Poisson solve of line charges between grounded plates.

Used only by the tests as a reference for ``taichi_dem.strip_field``.  The strip
``0 <= y <= h``, periodic in ``x`` with period ``P``, is covered by the nodes
``x_i = i P / n_x`` (``i = 0 .. n_x - 1``) and ``y_j = j h / n_y`` (``j = 0 .. n_y``); the 5-point
Laplacian with ``phi = 0`` on ``j = 0`` and ``j = n_y`` (both plates grounded) and periodic
wrap in ``x`` is solved for ``-lap_h phi = rho / eps0`` with scipy's sparse LU.

Each line charge ``lambda`` [C/m] is spread over the nodes within ``s`` of it with the radial
weight ``w(r) = (1 - r^2 / s^2)^4`` (C^3 at ``r = s``), normalised so that the node sum of
``rho dx dy`` is exactly ``lambda``.  Outside the support the potential of a radially symmetric
charge inside the strip equals that of the line charge (mean-value property of the harmonic
Green's function), so away from the supports the FD solution converges to the closed form at
the scheme's order ``O(dx^2)``.  Fields are central differences at the nodes (also
``O(dx^2)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

EPS0 = 8.8541878128e-12


@dataclass
class GridSolution:
    """Potential [V] and field [V/m] on the nodes, arrays of shape ``(n_y + 1, n_x)``."""

    x: np.ndarray
    y: np.ndarray
    phi: np.ndarray
    ex: np.ndarray
    ey: np.ndarray

    def at_nodes(self, ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(phi, E)`` at node indices (``E`` with shape ``(n, 2)``)."""
        e = np.stack([self.ex[iy, ix], self.ey[iy, ix]], axis=1)
        return self.phi[iy, ix], e


def _second_difference(n: int, step: float, periodic: bool) -> sp.csr_matrix:
    main = np.full(n, 2.0)
    off = np.full(n - 1, -1.0)
    m = sp.diags([off, main, off], [-1, 0, 1], shape=(n, n), format="lil")
    if periodic:
        m[0, n - 1] = -1.0
        m[n - 1, 0] = -1.0
    return (m / step**2).tocsr()


def charge_density(
    xy: np.ndarray, lam: np.ndarray, period: float, h: float, nx: int, ny: int, s: float
) -> np.ndarray:
    """``rho`` [C/m^3 per unit depth, i.e. C/m^2] on the nodes, shape ``(n_y + 1, n_x)``."""
    dx, dy = period / nx, h / ny
    x = np.arange(nx) * dx
    y = np.arange(ny + 1) * dy
    rho = np.zeros((ny + 1, nx))
    for (xc, yc), q in zip(xy, lam):
        ddx = x - xc
        ddx -= period * np.round(ddx / period)
        r2 = ddx[None, :] ** 2 + (y[:, None] - yc) ** 2
        w = np.where(r2 < s * s, (1.0 - r2 / (s * s)) ** 4, 0.0)
        rho += q * w / (w.sum() * dx * dy)
    return rho


def solve(
    xy: np.ndarray, lam: np.ndarray, period: float, h: float, nx: int, ny: int, s: float
) -> GridSolution:
    """Solve ``-lap phi = rho / eps0`` on the ``n_x x (n_y + 1)`` node grid (see module doc)."""
    if np.any(xy[:, 1] - s <= 0.0) or np.any(xy[:, 1] + s >= h):
        raise ValueError("every smoothed charge must lie inside the strip: s < y < h - s")
    dx, dy = period / nx, h / ny
    rho = charge_density(xy, lam, period, h, nx, ny, s)
    lx = _second_difference(nx, dx, periodic=True)
    ly = _second_difference(ny - 1, dy, periodic=False)
    a = sp.kron(sp.identity(ny - 1), lx) + sp.kron(ly, sp.identity(nx))
    rhs = rho[1:ny].ravel() / EPS0
    phi = np.zeros((ny + 1, nx))
    phi[1:ny] = spla.spsolve(a.tocsc(), rhs).reshape(ny - 1, nx)
    ex = -(np.roll(phi, -1, axis=1) - np.roll(phi, 1, axis=1)) / (2.0 * dx)
    ey = np.zeros_like(phi)
    ey[1:ny] = -(phi[2:] - phi[:-2]) / (2.0 * dy)
    return GridSolution(np.arange(nx) * dx, np.arange(ny + 1) * dy, phi, ex, ey)


def solve_layered(
    xy: np.ndarray,
    lam: np.ndarray,
    period: float,
    h: float,
    d: float,
    kappa: float,
    nx: int,
    ny: int,
    s: float,
    sigma_surface: np.ndarray | None = None,
    v_roll: float = 0.0,
) -> GridSolution:
    """Solve ``-div(eps_r grad phi) = rho / eps0`` with a dielectric layer, independently of
    the code under test: grounded substrate ``phi = 0`` at ``y = -d``, layer ``-d < y < 0``
    of relative permittivity ``kappa``, air ``0 < y < h``, the roll at ``y = h`` held at
    ``v_roll``; periodic in ``x``. Nodes ``x_i = i P / n_x``, ``y_j = -d + j dy`` with
    ``dy = h / ny`` (``d`` must be a whole number of ``dy``, so ``y = 0`` is a node row).

    Finite volumes: each vertical face lies wholly in one medium (its permittivity); the
    x-coefficient of a node is the mean of its cell's two halves (``(1 + kappa) / 2`` on the
    interface row), which is second order for an interface on a grid line. Line charges
    ``lam`` [C/m] at ``xy`` (in the air) are smoothed as in :func:`solve`;
    ``sigma_surface`` [C/m^2], one value per ``x_i``, is a surface charge on ``y = 0`` (a
    node source ``sigma / dy``). Returns the solution on the air rows ``y = 0 .. h``
    (``GridSolution.y[0] = 0``), fields by central differences (one-sided from above on the
    OPC row)."""
    dx, dy = period / nx, h / ny
    nd = int(round(d / dy))
    if abs(nd * dy - d) > 1e-9 * dy:
        raise ValueError("d must be a whole number of dy = h / ny")
    if np.any(xy[:, 1] - s <= 0.0) or np.any(xy[:, 1] + s >= h):
        raise ValueError("every smoothed charge must lie inside the air gap: s < y < h - s")
    nrow = nd + ny + 1  # rows j = 0 (substrate) .. nd + ny (roll)
    y = -d + np.arange(nrow) * dy
    rho = np.zeros((nrow, nx))
    rho[nd:] = charge_density(xy, lam, period, h, nx, ny, s)
    if sigma_surface is not None:
        rho[nd] += np.asarray(sigma_surface, dtype=np.float64) / dy
    eps_face = np.where(0.5 * (y[1:] + y[:-1]) < 0.0, kappa, 1.0)  # between rows j, j+1
    eps_node = np.where(y < 0.0, kappa, 1.0)
    eps_node[nd] = 0.5 * (1.0 + kappa)
    n_in = nrow - 2  # unknown rows 1 .. nrow-2
    main, rows, cols, vals = [], [], [], []
    idx = np.arange(n_in * nx).reshape(n_in, nx)
    rhs = rho[1:-1].ravel() / EPS0
    for jj in range(n_in):
        j = jj + 1
        ex = eps_node[j] / dx**2
        up, dn = eps_face[j] / dy**2, eps_face[j - 1] / dy**2
        r = idx[jj]
        rows += [r, r, r]
        cols += [r, np.roll(r, -1), np.roll(r, 1)]
        vals += [np.full(nx, 2 * ex + up + dn), np.full(nx, -ex), np.full(nx, -ex)]
        if jj + 1 < n_in:
            rows.append(r)
            cols.append(idx[jj + 1])
            vals.append(np.full(nx, -up))
        else:
            rhs[r] += up * v_roll
        if jj > 0:
            rows.append(r)
            cols.append(idx[jj - 1])
            vals.append(np.full(nx, -dn))
    del main
    a = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n_in * nx, n_in * nx),
    )
    phi = np.zeros((nrow, nx))
    phi[-1] = v_roll
    phi[1:-1] = spla.spsolve(a.tocsc(), rhs).reshape(n_in, nx)
    air = phi[nd:]
    ex_ = -(np.roll(air, -1, axis=1) - np.roll(air, 1, axis=1)) / (2.0 * dx)
    ey_ = np.zeros_like(air)
    ey_[1:-1] = -(air[2:] - air[:-2]) / (2.0 * dy)
    ey_[0] = -(-3.0 * air[0] + 4.0 * air[1] - air[2]) / (2.0 * dy)
    return GridSolution(np.arange(nx) * dx, y[nd:], air, ex_, ey_)
