"""Contact counts of a state, from the contact tables' explicit active flags: contacts (pairs,
walls), each particle's coordination number and its largest overlap relative to the smaller
radius (``Simulation.diagnostics``, the contact counts of ``Simulation.state``)."""

from typing import Any

import taichi as ti

from . import walls as W
from .kernels import make_kernel

#: the arrays the counting kernel reads (kernels.ARRAYS names, in its argument order)
COUNT_ARRAYS = (
    "kin", "org", "nbc", "nb", "nbh", "wlc", "wl", "wlh", "prop", "wall_geom", "wall_info",
    "prm", "iprm",
)  # fmt: skip


def contact_counts_kernel(c: Any) -> Any:
    """The counting kernel of a structure's components c (taichi_dem.model.Components):
    ``kernel(*arrays, coord, counts, worst)`` with the arrays of COUNT_ARRAYS."""
    part, L, has_walls = c.partition, c.ns, c.structure.has_walls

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

    I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
    R1 = ti.types.ndarray(dtype=c.real, ndim=1)
    return make_kernel(
        "contact_counts", diag_body, c.real, c.n_slots, arrays=COUNT_ARRAYS,
        extra={"coord": I1, "counts": I1, "worst": R1},
        doc="Contacts (pairs, walls), coordination and largest overlap / radius per particle.",
    )  # fmt: skip
