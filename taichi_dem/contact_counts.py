"""Contact counts of a state, from the contact tables' explicit active flags: contacts (pairs,
walls), each particle's coordination number and its largest overlap relative to the smaller
radius (``Simulation.diagnostics``, the contact counts of ``Simulation.state``)."""

from typing import Any

import taichi as ti

from . import walls as W
from .arrays import N_KIN, N_PROP, Bundle


def contact_counts_kernel(c: Any) -> Any:
    """The counting kernel of a structure's components c (taichi_dem.model.Components)."""
    part, L, has_walls = c.partition, c.ns, c.structure.has_walls
    nd = ti.types.ndarray

    def vec(n: int, dtype: Any = c.real) -> Any:
        return nd(dtype=ti.types.vector(n, dtype), ndim=1)

    KIN, PROP, W4, WI, IV2, H1 = (
        vec(N_KIN), vec(N_PROP), vec(4), vec(4, ti.i32), vec(2, ti.i32), vec(c.n_slots)
    )  # fmt: skip
    R1, I1 = nd(dtype=c.real, ndim=1), nd(dtype=ti.i32, ndim=1)

    @ti.func
    def diag_body(
        d: ti.template(), coord: ti.template(), counts: ti.template(), worst: ti.template()
    ):
        """Atomics only outside inner loops (they lose iterations inside loops on the
        software Vulkan device of CI)."""
        for k in range(3):
            counts[k] = 0
        for i in range(d.iprm[ti.static(L.i_n)]):
            cap = d.iprm[ti.static(L.i_cap_pairs)]
            wcap = d.iprm[ti.static(L.i_cap_walls)]
            ri = d.prop[i][0]
            xi = part.pos(d, i)
            npair = 0
            nwall = 0
            wmax = 0.0 * ri
            for k in range(d.nbc[i]):
                slot = part.slot(d, cap, 0, i, k)
                if d.nbh[slot][0] != 0.0:
                    j = d.nb[slot]
                    rj = d.prop[j][0]
                    dv = part.sep(d, i, xi, j, part.pos(d, j))
                    npair += 1
                    wmax = ti.max(wmax, (ri + rj - dv.norm()) / ti.min(ri, rj))
            if ti.static(has_walls):
                for m in range(d.wlc[i]):
                    wslot = part.slot(d, wcap, 0, i, m)
                    if d.wlh[wslot][0] != 0.0:
                        kw = d.wl[wslot]
                        kind, a, b = part.wall_in_frame(d, i, kw)
                        gap, _n = W.wall_gap(kind, a, b, xi)
                        nwall += 1
                        wmax = ti.max(wmax, (ri - gap) / ri)
            coord[i] = npair + nwall
            worst[i] = wmax
            ti.atomic_add(counts[0], npair)
            ti.atomic_add(counts[1], nwall)
        for slot in range(d.iprm[ti.static(L.i_n)] * d.iprm[ti.static(L.i_cap_pairs)]):
            n = d.iprm[ti.static(L.i_n)]
            i = slot % n  # slot-major (Partition.slot): slot = k n + i in layer 0
            if slot // n < d.nbc[i]:
                if d.nbh[slot][0] != 0.0:
                    ti.atomic_add(coord[d.nb[slot]], 1)

    @ti.kernel
    def diagnostics(
        kin: KIN, org: IV2, nbc: I1, nb: I1, nbh: H1, wlc: I1, wl: I1, wlh: H1, prop: PROP,
        wall_geom: W4, wall_info: WI, prm: R1, iprm: I1, coord: I1, counts: I1, worst: R1,
    ):  # fmt: skip
        """Contacts (pairs, walls), coordination and largest overlap / radius per particle."""
        diag_body(
            Bundle(
                c.real,
                kin=kin, org=org, nbc=nbc, nb=nb, nbh=nbh, wlc=wlc, wl=wl, wlh=wlh, prop=prop,
                wall_geom=wall_geom, wall_info=wall_info, prm=prm, iprm=iprm,
            ),
            coord,
            counts,
            worst,
        )  # fmt: skip

    return diagnostics
