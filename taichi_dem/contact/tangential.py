"""Tangential spring-dashpot with Coulomb slider (Eqs. 13-19, 29).

The elastic tangential force is incremental (Eqs. 13, 16): e_s <- e_s + K_s du_s; the dashpot
gives d_s = eta_s du_s / dt (Eqs. 14, 17) with eta_s = 2 zeta sqrt(m* K_s) = eta_n sqrt(K_s/K_n);
the slider caps |e_s| at mu e_n and then carries no dashpot force (Eq. 19). K_s is a constant
ratio of K_n per material pair:

- ``paper``: K_s = (G/E) K_n (Eq. 29); the mean G/E of two particle materials, the particle's
  own for a wall contact (G/E = 1 / (2 (1 + nu))).
- ``mindlin``: K_t = 8 G* sqrt(R* delta) (Mindlin 1949, no-slip), i.e. K_t / K_n = 4 G* / E* with
  1/G* = (2 - nu_i)/G_i + (2 - nu_j)/G_j (the wall's material for a wall); needs normal: hertz.
"""

import math
from typing import Any

import taichi as ti

from ..config import SceneError
from ..materials import effective_modulus
from .base import MaterialPair, SubModel


def _g_over_e(m: Any) -> float:
    return 1.0 / (2.0 * (1.0 + m.poisson_ratio))


@ti.data_oriented
class PaperTangential(SubModel):
    """K_s = (G/E) K_n (Eq. 29) with the Coulomb slider of Eq. 19."""

    role = "tangential"
    name = "paper"
    history = ("e_s",)
    pair_columns = ("ks_ratio", "ks_sqrt", "mu")

    def ratio(self, pair: MaterialPair) -> float:
        """K_s / K_n for one material pair."""
        if pair.wall:
            return _g_over_e(pair.first)
        return 0.5 * (_g_over_e(pair.first) + _g_over_e(pair.second))

    def pair_values(self, pair: MaterialPair) -> dict[str, float]:
        r = self.ratio(pair)
        return {"ks_ratio": r, "ks_sqrt": math.sqrt(r), "mu": pair.mu}

    @ti.func
    def update(self, d: ti.template(), g, h, kn, eta_n, e_n):
        """Eqs. 13-19: returns the history with the new e_s and the tangential force f_s, N."""
        ratio = d.tab[g.row + ti.static(self.L.c_ks_ratio)]
        ks_sqrt = d.tab[g.row + ti.static(self.L.c_ks_sqrt)]
        mu = d.tab[g.row + ti.static(self.L.c_mu)]
        # the factors that do not depend on K_n first (they do not wait for its square root)
        e_s = h[ti.static(self.L.h_e_s)] + kn * (ratio * (g.vs * g.dt))  # Eqs. 7, 13, 16, 29
        d_s = eta_n * (ks_sqrt * g.vs)  # Eqs. 14, 17 (du_s / dt = vs)
        cap = mu * e_n
        if ti.abs(e_s) >= cap:
            # Eq. 19: slip; the slider carries mu e_n and the dashpot nothing
            e_s = ti.math.sign(e_s) * cap
            d_s = 0.0 * d_s
        h[ti.static(self.L.h_e_s)] = e_s
        return h, e_s + d_s  # Eq. 15


@ti.data_oriented
class MindlinTangential(PaperTangential):
    """K_t = 8 G* sqrt(R* delta) (Mindlin no-slip) with the Coulomb slider of Eq. 19."""

    name = "mindlin"

    def ratio(self, pair: MaterialPair) -> float:
        a, b = pair.first, pair.second
        inv_g = (2.0 - a.poisson_ratio) / a.shear_modulus
        inv_g += (2.0 - b.poisson_ratio) / b.shear_modulus
        e_star = effective_modulus(
            a.youngs_modulus, a.poisson_ratio, b.youngs_modulus, b.poisson_ratio
        )
        return 4.0 / inv_g / e_star

    def check(self, scene: Any) -> None:
        if scene.contact.normal != "hertz":
            raise SceneError(
                "contact.tangential.stiffness",
                f"got 'mindlin' with contact.normal = {scene.contact.normal!r}; Mindlin's "
                "K_t = 8 G* sqrt(R* delta) needs normal: hertz (or use stiffness: paper)",
            )
