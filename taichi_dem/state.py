"""The dynamic side of a simulation: everything a step changes, as Taichi ndarrays.

A :class:`State` holds positions, velocities, angular velocities and the force and torque
accumulators (one record per particle, :mod:`taichi_dem.arrays`), the positions of the last
table build, each particle's first contact with the recorded walls, the pair and wall contact
tables (active flags and history, both layers), the control flags, the field a prepare stage
keeps between refreshes and the step count. :meth:`State.to_host` / :meth:`State.from_host`
move all of it to and from numpy (checkpoints, restart), :meth:`State.snapshot` /
:meth:`State.restore` copy it on the device (the blow-up guard). The binning grid (sorted cell
lists) is scratch (rebuilt from the state) and lives in :class:`Scratch`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import taichi as ti

from . import schedule
from .arrays import FX, N_KIN
from .flags import F_FIELD_STALE, F_REBUILD, N_FLAGS, V_SKIN_LEFT
from .model import Model
from .runtime import numpy_real

#: arrays of a State, in the order of checkpoints (name -> layer/shape description)
STATE_ARRAYS = (
    "kin",
    "org",
    "xref",
    "first",
    "nbc",
    "nb",
    "nbh",
    "wlc",
    "wl",
    "wlh",
    "flags",
    "fvals",
    "fcache",
)


@dataclass
class Capacity:
    """Slots per particle: pair table, wall table."""

    pairs: int
    walls: int


@dataclass
class State:
    """Device arrays of everything a step changes, plus the host-side step count."""

    arrays: dict[str, Any]
    capacity: Capacity
    step: int = 0
    rebuilds: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @classmethod
    def allocate(cls, model: Model, capacity: Capacity) -> State:
        """Fresh arrays for model with the given capacities, filled with the initial state."""
        st = cls(_allocate(model, capacity), capacity)
        p = model.particles
        real = numpy_real(model.comps.structure.precision)
        st.set_kinematics(model, np.stack([p.x, p.y, p.vx, p.vy, p.omega], 1))
        first = np.zeros(st.first.shape + (2,), real)
        first[..., 0] = -1.0
        st.first.from_numpy(first)
        st.flags_set(F_REBUILD, 1)
        return st

    def kinematics(self, model: Model) -> np.ndarray:
        """(n, 5) float64: x, y (m, absolute), vx, vy (m/s), omega (rad/s)."""
        k = self.kin.to_numpy()[:, :FX].astype(np.float64)  # the components before the sums
        if model.comps.partition.local:
            h = model.lattice
            g = self.org.to_numpy().astype(np.float64)
            k[:, 0] += g[:, 0] * h
            k[:, 1] += g[:, 1] * h
            if model.grid.period > 0.0:
                x0, period = model.grid.x0, model.grid.period
                k[:, 0] = x0 + np.mod(k[:, 0] - x0, period)
        return k

    def set_kinematics(self, model: Model, k: np.ndarray) -> None:
        """Overwrite positions (absolute, m), velocities and spins from an (n, 5) array; in
        the local frame (float32) each position is split into a lattice point and a
        relative coordinate in float64 before rounding."""
        real = numpy_real(model.comps.structure.precision)
        k = np.array(k, np.float64)
        g = np.zeros((k.shape[0], 2), np.int32)
        if model.comps.partition.local:
            h = model.lattice
            g = np.floor(k[:, :2] / h).astype(np.int32)
            k[:, :2] -= g * h
        full: np.ndarray = np.zeros((len(k), N_KIN), real)  # force sums: zero between steps
        full[:, :FX] = k
        self.kin.from_numpy(full)
        self.org.from_numpy(g)
        self.flags_set(F_FIELD_STALE, 1)  # fields kept between refreshes are of old positions
        self.fvals[V_SKIN_LEFT] = 0.0  # moved against xref: check the skin until a table build

    def flags_set(self, index: int, value: int) -> None:
        self.flags[index] = value

    def flags_host(self) -> np.ndarray:
        return self.flags.to_numpy()

    # ------------------------------------------------------------------ host copies

    def to_host(self) -> dict[str, np.ndarray]:
        """Every array as numpy (exact copies, in the run's precision)."""
        return {k: self.arrays[k].to_numpy() for k in STATE_ARRAYS}

    def from_host(self, data: dict[str, np.ndarray]) -> None:
        """Overwrite every array from numpy copies of the same shapes (see :meth:`to_host`)."""
        for k in STATE_ARRAYS:
            a = self.arrays[k]
            src = np.ascontiguousarray(data[k])
            if tuple(src.shape) != tuple(a.to_numpy().shape):
                raise ValueError(f"state array {k}: shape {src.shape}, expected another")
            a.from_numpy(src)

    # ------------------------------------------------------------------ device copies

    def snapshot(self, into: State | None = None) -> State:
        """A device copy of this state (the blow-up guard's restore point)."""
        if into is None or into.capacity != self.capacity:
            into = State({k: _like(self.arrays[k]) for k in STATE_ARRAYS}, self.capacity, self.step)
        for k in STATE_ARRAYS:
            into.arrays[k].copy_from(self.arrays[k])
        into.step = self.step
        into.rebuilds = self.rebuilds
        return into

    def restore(self, snap: State) -> None:
        """Copy a snapshot of the same capacities back into this state."""
        for k in STATE_ARRAYS:
            self.arrays[k].copy_from(snap.arrays[k])
        self.step = snap.step
        self.rebuilds = snap.rebuilds


def _like(a: Any) -> Any:
    """A new ndarray of the same element type and shape."""
    if isinstance(a, ti.lang.matrix.VectorNdarray):
        return ti.ndarray(ti.types.vector(a.n, a.dtype), a.shape)
    return ti.ndarray(a.dtype, a.shape)


def _allocate(model: Model, cap: Capacity) -> dict[str, Any]:
    tr = model.comps.real
    n = model.n
    ntrack = max(model.walls.n_tracked, 1)

    def vec(k: int) -> Any:
        return ti.types.vector(k, tr)

    hist = vec(model.comps.n_slots)
    return {
        "kin": ti.ndarray(vec(N_KIN), n),
        "org": ti.ndarray(ti.types.vector(2, ti.i32), n),
        "xref": ti.ndarray(vec(2), n),
        "first": ti.ndarray(vec(2), (n, ntrack)),
        "nbc": ti.ndarray(ti.i32, 2 * n),
        "nb": ti.ndarray(ti.i32, 2 * n * cap.pairs),
        "nbh": ti.ndarray(hist, 2 * n * cap.pairs),
        "wlc": ti.ndarray(ti.i32, 2 * n),
        "wl": ti.ndarray(ti.i32, 2 * n * cap.walls),
        "wlh": ti.ndarray(hist, 2 * n * cap.walls),
        "flags": ti.ndarray(ti.i32, N_FLAGS),
        "fvals": ti.ndarray(tr, 8),
        # the prepare stage's field at each particle (V/m, space charge), kept between
        # refreshes (forces.space_charge.refresh_every): part of the state for restarts
        "fcache": ti.ndarray(vec(2), model.field_cache_size),
    }


@dataclass
class Scratch:
    """Arrays rebuilt from the state: the binning grid (sorted cell lists) and the force
    components' scratch (xr, xi, xv)."""

    arrays: dict[str, Any]

    @classmethod
    def allocate(cls, model: Model, cap: Capacity, parallel: bool) -> Scratch:
        tr = model.comps.real
        n = model.n
        nr, ni, nv = model.scratch_sizes
        return cls(
            {
                "cells": ti.ndarray(ti.i32, 3 * (model.grid.n_cells + 1)),
                "pcell": ti.ndarray(ti.i32, 3 * n),
                "tiles": ti.ndarray(ti.i32, 8 + model.grid.n_tiles),
                # the parallel layout's work schedule on CPUs (engine.py)
                "sched": ti.ndarray(ti.i32, schedule.size() if parallel else 1),
                "xr": ti.ndarray(tr, max(nr, 1)),
                "xi": ti.ndarray(ti.i32, max(ni, 1)),
                "xv": ti.ndarray(ti.types.vector(2, tr), max(nv, 1)),
            }
        )
