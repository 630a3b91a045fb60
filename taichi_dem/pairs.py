"""The pair pass: each particle's listed partners through the contact model (Eqs. 3-22).

For particle i, the pass walks its half list (partners j > i, :mod:`taichi_dem.partition`),
tests each pair for contact (Eq. 3), lets the contact model step a touching pair's history
and return its force and torques, and adds them to both particles' sums (``kin[.][FX:TQ+1]``,
:mod:`taichi_dem.arrays`); a listed pair that does not touch gets the released slot vector (a
plain store: an inactive slot holds zeros, so this is also right for a pair that was never
active, and a store does not wait for a load that may miss the cache).

Writing partner j's sums is race-free only where no other thread writes j's at the same
time: the fused layout walks particles in index order on one thread, the parallel layouts
run tiles of one colour at a time (tiles of a colour share no partner; see
:meth:`taichi_dem.partition.Partition.pair_tile`).
"""

from typing import Any

import taichi as ti

from .arrays import FX, FY, TQ


@ti.data_oriented
class PairContacts:
    """The pair table walked through a contact model (law) with the partition's geometry."""

    def __init__(self, law: Any, part: Any) -> None:
        self.law = law
        self.part = part

    def bind(self, ns: Any) -> None:
        self.L = ns

    @ti.func
    def particle(self, d: ti.template(), i):
        """Voigt contacts of particle i with its listed j > i (Eqs. 3-22)."""
        cap = d.iprm[ti.static(self.L.i_cap_pairs)]
        ki, pi = d.kin[i], d.prop[i]
        xi = ti.Vector([ki[0], ki[1]])
        ri = pi[0]
        mat_i = self.law.material(d, i)
        fi = ti.Vector([0.0, 0.0])
        ti_ = 0.0 * ri
        for k in range(d.nbc[i]):
            slot = self.part.slot(d, cap, 0, i, k)
            j = d.nb[slot]
            # the partner's position and radius first, the rest for touching pairs only
            dvec = self.part.sep(d, i, xi, j, ti.Vector([d.kin[j][0], d.kin[j][1]]))
            dist = dvec.norm()
            delta = self.law.pair_overlap(ri, d.prop[j][0], dist)
            if delta > 0.0:
                kj, pj = d.kin[j], d.prop[j]
                h, f, ti_, t_j = self.law.pair(
                    d, d.nbh[slot], i, j, dvec, dist, delta, ki, pi, kj, pj, mat_i, ti_
                )
                d.nbh[slot] = h
                fi += f
                d.kin[j][ti.static(FX)] = kj[ti.static(FX)] - f[0]
                d.kin[j][ti.static(FY)] = kj[ti.static(FY)] - f[1]
                d.kin[j][ti.static(TQ)] = kj[ti.static(TQ)] + t_j
            else:  # apart: released if it was active (Eq. 18)
                d.nbh[slot] = self.law.released()
        # no partner of this pass is i itself, so kin[i]'s sums are still those read above
        d.kin[i][ti.static(FX)] = ki[ti.static(FX)] + fi[0]
        d.kin[i][ti.static(FY)] = ki[ti.static(FY)] + fi[1]
        d.kin[i][ti.static(TQ)] = ki[ti.static(TQ)] + ti_
