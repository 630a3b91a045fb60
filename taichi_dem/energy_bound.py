"""An upper bound of the kinetic energy a scene's forces can supply (J), from a given state.

A run whose kinetic energy grows far beyond it diverged (the time-series warning of
:mod:`taichi_dem.operations.timeseries`). Every force of a scene contributes, so that a scene
at the edge of what a force supplies (no gravity, no charge, adhesion only) is not taken for a
diverging one:

- the kinetic energy of the state, and that of rounding: every particle moving one unit of
  the positions' precision (at the box's size) per step, m (spacing / dt)^2 / 2, the floor
  below which kinetic energy is round-off (a scene with no force at all moves that much);
- gravity: m |g| times the diagonal of the box, per particle;
- the development field: |q| 2 V_max per particle (V_max the largest electrode potential);
- the elastic energy of the overlaps of the state: at most K(delta) delta^2 per contact (the
  Hertz energy is (4/15) K delta^2, the linear one K delta^2 / 2), K the normal stiffness at
  that overlap (evaluated per bin of overlaps and radii, at the bin's upper edge);
- adhesion (DMT: a constant pull-off F_ad while in contact): at most F_ad times the overlap a
  contact reaches, taken as contact.max_overlap_ratio of the largest radius (beyond it the
  overlap warning fires), for 4 contacts per particle;
- the toner's own field (forces.space_charge): the pair energy of line charges lambda =
  q / D in the grounded strip is at most lambda_i q_j / (2 pi eps0) (ln(h / (pi d)) + 1)
  for centres d >= r_i + r_j apart (the strip's Green's function, docs/space_charge.md),
  with the periodic copies along x (each screened by exp(-pi x / h)), summed over all pairs
  through sum |q| times sum |lambda|; each toner's own image energy
  q lambda / (4 pi eps0) ln(1 / sin(pi r / h)) at its closest approach r to an electrode.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

EPS0 = 8.8541878128e-12  # F/m


def _binned(values: np.ndarray) -> np.ndarray:
    """Each value raised to the upper edge of its bin, 10 bins per decade (at most 26 %
    higher): overlaps and radii grouped so the stiffness is evaluated once per bin."""
    v = np.maximum(values, 1e-300)
    return np.asarray(10.0 ** (np.ceil(np.log10(v) * 10.0) / 10.0))


def elastic_energy(sim: Any, pos: np.ndarray) -> float:
    """A bound of the elastic energy (J) of the overlaps of pairs and walls at positions
    pos: the sum of K(delta) delta^2, with delta and R* raised to the upper edge of their bin
    (:func:`_binned`; K grows with both), so the stiffness is evaluated once per material
    pair and bin, not per contact."""
    from .checks import close_pairs

    model = sim.model
    normal = model.comps.contact.normal
    cols = model.comps.layout.columns
    r = sim.particles.radius
    mat = sim.particles.material
    scene = sim.scene
    period = None
    if scene.domain.periodic_x:
        period = float(scene.domain.xmax - scene.domain.xmin)

    def total(kind: int, a: np.ndarray, b: np.ndarray, r_star: np.ndarray, d: np.ndarray) -> float:
        if d.size == 0:
            return 0.0
        rs, dd = _binned(r_star), _binned(d)
        keys = np.stack([a, b, rs, dd], 1)
        uniq, count = np.unique(keys, axis=0, return_counts=True)
        e = 0.0
        for (ka, kb, kr, kd), c in zip(uniq, count):
            row = {k: float(model.table[kind, int(ka), int(kb), col]) for k, col in cols.items()}
            e += float(c) * float(normal.stiffness_at(row, float(kr), float(kd))) * kd * kd
        return e

    e = 0.0
    if sim.n > 1:
        i, j, gap = close_pairs(pos, r, period)
        sel = gap < 0
        i, j = i[sel], j[sel]
        e += total(0, mat[i], mat[j], r[i] * r[j] / (r[i] + r[j]), -gap[sel])
    w = sim.walls
    for lo in range(0, sim.n if w.n else 0, 100_000):  # (n, walls) distances in slices
        sl = slice(lo, min(lo + 100_000, sim.n))
        dist = w.gap(pos[sl]) - r[sl, None]
        p, k = np.nonzero(dist < 0)
        q = lo + p
        e += total(1, mat[q], w.material[k], r[q], -dist[p, k])
    return e


def adhesion_energy(sim: Any) -> float:
    """4 n F_ad (largest) contact.max_overlap_ratio r_max (J): what adhesion can supply."""
    a = sim.scene.contact.adhesion
    if a is None:
        return 0.0
    from .contact.adhesion import pull_off_force

    r_max = float(sim.particles.radius.max())
    f_ad = pull_off_force(sim.scene, r_max)
    return 4.0 * sim.n * f_ad * sim.scene.contact.max_overlap_ratio * r_max


def space_charge_energy(sim: Any) -> float:
    """The bound of the toner field's pair and image energies (J; module docstring)."""
    sc = sim.scene.forces.space_charge
    es = sim.scene.forces.electrostatic
    if sc is None or not sc.enabled or es is None:
        return 0.0
    q = np.abs(np.asarray(sim.model.charge, float))
    if not q.any():
        return 0.0
    h, depth = es.gap, sc.depth
    r = sim.particles.radius
    d = sim.scene.domain
    period = float(d.xmax - d.xmin) if d.periodic_x else math.inf
    copies = 1.0 + 2.0 / math.expm1(math.pi * period / h) if math.isfinite(period) else 1.0
    log = math.log(max(h / (math.pi * 2.0 * float(r.min())), 1.0)) + 1.0
    pairs = float(q.sum()) * float(q.sum() / depth) / (2.0 * math.pi * EPS0) * log * copies
    image = 0.0
    if sc.image_force:
        s = np.sin(np.pi * np.minimum(r, 0.5 * h) / h)
        image = float((q * q / depth * np.log(1.0 / s)).sum()) / (4.0 * math.pi * EPS0)
    return pairs + image


def energy_bound(sim: Any) -> float:
    """The bound (J) from sim's current state (module docstring); at least 1e-300."""
    xlo, xhi, ylo, yhi = sim.box
    k = sim.kinematics()
    e = sim.kinetic_energy()
    real = np.float32 if sim.scene.simulation.precision == "float32" else np.float64
    size = max(abs(xlo), abs(xhi), abs(ylo), abs(yhi), xhi - xlo, yhi - ylo)
    unit = float(np.spacing(real(size))) / sim.scene.simulation.dt
    e += 0.5 * float(sim.model.mass.sum()) * unit * unit
    g = sim.scene.forces.gravity
    if g is not None:
        e += float(sim.model.mass.sum()) * math.hypot(*g) * math.hypot(xhi - xlo, yhi - ylo)
    es = sim.scene.forces.electrostatic
    if es is not None and es.enabled:
        v = max(abs(es.v_high), abs(es.v_low), abs(es.v_charge))
        e += float(np.abs(sim.model.charge).sum()) * 2 * v
    e += elastic_energy(sim, k[:, :2])
    e += adhesion_energy(sim)
    e += space_charge_energy(sim)
    return max(e, 1e-300)
