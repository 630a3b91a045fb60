"""What ``--check`` can say about a scene before its particles are placed, at any size.

The memory estimate (:mod:`taichi_dem.resources`) and the stability limit of dt come from the
scene alone: the limit is that of the stiffest, lightest binary contact, which only needs the
smallest and largest radius of each material (:func:`taichi_dem.stability.stability_limit`
looks at no other particle), so it is computed on a Model of those representatives. Radii of
pour and layer groups are the listed radii (with the counts the generator gives each) or up
to :data:`SAMPLE` draws of their distribution; list and csv groups are read. A pour that
cannot succeed (its particles cover more of the region than discs can) is refused at once,
before the minutes placing would take.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import ParticleGroup, SceneConfig, SceneError
from .generate import ParticleArrays, _draw, _group

#: radii drawn to stand for a distribution group larger than this (its extremes and mean area)
SAMPLE = 1_000_000

#: densest packing of equal discs, pi / (2 sqrt 3) (hexagonal): no placement exceeds it
HEX_FRACTION = math.pi / (2.0 * math.sqrt(3.0))
#: the coverage at which random sequential placement of equal discs jams in the plane,
#: 0.5472 (Hinrichsen, Feder and Jossang, J. Stat. Phys. 44, 1986); a bounded region jams
#: lower, so a pour of equal discs above it cannot be placed
RSA_JAMMING = 0.5472


@dataclass
class Preflight:
    """The stability limit of a scene (s, and the contact mode that sets it), the radius
    range it was computed from and the particle count."""

    dt_limit: float
    mode: str
    particles: int
    r_min: float
    r_max: float


def _radii_of(g: ParticleGroup, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The radii of a pour or layer group as (radius, how many particles each stands for),
    without drawing all of them: the listed radii with their counts (as the generator
    splits them), or up to SAMPLE radii of the distribution (clipped to its min and max)."""
    assert g.count is not None
    if g.radius_distribution is None:
        assert g.radii is not None
        fr = np.asarray(g.fractions or [1.0 / len(g.radii)] * len(g.radii), dtype=float)
        counts = np.floor(fr * g.count).astype(int)
        rest = g.count - counts.sum()
        counts[np.argsort(-(fr * g.count - counts))[:rest]] += 1
        keep = counts > 0
        return np.asarray(g.radii, float)[keep], counts[keep].astype(float)
    m = min(g.count, SAMPLE)
    r = _draw(g.radius_distribution, m, rng)
    if np.any(r <= 0):
        raise SceneError("radius_distribution", "draws radii <= 0; set min > 0")
    return r, np.full(m, g.count / m)


def _representatives(scene: SceneConfig) -> tuple[ParticleArrays, int]:
    """The smallest and largest particle of each material of each group (at made-up
    positions far apart, at rest), and the particle count."""
    rng = np.random.default_rng(scene.simulation.seed)
    names = list(scene.materials)
    rows: list[tuple[float, int]] = []  # (radius, material)
    n = 0
    for gi, g in enumerate(scene.particles):
        path = f"particles.{gi}"
        if g.kind in ("pour", "layer"):
            try:
                r, w = _radii_of(g, rng)
            except SceneError as exc:
                raise SceneError(f"{path}.{exc.path}", str(exc).split(": ", 1)[1]) from None
            mat = np.full(r.size, names.index(g.material or names[0]))
            n += int(g.count or 0)
        else:  # list and csv: read (and checked) as a run reads them
            p = _group(scene, gi, rng)
            r, mat = p.radius, p.material
            n += r.size
        for m in np.unique(mat):
            sel = r[mat == m]
            rows += [(float(sel.min()), int(m)), (float(sel.max()), int(m))]
    k = len(rows)
    radius = np.array([a for a, _ in rows])
    spacing = 4.0 * float(radius.max())
    x = spacing * np.arange(k)
    return (
        ParticleArrays(
            x,
            np.full(k, 0.5 * spacing),
            np.zeros(k),
            np.zeros(k),
            np.zeros(k),
            radius,
            np.array([m for _, m in rows], np.int32),
            np.zeros(k),
            np.zeros(k, np.int32),
        ),
        n,
    )


def stability(scene: SceneConfig) -> Preflight:
    """The scene's stability limit of dt from its representative particles."""
    from . import partition
    from .model import Model, Structure, components
    from .stability import stability_limit
    from .walls import WallSet

    p, n = _representatives(scene)
    walls = WallSet.from_scene(scene, list(scene.materials))
    rmax = float(p.radius.max())
    sc = scene.forces.space_charge
    if sc is not None and sc.depth is None and sc.supply_mass_per_area is not None:
        # the depth follows from the whole pour (toner.resolve_depth), placed only later; the
        # contact stability limit does not depend on it: any valid depth (one diameter) will do
        scene = copy.deepcopy(scene)
        copied = scene.forces.space_charge
        assert copied is not None
        copied.depth = 2.0 * rmax
    skin = scene.contact.skin * rmax
    box = (
        float((p.x - p.radius).min()),
        float((p.x + p.radius).max()),
        float((p.y - p.radius).min()),
        float((p.y + p.radius).max()),
    )
    grid = partition.grid_layout(box, 2.0 * rmax + skin, False, p.n)
    structure = Structure.of(scene, "fused", walls.n, p.material, 4)
    comps = components(structure)
    model = Model.build(comps, scene, p, walls, grid, skin)
    dt, what = stability_limit(model)
    return Preflight(dt, what, n, float(p.radius.min()), rmax)


def check_pours(scene: SceneConfig) -> list[str]:
    """Refuse a pour whose particles cannot be placed without overlap in its region (their
    area beyond the densest packing of discs; equal discs beyond the jamming coverage of
    random placement); warnings for a pour so dense that random placement may not finish."""
    rng = np.random.default_rng(scene.simulation.seed)
    notes = []
    for gi, g in enumerate(scene.particles):
        if g.kind != "pour" or g.region is None:
            continue
        path = f"particles.{gi}"
        r, w = _radii_of(g, rng)
        x0, y0, x1, y1 = g.region
        area = (x1 - x0) * (y1 - y0)
        frac = float(np.pi * np.sum(w * r * r)) / area if area > 0 else math.inf
        equal = bool(np.all(r == r[0]))
        count = int(g.count or 0)
        limit = RSA_JAMMING if equal else HEX_FRACTION
        if frac > limit:
            why = (
                f"random placement of equal discs jams at a coverage of {RSA_JAMMING}"
                if equal
                else f"no packing of discs covers more than {HEX_FRACTION:.4f}"
            )
            need = math.sqrt(frac / (0.8 * limit))
            raise SceneError(
                f"{path}.region",
                f"cannot place {count:,} particles without overlap in {g.region}: they cover "
                f"{frac:.3g} of its area and {why}; enlarge the region (each side by "
                f"x{need:.2g}) or place fewer",
            )
        if frac > RSA_JAMMING:
            notes.append(
                f"{path}.region: the {count:,} particles cover {frac:.3g} of the region; "
                f"random placement usually jams near {RSA_JAMMING} (equal discs), so placing "
                "them may fail after a long search; a larger region places quickly"
            )
    return notes


def describe(scene: SceneConfig, est: Any, pre: Preflight, arch: str, mode: str) -> str:
    """The line --check prints before placing anything."""
    sim = scene.simulation
    return (
        f"{scene.name}: {pre.particles:,} particles, {sim.n_steps:,} steps of {sim.dt:g} s "
        f"(limit {pre.dt_limit:.3g} s, {pre.mode}; radii {pre.r_min:g} to {pre.r_max:g} m), "
        f"{sim.precision}, arch {arch}, {mode} kernels; memory: {est.text()}"
    )
