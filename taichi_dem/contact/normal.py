"""Normal elastic part of the Voigt contact (Eqs. 8, 11, 26-28).

The elastic normal force e_n is incremental (Eq. 8, 11): e_n <- e_n + K_n du_n, with K_n at the
mid-step overlap (second-order accurate); a contact starts from the force at its first overlap
(the part of the step in which the surfaces actually touched), because Eq. 26 gives K_n = 0 at
F = 0 and an incremental contact would otherwise never start. The contact is released (Eq. 18)
when e_n falls to zero.

- ``hertz``: tangent stiffness K_n = 2 E* sqrt(R* delta), which is Eq. 26 with Eq. 27-28
  (A = 2 (3/4)^(1/3)) written in the overlap; start force (4/3) E* sqrt(R*) delta^1.5.
- ``linear``: constant K_n = contact.linear_stiffness; start force K_n delta.
"""

import math
from typing import Any

import taichi as ti

from ..materials import effective_modulus
from .base import MaterialPair, SubModel


@ti.data_oriented
class HertzNormal(SubModel):
    """Hertz tangent stiffness K_n = 2 E* sqrt(R* delta), E* of Eq. 28 per material pair."""

    role = "normal"
    name = "hertz"
    history = ("e_n",)
    pair_columns = ("e_star",)

    def pair_values(self, pair: MaterialPair) -> dict[str, float]:
        a, b = pair.first, pair.second
        return {
            "e_star": effective_modulus(
                a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio
            )
        }

    def stiffness_at(self, columns: dict[str, float], r_star: float, delta: float) -> float:
        """K_n (N/m) at overlap delta (host side, for the stability limit)."""
        return 2.0 * columns["e_star"] * math.sqrt(r_star * delta)

    @ti.func
    def stiffness(self, d: ti.template(), g, delta):
        """K_n = 2 E* sqrt(R* delta) in N/m (Eqs. 26-28)."""
        e_star = d.tab[g.row + ti.static(self.L.c_e_star)]
        return 2.0 * e_star * ti.sqrt(g.r_star * ti.max(delta, 0.0))

    @ti.func
    def start(self, d: ti.template(), g, kn):
        """Elastic force at the first overlap: (4/3) E* sqrt(R*) delta^1.5 = (2/3) delta K_n,
        N (kn: K_n at this overlap)."""
        return (2.0 / 3.0) * g.delta * kn

    @ti.func
    def increment(self, d: ti.template(), g, e_n):
        """Eq. 8: e_n + K_n(delta - du_n / 2) du_n (mid-step stiffness), evaluated as
        e_n + sqrt(R* (delta - du_n / 2)) (2 E* du_n): the factor 2 E* du_n does not wait for
        the square root, which ends the contact's longest chain of dependent operations."""
        e_star = d.tab[g.row + ti.static(self.L.c_e_star)]
        d_mid = g.delta - g.vn * (0.5 * g.dt)  # du_n = vn dt, Eq. 6
        return e_n + ti.sqrt(g.r_star * ti.max(d_mid, 0.0)) * ((2.0 * e_star) * (g.vn * g.dt))


@ti.data_oriented
class LinearNormal(SubModel):
    """Constant normal stiffness K_n = contact.linear_stiffness (N/m)."""

    role = "normal"
    name = "linear"
    history = ("e_n",)
    params = ("k_linear",)

    def param_values(self, scene: Any) -> dict[str, float]:
        return {"k_linear": float(scene.contact.linear_stiffness)}

    def stiffness_at(self, columns: dict[str, float], r_star: float, delta: float) -> float:
        return float(columns["k_linear"])

    @ti.func
    def stiffness(self, d: ti.template(), g, delta):
        """K_n in N/m (constant)."""
        return d.prm[ti.static(self.L.p_k_linear)] + 0.0 * delta

    @ti.func
    def start(self, d: ti.template(), g, kn):
        """K_n delta at the first overlap, N (kn: the constant K_n)."""
        return kn * g.delta

    @ti.func
    def increment(self, d: ti.template(), g, e_n):
        """Eq. 8: e_n + K_n du_n."""
        return e_n + d.prm[ti.static(self.L.p_k_linear)] * (g.vn * g.dt)
