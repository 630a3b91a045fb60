"""Bytes of memory traffic per particle-step of a bed step, estimated from the arrays it streams.

The estimate follows the two particle loops of a step in ``taichi_dem/engine.py``
(``pair_pass`` and ``integrate``, the same in both layouts) and counts, per particle, every
array element the loop reads (once) or reads and writes (twice), with the element sizes of the
run's precision taken from the Simulation's own ndarrays:

- pair loop: ``kin`` (x, y, vx, vy, omega and the force sums) read and written, ``prop``
  (radius, mass, 1/m, 1/J) read, ``nbc`` read, ``org`` read (float32 local frames only); per
  listed pair slot: ``nb`` read, ``nbh`` (the contact history) read and written;
- integration loop: ``kin`` read and written (the sums cleared), ``prop`` read, ``xref``
  read (the fused layout skips it in the steps right after a table build, so this is an upper
  bound there), ``wlc`` read, ``org`` read (float32: walls see absolute positions).

``qmat`` (charge, material) is not counted: only electric forces and scenes of several
particle materials read it.

The partner's ``kin`` and ``prop`` are taken as cache hits (neighbours are near in
index order after the sort by cell), the wall slots of the few particles touching a wall and
the table rebuilds are left out, and so are write-allocate reads. It is the traffic a step
cannot avoid if every array streams once through memory per loop, so rate x bytes is a lower
bound of the traffic achieved.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def element_bytes(a: Any) -> int:
    """Bytes of one element of a Taichi ndarray (vector elements: all components)."""
    comps = getattr(a, "n", 1) if hasattr(a, "n") else 1
    wide = str(a.dtype) in ("f64", "i64", "u64")
    return int(comps) * (8 if wide else 4)


def listed_pairs_per_particle(sim: Any) -> float:
    """Mean listed pair slots per particle in the current table (the pair loop's trip count)."""
    cnt = sim.st.nbc.to_numpy()
    n = sim.n
    # nbc holds two layers of n counts; the current one is the layer the last build wrote
    layers = cnt.reshape(2, n)
    return float(max(layers[0].mean(), layers[1].mean()))


def bytes_per_particle_step(sim: Any) -> dict[str, float]:
    """The estimate of this module's docstring for sim: pair loop, integration loop, total."""
    s, m = sim.st, sim.model.dev
    e = {k: element_bytes(a) for k, a in {**s.arrays, **m}.items()}
    local = bool(sim.model.comps.partition.local)
    org = e["org"] if local else 0
    slots = listed_pairs_per_particle(sim)
    per_slot = e["nb"] + 2 * e["nbh"]
    pair = 2 * e["kin"] + e["prop"] + e["nbc"] + org + slots * per_slot
    integ = 2 * e["kin"] + e["prop"] + e["xref"] + e["wlc"] + org
    return {
        "pair_loop": float(pair),
        "integration_loop": float(integ),
        "total": float(pair + integ),
        "listed_pairs_per_particle": slots,
        "bytes_per_listed_slot": float(per_slot),
    }


def ceiling(bytes_per_ps: float, copy_gbs: float) -> float:
    """Particle-steps/s at which bytes_per_ps of traffic fills the one-thread copy rate:
    copy_gbs is bytes copied per second, i.e. 2 x copy_gbs of traffic (read + write)."""
    return 2.0 * copy_gbs * 1e9 / bytes_per_ps if bytes_per_ps > 0 else float(np.inf)
