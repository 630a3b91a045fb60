"""Wall geometry: one definition used by contacts, load checks, rendering and analysis.

A wall is a half-plane (a point ``a`` on its surface and the unit normal ``b`` pointing into the
free side) or a segment (ends ``a`` and ``b``; both sides are solid, it has no thickness). The
numpy functions here and the ``@ti.func`` versions compute the same quantities:

- ``gap``: distance from the wall surface to a point (m), signed for a half-plane (negative
  behind it), unsigned for a segment; a particle of radius r overlaps the wall by r - gap;
- ``normal``: unit vector from the point towards the wall (the contact normal, Eq. 5 with the
  wall as partner);
- ``crossed``: whether a straight move of a particle centre from x0 to x1 passes through the
  wall (centre path intersects a segment, or ends behind a half-plane): a particle that did so
  tunnelled, which no contact law can undo.

Walls are data (runtime arrays), not code: a scene of hundreds of segments compiles the same
kernels as a scene of four walls. Each particle keeps a short list of the walls near it
(:mod:`taichi_dem.partition`), so the cost per step does not grow with the number of walls.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import taichi as ti

HALFPLANE = 0
SEGMENT = 1
#: at most this many walls record each particle's first contact (time, x); beyond, named only
MAX_TRACKED = 16


@dataclass
class WallSet:
    """The walls of a scene as arrays (SI units).

    kind: HALFPLANE or SEGMENT per wall; a, b: (nw, 2) point + unit inward normal, or the ends;
    material: index into the scene's material list; track: index of the wall's first-contact
    record per particle, -1 when not recorded; group: the polyline a segment belongs to (-1:
    none); names: the scene's wall names (None if unnamed); labels: where the wall came from in
    the scene file (``walls.3``, ``walls.3.segment.12``, ``vessel``).
    """

    kind: np.ndarray
    a: np.ndarray
    b: np.ndarray
    material: np.ndarray
    track: np.ndarray
    group: np.ndarray
    names: list[str | None]
    labels: list[str]

    @property
    def n(self) -> int:
        return int(self.kind.shape[0])

    @property
    def n_tracked(self) -> int:
        return int((self.track >= 0).sum())

    @classmethod
    def from_scene(cls, scene, material_names: list[str]) -> "WallSet":
        """Collect the scene's walls (``walls`` then the ``vessel`` shorthand)."""
        walls = scene.all_walls()
        nw = len(walls)
        kind = np.zeros(nw, np.int32)
        a = np.zeros((nw, 2))
        b = np.zeros((nw, 2))
        mat = np.zeros(nw, np.int32)
        group = np.full(nw, -1, np.int32)
        names, labels = [], []
        seg_no: dict[int, int] = {}
        explicit = {id(w): i for i, w in enumerate(scene.walls)}
        for k, w in enumerate(walls):
            if w.kind == "halfplane":
                nrm = np.asarray(w.normal, float)
                kind[k] = HALFPLANE
                a[k] = w.point
                b[k] = nrm / np.linalg.norm(nrm)
            else:
                kind[k] = SEGMENT
                a[k] = w.p0
                b[k] = w.p1
            mat[k] = material_names.index(w.material)
            names.append(w.name)
            poly = w.__dict__.get("polyline")
            if poly is not None:
                group[k] = poly
                seg_no[poly] = seg_no.get(poly, -1) + 1
                labels.append(f"walls.{poly}.segment.{seg_no[poly]}")
            elif id(w) in explicit:
                labels.append(f"walls.{explicit[id(w)]}")
            else:
                labels.append("vessel")
        track = np.full(nw, -1, np.int32)
        chosen = (
            list(range(nw))
            if nw <= MAX_TRACKED
            else [k for k in range(nw) if names[k] and group[k] < 0]
        )
        track[chosen[:MAX_TRACKED]] = np.arange(len(chosen[:MAX_TRACKED]), dtype=np.int32)
        return cls(kind, a, b, mat, track, group, names, labels)

    # ------------------------------------------------------------------ numpy geometry

    def gap(self, pos: np.ndarray) -> np.ndarray:
        """(n, nw) distance (m) from each wall surface to each point of pos (n, 2)."""
        pos = np.asarray(pos, float).reshape(-1, 2)
        out = np.empty((pos.shape[0], self.n))
        for k in range(self.n):
            if self.kind[k] == HALFPLANE:
                out[:, k] = (pos - self.a[k]) @ self.b[k]
            else:
                out[:, k] = np.linalg.norm(self._closest(k, pos) - pos, axis=1)
        return out

    def _closest(self, k: int, pos: np.ndarray) -> np.ndarray:
        ab = self.b[k] - self.a[k]
        s = np.clip((pos - self.a[k]) @ ab / (ab @ ab), 0.0, 1.0)
        return self.a[k] + s[:, None] * ab

    def behind(self, pos: np.ndarray) -> np.ndarray:
        """(n,) True where a point lies behind some half-plane (a particle that went through)."""
        g = self.gap(pos)
        hp = self.kind == HALFPLANE
        if not hp.any():
            return np.zeros(len(g), bool)
        return np.asarray((g[:, hp] < 0).any(axis=1))

    def crossed(self, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """(n, nw) True where the straight move x0 -> x1 (n, 2) passes through a wall."""
        x0 = np.asarray(x0, float).reshape(-1, 2)
        x1 = np.asarray(x1, float).reshape(-1, 2)
        out = np.zeros((x0.shape[0], self.n), bool)
        for k in range(self.n):
            if self.kind[k] == HALFPLANE:
                out[:, k] = ((x0 - self.a[k]) @ self.b[k] >= 0) & ((x1 - self.a[k]) @ self.b[k] < 0)
            else:
                a, b = self.a[k], self.b[k]
                o1 = _cross(b - a, x0 - a)
                o2 = _cross(b - a, x1 - a)
                o3 = _cross(x1 - x0, a - x0)
                o4 = _cross(x1 - x0, b - x0)
                out[:, k] = (o1 * o2 < 0) & (o3 * o4 < 0)
        return out

    def drawing_segments(
        self, box: tuple[float, float, float, float]
    ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Line segments to draw each wall inside box (xlo, xhi, ylo, yhi), m."""
        xlo, xhi, ylo, yhi = box
        out = []
        for k in range(self.n):
            if self.kind[k] == SEGMENT:
                out.append(((self.a[k, 0], self.a[k, 1]), (self.b[k, 0], self.b[k, 1])))
                continue
            p, nrm = self.a[k], self.b[k]
            t = np.array([-nrm[1], nrm[0]])  # along the surface
            # clip the surface line to the box (parametric clip along t)
            lo, hi = -math.inf, math.inf
            for axis, (vmin, vmax) in enumerate(((xlo, xhi), (ylo, yhi))):
                if abs(t[axis]) < 1e-15:
                    continue
                s0, s1 = (vmin - p[axis]) / t[axis], (vmax - p[axis]) / t[axis]
                lo, hi = max(lo, min(s0, s1)), min(hi, max(s0, s1))
            if lo < hi:
                a, b = p + lo * t, p + hi * t
                out.append(((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))))
        return out

    def extent_points(self) -> np.ndarray:
        """Points that a drawing or binning box must contain (segment ends, half-plane points)."""
        pts = [self.a[k] for k in range(self.n)]
        pts += [self.b[k] for k in range(self.n) if self.kind[k] == SEGMENT]
        return np.array(pts).reshape(-1, 2)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


# ---------------------------------------------------------------------- Taichi versions


@ti.func
def in_frame(kind, a, b, o):
    """A wall's two vectors in a frame of origin o (m): its points move by -o, a half-plane's
    normal b does not (exact near the particle: both are close floats)."""
    a2, b2 = a - o, b
    if kind != HALFPLANE:
        b2 = b - o
    return a2, b2


@ti.func
def wall_gap(kind, a, b, p):
    """Distance (m) from the wall surface to point p and the unit normal from p to the wall.

    Half-plane: (p - a).b with normal -b; segment: |closest point - p|, normal towards it.
    """
    dist = 0.0 * p[0]
    nrm = ti.Vector([0.0 * p[0], 0.0 * p[0]])
    if kind == HALFPLANE:
        dist = (p - a).dot(b)
        nrm = -b
    else:
        ab = b - a
        s = ti.min(ti.max((p - a).dot(ab) / ab.dot(ab), 0.0), 1.0)
        d = a + s * ab - p
        dist = d.norm()
        if dist > 0.0:
            nrm = d / dist
    return dist, nrm


@ti.func
def _cross2(u, v):
    return u[0] * v[1] - u[1] * v[0]


@ti.func
def wall_crossed(kind, a, b, x0, x1):
    """True when the centre move x0 -> x1 passes through the wall (see module docstring)."""
    hit = False
    if kind == HALFPLANE:
        hit = (x0 - a).dot(b) >= 0.0 and (x1 - a).dot(b) < 0.0
    else:
        o1 = _cross2(b - a, x0 - a)
        o2 = _cross2(b - a, x1 - a)
        o3 = _cross2(x1 - x0, a - x0)
        o4 = _cross2(x1 - x0, b - x0)
        hit = o1 * o2 < 0.0 and o3 * o4 < 0.0
    return hit


# ---------------------------------------------------------------------- wall contacts


@ti.data_oriented
class WallContacts:
    """A particle's contacts with its listed walls: the wall geometry in the particle's frame,
    the polyline shadowing rule, the contact model (R* = r_i, m* = m_i) and the recorders of
    contact events (:mod:`taichi_dem.recorders`)."""

    def __init__(self, law: Any, part: Any, recorders: tuple = ()) -> None:
        self.law = law
        self.part = part  # the Partition: wall lists and frames
        self.recorders = tuple(recorders)

    def bind(self, ns: Any) -> None:
        self.L = ns

    @ti.func
    def geometry(self, d: ti.template(), i, k, xi):
        """(gap m, unit normal towards the wall, polyline group) of wall k and particle i at
        frame position xi."""
        kind, a, b = self.part.wall_in_frame(d, i, k)
        gap, n = wall_gap(kind, a, b, xi)
        return gap, n, d.wall_info[k][3]

    @ti.func
    def shadowed(self, d: ti.template(), i, m, gap, n, group, xi):
        """Whether another listed segment of the same polyline, nearer and facing the same way
        (normals within 45 degrees), carries this contact: a particle at a joint of a
        polyline touches one surface, not two (a sharp corner keeps both contacts)."""
        wcap = d.iprm[ti.static(self.L.i_cap_walls)]
        hidden = False
        if group >= 0:
            for m2 in range(d.wlc[i]):
                if m2 != m:
                    kw = d.wl[self.part.slot(d, wcap, 0, i, m2)]
                    gap2, n2, g2 = self.geometry(d, i, kw, xi)
                    if g2 == group and n.dot(n2) > 0.7071:
                        if gap2 < gap or (gap2 == gap and m2 < m):
                            hidden = True
        return hidden

    @ti.func
    def particle(self, d: ti.template(), i, ki, pi, time):
        """Voigt contacts of particle i (kinematics ki, properties pi) with its listed walls
        at time (s); returns the force (N) and torque (N m) on it. A listed wall it does not
        touch, or touches only where a nearer segment carries the contact, gets the released
        slot vector (a plain store, as in the pair pass)."""
        wcap = d.iprm[ti.static(self.L.i_cap_walls)]
        fi = ti.Vector([0.0, 0.0])
        tq = 0.0 * pi[0]
        xi = ti.Vector([ki[0], ki[1]])
        for m in range(d.wlc[i]):
            slot = self.part.slot(d, wcap, 0, i, m)
            k = d.wl[slot]
            info = d.wall_info[k]
            gap, n, group = self.geometry(d, i, k, xi)
            delta = pi[0] - gap
            touching = delta > 0.0
            if touching:
                touching = not self.shadowed(d, i, m, gap, n, group, xi)
            if touching:
                for rec in ti.static(self.recorders):
                    rec.wall_touch(d, i, info, time, xi)
                h, f, tq = self.law.wall(d, d.wlh[slot], i, n, delta, ki, pi, info[1], tq)
                d.wlh[slot] = h
                fi += f
            else:  # apart, or shadowed: released if it was active (Eq. 18)
                d.wlh[slot] = self.law.released()
        return fi, tq
