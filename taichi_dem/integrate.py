"""Time integration: symplectic Euler (Eqs. 23-25) and the blow-up guard, as an (init, step) pair.

``init`` prepares a state for stepping on the host (asks for a table build); ``step`` is the
per-particle ``@ti.func`` of one step, and it owns the order of what happens to a particle
once the pair pass has summed its pair forces: its wall contacts
(:class:`~taichi_dem.walls.WallContacts`), the body forces (:mod:`taichi_dem.forces`, in
their ORDER), the update of Eqs. 23-25, the guard and the skin check of the neighbour tables
(:mod:`taichi_dem.partition`). ``prepare`` runs the forces' per-step stages (fields of all
particles at once) before the pair pass. The layouts (:mod:`taichi_dem.engine`) decide only
how these loops are spread over threads. The guard checks every particle in every step; when
it fires the kernels stop stepping and the host restores the full state (history included)
of the step before the failing one.

Another integrator is a class with the same three members, registered in :data:`REGISTRY`
and chosen by ``Structure.integrator`` (docs/design: extending).
"""

from typing import Any

import taichi as ti

from . import walls as W
from .arrays import FX, FY, TQ
from .flags import (
    F_BLOWUP,
    F_BLOWUP_COUNT,
    F_BLOWUP_PARTICLE,
    F_BLOWUP_STEP,
    F_BLOWUP_WALL,
    F_REBUILD,
)

BLOWUP_FAST = 1  # NaN/inf or a move longer than the radius in one step
BLOWUP_WALL = 2  # the centre went through a wall


def init(state: Any) -> None:
    """Prepare a state for stepping: request a table build. (The force sums in kin are zero
    between steps: State.set_kinematics writes them so, and every step clears them.)"""
    state.flags_set(F_REBUILD, 1)


@ti.data_oriented
class SymplecticEuler:
    """v' = v + F/m dt (Eqs. 23-24), w' = w + T/J dt (Eq. 25), x' = x + v' dt."""

    name = "symplectic_euler"

    def __init__(
        self, rotation: bool, part: Any, guard: bool, walls: Any, forces: tuple = ()
    ) -> None:
        self.rotation = rotation
        self.part = part  # the Partition: frames of positions and walls, the skin check
        # a periodic x wraps here in the absolute frame; the local frame wraps at table builds
        self.periodic = part.periodic and not part.local
        self.guard = guard
        self.walls = walls  # WallContacts, or None without walls
        self.has_walls = walls is not None
        self.forces = tuple(forces)
        #: some force has a per-step stage (prepare) of its own loops
        self.has_prepare = any(f.has_prepare for f in self.forces)

    def bind(self, ns: Any) -> None:
        self.L = ns

    def init(self, state: Any) -> None:
        """Prepare a state for stepping (see :func:`init`)."""
        init(state)

    @ti.func
    def prepare(self, d: ti.template(), step):
        """Per-step work of the forces that need it (fields of all particles at once)."""
        time = ti.cast(step, d.real) * d.prm[ti.static(self.L.p_dt)]
        for fo in ti.static(self.forces):
            if ti.static(fo.has_prepare):
                fo.prepare(d, step, time)

    @ti.func
    def step(self, d: ti.template(), i, step, s, check):
        """One step of particle i at absolute step number step (s: its offset in this launch)
        once its pair forces are summed: walls, body forces, Eqs. 23-25, the guard, and the
        skin check when check is set. Returns |v|^2 (m^2/s^2) after the step."""
        time = ti.cast(step, d.real) * d.prm[ti.static(self.L.p_dt)]
        ki, pi = d.kin[i], d.prop[i]
        fv = ti.Vector([ki[ti.static(FX)], ki[ti.static(FY)]])  # the pair forces' sums
        tq = ki[ti.static(TQ)]
        if ti.static(self.has_walls):
            fw, tw = self.walls.particle(d, i, ki, pi, time)
            fv += fw
            tq += tw
        if ti.static(len(self.forces) > 0):
            # (x, y, vx, vy, omega); the body forces see absolute positions
            ka = ti.Vector([ki[0], ki[1], ki[2], ki[3], ki[4]])
            if ti.static(self.part.local):
                xa = self.part.absolute(d, i, ti.Vector([ki[0], ki[1]]))
                ka = ti.Vector([xa[0], xa[1], ki[2], ki[3], ki[4]])
            for fo in ti.static(self.forces):
                fv += fo.force(d, i, ka, pi, time)
        x, v = self.update(d, i, ki, pi, fv, tq, s)
        if check:
            self.part.skin_check(d, i, x)
        return v.dot(v)

    @ti.func
    def is_finite(self, d: ti.template(), val):
        """True unless val is NaN or inf (exponent bits; immune to fast-math folding)."""
        ok = True
        if ti.static(d.real == ti.f32):
            ok = (ti.bit_cast(ti.cast(val, ti.f32), ti.i32) & 0x7F800000) != 0x7F800000
        else:
            bits = ti.bit_cast(ti.cast(val, ti.f64), ti.i64)
            ok = (bits & ti.i64(0x7FF0000000000000)) != ti.i64(0x7FF0000000000000)
        return ok

    @ti.func
    def update(self, d: ti.template(), i, k, p, fv, tq, s):
        """Advance particle i (kinematics k = kin[i], properties p = prop[i]) by one step
        under force fv (N) and torque tq (N m); s is the step's offset in this launch
        (recorded when the guard fires). Returns the new position and velocity."""
        dt = d.prm[ti.static(self.L.p_dt)]
        x_old = ti.Vector([k[0], k[1]])
        v = ti.Vector([k[2], k[3]]) + fv * (p[2] * dt)  # Eqs. 23-24
        w = k[4]
        if ti.static(self.rotation):
            w = w + tq * (p[3] * dt)  # Eq. 25
        x = x_old + v * dt
        if ti.static(self.periodic):
            x0 = d.prm[ti.static(self.L.p_grid_x0)]
            period = d.prm[ti.static(self.L.p_period)]
            x[0] = x0 + (x[0] - x0) - period * ti.floor((x[0] - x0) / period)
        if ti.static(self.guard or self.has_walls):
            self.check(d, i, p[0], x_old, x, v, w, s, dt)
        d.kin[i] = ti.Vector([x[0], x[1], v[0], v[1], w, 0.0, 0.0, 0.0])  # sums cleared
        return x, v

    @ti.func
    def check(self, d: ti.template(), i, radius, x_old, x, v, w, s, dt):
        """Blow-up guard: NaN/inf, a move longer than the radius, or a centre through a wall.

        With walls the last two stay on without the guard: a move longer than the radius can
        carry a particle past a wall it had no contact with, and a centre through a wall is a
        tunnelled particle; no particle may pass through a wall unnoticed."""
        step2 = v.dot(v) * (dt * dt)
        bad = step2 > radius * radius
        if ti.static(self.guard):
            finite = self.is_finite(d, v[0]) and self.is_finite(d, v[1]) and self.is_finite(d, w)
            finite = finite and self.is_finite(d, x[0]) and self.is_finite(d, x[1])
            bad = bad or not finite
        if bad:
            self.fire(d, i, BLOWUP_FAST, -1, s, x, v, w, ti.sqrt(step2))
        if ti.static(self.has_walls):
            wcap = d.iprm[ti.static(self.L.i_cap_walls)]
            x_end = x_old + v * dt  # the move itself (before any periodic wrap)
            hit = -1
            for m in range(d.wlc[i]):
                kw = d.wl[self.part.slot(d, wcap, 0, i, m)]
                kind, a, b = self.part.wall_in_frame(d, i, kw)
                if W.wall_crossed(kind, a, b, x_old, x_end):
                    hit = kw
            if hit >= 0:  # fired outside the loop: no atomics inside loops (see engine)
                self.fire(d, i, BLOWUP_WALL, hit, s, x, v, w, ti.sqrt(step2))

    @ti.func
    def fire(self, d: ti.template(), i, kind, wall, s, x, v, w, step_len):
        if ti.atomic_add(d.flags[F_BLOWUP_COUNT], 1) == 0:
            d.flags[F_BLOWUP] = kind
            d.flags[F_BLOWUP_PARTICLE] = i
            d.flags[F_BLOWUP_STEP] = s
            d.flags[F_BLOWUP_WALL] = wall
            xa = self.part.absolute(d, i, x)
            d.fvals[0] = xa[0]
            d.fvals[1] = xa[1]
            d.fvals[2] = v[0]
            d.fvals[3] = v[1]
            d.fvals[4] = w
            d.fvals[5] = step_len


REGISTRY: dict[str, type] = {"symplectic_euler": SymplecticEuler}
