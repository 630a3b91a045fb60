"""Rolling resistance: an elastic-plastic spring-dashpot torque (beyond the paper).

The model of Iwashita & Oda (1998) as written by Ai et al. (Powder Technol. 206, 2011,
"type C"): the relative rotation of the pair, d theta = (omega_i - omega_j) dt (omega_i dt on
a wall), loads a rotational spring, m_r <- m_r - k_r d theta with k_r = 2.25 mu_r^2 R*^2 K_n,
capped at the fully mobilised torque |m_r| <= mu_r R* e_n (m_r is carried as history); below
the cap a dashpot adds -eta_r d theta / dt with eta_r = 2 zeta_r sqrt(I_r k_r), the rolling
inertia 1/I_r = 1/(J_i + m_i r_i^2) + 1/(J_j + m_j r_j^2) (J_i + m_i r_i^2 on a wall). A sphere
rolling on a floor then decelerates at (5/7) mu_r g and stops; a bed at rest keeps no
rolling particle. The rolling mode adds no stability limit: omega_r^2 = k_r / I_r is below
1.6 mu_r^2 K_n / m, far under the normal mode's K_n / m.
"""

import math
from typing import Any

import taichi as ti

from .base import MaterialPair, SubModel


@ti.data_oriented
class ElasticPlasticRolling(SubModel):
    """Torque m_r (N m) on the first body, capped at mu_r R* e_n; contact.rolling options."""

    role = "rolling"
    name = "epsd"
    history = ("m_r",)
    pair_columns = ("mu_r",)
    params = ("zeta_r",)

    def pair_values(self, pair: MaterialPair) -> dict[str, float]:
        return {"mu_r": float(pair.scene.contact.rolling.coefficient)}

    def param_values(self, scene: Any) -> dict[str, float]:
        return {"zeta_r": float(scene.contact.rolling.damping_ratio)}

    @ti.func
    def inertia(self, d: ti.template(), i):
        """J_i + m_i r_i^2 in kg m^2 (rotation about the contact point)."""
        p = d.prop[i]
        return 1.0 / p[3] + p[1] * p[0] * p[0]

    @ti.func
    def update(self, d: ti.template(), g, h, kn, e_n):
        """Returns the history with the new m_r and the torque on the first body, N m."""
        mu_r = d.tab[g.row + ti.static(self.L.c_mu_r)]
        k_r = 2.25 * mu_r * mu_r * g.r_star * g.r_star * kn
        m_r = h[ti.static(self.L.h_m_r)] - k_r * (g.wr * g.dt)
        cap = mu_r * g.r_star * e_n
        torque = 0.0 * m_r
        if ti.abs(m_r) >= cap:
            m_r = ti.math.sign(m_r) * cap  # fully mobilised: no dashpot
            torque = m_r
        else:
            inv_i = 1.0 / self.inertia(d, g.i)
            if g.kind == 0:
                inv_i += 1.0 / self.inertia(d, g.j)
            eta = 2.0 * d.prm[ti.static(self.L.p_zeta_r)] * ti.sqrt(k_r / inv_i)
            torque = m_r - eta * g.wr  # d theta / dt = wr
        h[ti.static(self.L.h_m_r)] = m_r
        return h, torque


def stopping_distance(v0: float, mu_r: float, g: float) -> float:
    """Distance (m) a sphere rolling at v0 on a floor travels under a constant rolling torque
    mu_r R m g: it decelerates at (5/7) mu_r g (J = 2/5 m R^2), s = 7 v0^2 / (10 mu_r g)."""
    return 7.0 * v0 * v0 / (10.0 * mu_r * g) if mu_r > 0 else math.inf
