"""Development result of a toner scene: where each toner is at the end of the run.

A toner is *on the OPC* when it touches the OPC wall (the wall named 'opc', else the lowest
horizontal wall) or touches, through a chain of contacts, a toner that does; likewise *on the
roll* (wall 'roll', else the highest). Toner on the OPC with its centre inside the image area
(|x| < b, periodic with 2 L) is *developed*; outside it is *fog*. The rest is *in flight*.
A toner whose centre lies beyond a wall is *lost* (it went through it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .simulation import Simulation, mass_and_inertia


def _wall_index(sim: Simulation, name: str, lowest: bool) -> int | None:
    walls = sim.scene.all_walls()
    for k, w in enumerate(walls):
        if w.name == name:
            return k
    horiz = [
        (w.point[1], k)
        for k, w in enumerate(walls)
        if w.kind == "halfplane"
        and w.point is not None
        and w.normal is not None
        and w.normal[0] == 0
    ]
    if not horiz:
        return None
    return min(horiz)[1] if lowest else max(horiz)[1]


def _attached(n: int, seeds: np.ndarray, pairs_i: np.ndarray, pairs_j: np.ndarray) -> np.ndarray:
    """Particles connected to the seed set through the contact graph (flood fill)."""
    on = np.zeros(n, dtype=bool)
    on[seeds] = True
    while True:
        grow = on.copy()
        grow[pairs_j[on[pairs_i]]] = True
        grow[pairs_i[on[pairs_j]]] = True
        if (grow == on).all():
            return on
        on = grow


def development_summary(sim: Simulation) -> dict[str, Any]:
    """Counts and masses (kg) developed, fog, in flight, on the roll and lost; landings."""
    es = sim.scene.forces.electrostatic
    assert es is not None
    st = sim.state()
    n = sim.n
    dens = np.array([sim.scene.materials[m].density for m in sim.tables.names])
    mass, _ = mass_and_inertia(st["radius"], dens[sim.particles.material])
    pc, wc = sim.contacts(), sim.wall_contacts()
    k_opc = _wall_index(sim, "opc", lowest=True)
    k_roll = _wall_index(sim, "roll", lowest=False)
    walls = sim.scene.all_walls()

    def group(k: int | None) -> np.ndarray:
        if k is None:
            return np.zeros(n, dtype=bool)
        return _attached(n, wc["i"][wc["wall"] == k], pc["i"], pc["j"])

    on_opc, on_roll = group(k_opc), group(k_roll)
    lost = np.zeros(n, dtype=bool)
    for w in walls:
        if w.kind == "halfplane" and w.point is not None and w.normal is not None:
            side = (st["x"] - w.point[0]) * w.normal[0] + (st["y"] - w.point[1]) * w.normal[1]
            lost |= side < 0
    two_l = 2.0 * es.half_period
    xw = st["x"] - two_l * np.round(st["x"] / two_l)
    inside = np.abs(xw) < es.image_half_width
    developed = on_opc & inside & ~lost
    fog = on_opc & ~inside & ~lost
    roll = on_roll & ~on_opc & ~lost
    flight = ~(on_opc | on_roll | lost)

    def stat(mask: np.ndarray) -> dict[str, float]:
        return {"count": int(mask.sum()), "mass_kg": float(mass[mask].sum())}

    out: dict[str, Any] = {
        "image_area": stat(developed),
        "fog": stat(fog),
        "in_flight": stat(flight),
        "on_roll": stat(roll),
        "lost": stat(lost),
        "image_half_width_m": es.image_half_width,
    }
    if k_opc is not None:
        t_first, x_first = sim.first_wall_contact()
        tl, xl = t_first[:, k_opc], x_first[:, k_opc]
        out["first_landing"] = [
            {
                "id": i,
                "radius_m": float(st["radius"][i]),
                "time_s": float(tl[i]) if tl[i] >= 0 else None,
                "x_m": float(xl[i]) if tl[i] >= 0 else None,
            }
            for i in range(n)
        ]
        landed = tl >= 0
        out["landed_ever"] = int(landed.sum())
        out["mean_landing_time_s"] = float(tl[landed].mean()) if landed.any() else math.nan
    return out
