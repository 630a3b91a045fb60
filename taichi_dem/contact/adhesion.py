"""Adhesion: a constant attractive normal force while a contact is active (beyond the paper).

DMT (Derjaguin, Muller & Toporov 1975): surfaces with work of adhesion w (J/m^2) pull each
other with F_ad = 2 pi w R* while in contact (R* = r for a particle on a flat wall); the
elastic law is unchanged, so at zero load the contact rests at the overlap where the elastic
force e_n(delta) equals F_ad, and a pull P away from the contact is resisted while P < F_ad
(the contact rests at e_n = F_ad - P); above it the surfaces separate. ``pull_off_force``
gives F_ad directly (N, the same for every contact), ``work_of_adhesion`` the DMT form; both
are runtime values. The contact law subtracts F_ad from the normal force only while the
contact is active (e_n > 0), so a contact is still released at e_n <= 0 (Eq. 18) and
surfaces that do not overlap do not attract (no long-range part).

Measured adhesion of 7 um silica-coated toner is about 250 nN (DeJesus, Rimai, Stelter,
Tombs, Weiss, J. Imaging Sci. Technol. 52 (2008) 010503): w = 250 nN / (2 pi 3.5 um) =
0.011 J/m^2 for a toner on a flat; at such values no field of the development gap (tens of
nN on a toner) detaches toner (docs/physics/space_charge.md).
"""

import math
from typing import Any

import taichi as ti

from .base import SubModel


@ti.data_oriented
class DMTAdhesion(SubModel):
    """F_ad = pull_off_force + 2 pi w R* in N while the contact is active."""

    role = "adhesion"
    name = "dmt"
    params = ("adh_force", "adh_two_pi_w")

    def param_values(self, scene: Any) -> dict[str, float]:
        a = scene.contact.adhesion
        return {
            "adh_force": float(a.pull_off_force or 0.0),
            "adh_two_pi_w": 2.0 * math.pi * float(a.work_of_adhesion or 0.0),
        }

    @ti.func
    def pull_off(self, d: ti.template(), g):
        """F_ad in N (positive: pulls the surfaces together)."""
        return (
            d.prm[ti.static(self.L.p_adh_force)]
            + d.prm[ti.static(self.L.p_adh_two_pi_w)] * g.r_star
        )


def pull_off_force(scene: Any, r_star: float) -> float:
    """F_ad (N) of a contact of effective radius r_star (m) under scene.contact.adhesion."""
    a = scene.contact.adhesion
    return (
        float(a.pull_off_force or 0.0) + 2.0 * math.pi * float(a.work_of_adhesion or 0.0) * r_star
    )
