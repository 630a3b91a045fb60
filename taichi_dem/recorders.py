"""Recorders: kernel-side observers of contact events, compiled in only for the analyses that
read them (``Structure.recorders``).

A recorder is a ``@ti.data_oriented`` object with ``wall_touch(d, i, info, time, xi)``, called
for every touching wall contact of particle i (``info``: the wall's ``wall_info`` record,
``time`` in s, ``xi`` the particle's frame position) before its force is computed; it writes
only its own State arrays.

- ``first_contact``: the time and absolute x (m) at which each particle first touched each
  recorded wall (``State.first``; walls chosen by :class:`~taichi_dem.walls.WallSet`). The toner
  development analysis (:mod:`taichi_dem.toner`) reads it as each toner's landing on the OPC,
  so scenes with the development field record it; others do not (their first contacts read
  as -1).
"""

from typing import Any

import taichi as ti


@ti.data_oriented
class FirstWallContact:
    """(time s, x m) of each particle's first contact with each recorded wall (-1: none)."""

    name = "first_contact"

    def __init__(self, part: Any) -> None:
        self.part = part  # frames: the absolute x of a frame position

    @ti.func
    def wall_touch(self, d: ti.template(), i, info, time, xi):
        if info[2] >= 0:
            if d.first[i, info[2]][0] < 0.0:
                xa = self.part.absolute(d, i, xi)
                d.first[i, info[2]] = ti.Vector([time, xa[0]])


REGISTRY: dict[str, type] = {"first_contact": FirstWallContact}


def recorders_for(scene: Any, has_walls: bool) -> tuple[str, ...]:
    """The recorders a scene's analyses read: the development analysis reads first contacts
    (a scene with the development field and walls)."""
    es = scene.forces.electrostatic
    return ("first_contact",) if has_walls and es is not None and es.enabled else ()
