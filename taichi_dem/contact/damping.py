"""Viscous dashpots of the Voigt contact (Eqs. 9, 14, 30-31).

eta = 2 zeta sqrt(m* K) in N s/m, with m* the reduced mass (the particle's mass for a wall) and K
the current stiffness of the mode. ``critical`` is the paper's zeta = 1 (Eqs. 30-31);
``restitution`` chooses zeta so that a head-on impact rebounds with contact.restitution (the
closed form for linear springs; for Hertz contacts the numerically inverted e(zeta) of this
Tsuji-type dashpot, which does not depend on the impact speed). zeta is a runtime value.
"""

from typing import Any

import taichi as ti

from ..stability import hertz_zeta_from_restitution, linear_zeta_from_restitution
from .base import SubModel


def damping_ratio(scene: Any) -> float:
    """zeta of the dashpots: 1 for 'critical', from e for 'restitution', 0 for 'none'."""
    c = scene.contact
    if c.damping == "critical":
        return 1.0
    if c.damping == "none":
        return 0.0
    assert c.restitution is not None
    if c.normal == "linear":
        return linear_zeta_from_restitution(c.restitution)
    return hertz_zeta_from_restitution(c.restitution)


@ti.data_oriented
class ViscousDamping(SubModel):
    """eta = 2 zeta sqrt(m* K) (Eqs. 30-31 with zeta = 1 for critical damping)."""

    role = "damping"
    name = "viscous"
    params = ("two_zeta",)

    def param_values(self, scene: Any) -> dict[str, float]:
        return {"two_zeta": 2.0 * damping_ratio(scene)}

    @ti.func
    def eta(self, d: ti.template(), g, k):
        """Dashpot coefficient of a mode of stiffness k (N/m), in N s/m: sqrt(4 zeta^2 m* k)
        (one multiplication fewer after k than 2 zeta sqrt(m* k); the same bits for zeta 1)."""
        two_zeta = d.prm[ti.static(self.L.p_two_zeta)]
        return ti.sqrt((two_zeta * two_zeta * g.m_star) * k)
