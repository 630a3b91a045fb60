"""Particle sets from scene groups: pours, resting layers, explicit lists and CSV files.

Everything here is host-side numpy; the result is a :class:`ParticleArrays` in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import Distribution, ParticleGroup, SceneConfig, SceneError
from .config.files import csv_path, read_csv_rows


@dataclass
class ParticleArrays:
    """Initial particle data (float64 numpy arrays, SI units)."""

    x: np.ndarray  # m
    y: np.ndarray  # m
    vx: np.ndarray  # m/s
    vy: np.ndarray  # m/s
    omega: np.ndarray  # rad/s
    radius: np.ndarray  # m
    material: np.ndarray  # int32 index into the scene's material list
    charge_to_mass: np.ndarray  # C/kg
    group: np.ndarray  # int32 index of the scene group each particle came from

    @property
    def n(self) -> int:
        return int(self.x.shape[0])


def _draw(d: Distribution, n: int, rng: np.random.Generator) -> np.ndarray:
    if d.distribution == "normal":
        assert d.mean is not None and d.std is not None
        vals = rng.normal(d.mean, d.std, n)
    else:
        assert d.median is not None and d.sigma is not None
        vals = rng.lognormal(math.log(d.median), d.sigma, n)
    lo = -np.inf if d.min is None else d.min
    hi = np.inf if d.max is None else d.max
    return np.clip(vals, lo, hi)


def _radii(g: ParticleGroup, path: str, rng: np.random.Generator) -> np.ndarray:
    assert g.count is not None
    if g.radius_distribution is not None:
        r = _draw(g.radius_distribution, g.count, rng)
        if np.any(r <= 0):
            raise SceneError(f"{path}.radius_distribution", "draws radii <= 0; set min > 0")
        return r
    assert g.radii is not None
    fr = np.asarray(g.fractions or [1.0 / len(g.radii)] * len(g.radii), dtype=float)
    counts = np.floor(fr * g.count).astype(int)
    # largest remainders get the leftover particles so the count is exact
    rest = g.count - counts.sum()
    order = np.argsort(-(fr * g.count - counts))
    counts[order[:rest]] += 1
    r = np.repeat(np.asarray(g.radii, dtype=float), counts)
    rng.shuffle(r)
    return r


def _pour(
    g: ParticleGroup,
    r: np.ndarray,
    path: str,
    rng: np.random.Generator,
    progress: Any = None,
) -> np.ndarray:
    """Random sequential placement without overlap inside the region (largest first);
    progress(path, placed, count) is called every 2^16 particles where given."""
    assert g.region is not None
    x0, y0, x1, y1 = g.region
    order = np.argsort(-r)
    pos = np.zeros((r.size, 2))
    placed: list[int] = []
    cell = 2.0 * r.max()
    grid: dict[tuple[int, int], list[int]] = {}
    for k in order:
        rk = r[k]
        if x1 - x0 <= 2 * rk or y1 - y0 <= 2 * rk:
            raise SceneError(f"{path}.region", f"too small for radius {rk}")
        for _attempt in range(20000):
            p = np.array([rng.uniform(x0 + rk, x1 - rk), rng.uniform(y0 + rk, y1 - rk)])
            ci, cj = int(p[0] // cell), int(p[1] // cell)
            ok = True
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    for m in grid.get((ci + di, cj + dj), ()):
                        if np.hypot(*(pos[m] - p)) < rk + r[m]:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pos[k] = p
                placed.append(k)
                grid.setdefault((ci, cj), []).append(k)
                if progress is not None and not len(placed) & 0xFFFF:
                    progress(path, len(placed), r.size)
                break
        else:
            raise SceneError(
                f"{path}.region",
                f"cannot place {r.size} particles without overlap in {g.region}; enlarge it",
            )
    return pos


def _layer(g: ParticleGroup, r: np.ndarray, path: str, rng: np.random.Generator) -> np.ndarray:
    """Rows of particles resting on a horizontal surface, spread evenly along x.

    Particles fill rows along x in random order; the first row touches the surface
    (centre at one radius from it), further rows stack away from it by the largest diameter
    plus the gap. The leftover length of each row is shared out evenly between its members.
    """
    assert g.x_range is not None and g.surface_y is not None
    x0, x1 = g.x_range
    sign = -1.0 if g.side == "below" else 1.0
    pos = np.zeros((r.size, 2))
    dmax = 2.0 * r.max()
    rows: list[list[int]] = [[]]
    used = 0.0
    for k in rng.permutation(r.size):
        w = 2.0 * r[k] + g.gap
        if rows[-1] and used + w > x1 - x0:
            rows.append([])
            used = 0.0
        rows[-1].append(int(k))
        used += w
    for j, members in enumerate(rows):
        widths = np.array([2.0 * r[k] + g.gap for k in members])
        slack = max((x1 - x0) - widths.sum(), 0.0) / len(members)
        left = x0 + np.concatenate([[0.0], np.cumsum(widths + slack)[:-1]]) + 0.5 * slack
        base = g.surface_y + sign * (j * (dmax + g.gap))
        for k, xl, w in zip(members, left, widths):
            pos[k, 0] = xl + 0.5 * w
            pos[k, 1] = base + sign * r[k]
    return pos


def scale_charge(qm: np.ndarray, radius: np.ndarray, mass: np.ndarray, scaling: str) -> np.ndarray:
    """Q/M per particle (C/kg) after the group's charge_scaling.

    'mass': unchanged (q = (Q/M) m ~ r^3, the paper). 'surface': q_i = c X_i r_i^2 with X_i
    the given Q/M of particle i and c such that the mass-weighted mean Q/M of the group,
    sum q / sum m, equals sum m X / sum m (the given Q/M when it is one value).
    """
    if scaling == "mass":
        return qm
    weight = qm * radius**2
    total = float(weight.sum())
    if total == 0.0:
        return qm
    c = float((mass * qm).sum()) / total
    return c * weight / mass


def _rows_to_arrays(
    rows: list[tuple[str, Any]], g: ParticleGroup, scene: SceneConfig, gi: int
) -> ParticleArrays:
    """Rows given as (key path, {x, y, radius, ...}) of a list or csv group."""
    names = list(scene.materials)
    allowed = {"x", "y", "radius", "vx", "vy", "omega", "material", "charge"}
    cols: dict[str, list] = {k: [] for k in allowed}
    for where, row in rows:
        if not isinstance(row, dict):
            raise SceneError(where, f"got {row!r}; expected a mapping of x, y, radius, ...")
        unknown = set(row) - allowed
        if unknown:
            raise SceneError(
                f"{where}.{sorted(map(str, unknown))[0]}",
                f"unknown column; valid: {sorted(allowed)}",
            )
        for k in ("x", "y", "radius"):
            if k not in row or row[k] in (None, ""):
                raise SceneError(f"{where}.{k}", "missing")
        mat = row.get("material") or g.material
        if mat is None:
            raise SceneError(f"{where}.material", f"missing (and no group material); {names}")
        if mat not in scene.materials:
            raise SceneError(f"{where}.material", f"unknown material {mat!r}; defined: {names}")
        for k in ("x", "y", "radius", "vx", "vy", "omega", "charge"):
            val = row.get(k, 0.0)
            try:
                val = float(val) if val not in (None, "") else 0.0
            except (TypeError, ValueError):
                raise SceneError(f"{where}.{k}", f"got {val!r}; expected a number") from None
            if not math.isfinite(val):
                raise SceneError(f"{where}.{k}", f"got {val!r}; expected a finite number")
            cols[k].append(val)
        if cols["radius"][-1] <= 0:
            raise SceneError(f"{where}.radius", f"got {cols['radius'][-1]}; must be > 0")
        cols["material"].append(names.index(mat))
    n = len(rows)
    r = np.array(cols["radius"])
    rho = np.array([scene.materials[names[m]].density for m in cols["material"]])
    mass = 4.0 / 3.0 * math.pi * r**3 * rho
    q = np.array(cols["charge"])
    qm = q / mass
    if g.charge_to_mass is not None:
        qm = scale_charge(np.full(n, g.charge_to_mass), r, mass, g.charge_scaling)
    return ParticleArrays(
        np.array(cols["x"]),
        np.array(cols["y"]),
        np.array(cols["vx"]),
        np.array(cols["vy"]),
        np.array(cols["omega"]),
        r,
        np.array(cols["material"], dtype=np.int32),
        qm,
        np.full(n, gi, dtype=np.int32),
    )


def _group(
    scene: SceneConfig, gi: int, rng: np.random.Generator, progress: Any = None
) -> ParticleArrays:
    g = scene.particles[gi]
    path = f"particles.{gi}"
    if g.kind == "list":
        assert g.items is not None
        items = [(f"{path}.items.{i}", row) for i, row in enumerate(g.items)]
        return _rows_to_arrays(items, g, scene, gi)
    if g.kind == "csv":
        assert g.file is not None
        f = csv_path(g.file, scene.base_dir)
        lines = read_csv_rows(g.file, scene.base_dir, f"{path}.file")
        rows = [(f"{path}.file {f} line {line}", row) for line, row in lines]
        return _rows_to_arrays(rows, g, scene, gi)
    r = _radii(g, path, rng)
    pos = _pour(g, r, path, rng, progress) if g.kind == "pour" else _layer(g, r, path, rng)
    n = r.size
    v = g.velocity or [0.0, 0.0]
    if g.charge_to_mass_distribution is not None:
        qm = _draw(g.charge_to_mass_distribution, n, rng)
    else:
        qm = np.full(n, g.charge_to_mass or 0.0)
    assert g.material is not None
    mat = list(scene.materials).index(g.material)
    rho = scene.materials[g.material].density
    qm = scale_charge(qm, r, 4.0 / 3.0 * math.pi * r**3 * rho, g.charge_scaling)
    return ParticleArrays(
        pos[:, 0].copy(),
        pos[:, 1].copy(),
        np.full(n, float(v[0])),
        np.full(n, float(v[1])),
        np.zeros(n),
        r,
        np.full(n, mat, dtype=np.int32),
        qm,
        np.full(n, gi, dtype=np.int32),
    )


def build_particles(scene: SceneConfig) -> ParticleArrays:
    """All particles of a scene, groups in order, drawn with ``simulation.seed``."""
    return build_particles_and_rng(scene)[0]


def build_particles_and_rng(scene: SceneConfig, progress: Any = None) -> tuple[ParticleArrays, Any]:
    """The particles of a scene and the state of the random generator after drawing them
    (``numpy.random.Generator.bit_generator.state``; checkpoints keep it). progress: see
    :func:`_pour`."""
    rng = np.random.default_rng(scene.simulation.seed)
    parts = [_group(scene, gi, rng, progress) for gi in range(len(scene.particles))]
    particles = ParticleArrays(
        *[
            np.concatenate([getattr(p, f) for p in parts])
            for f in ParticleArrays.__dataclass_fields__
        ]
    )
    return particles, rng.bit_generator.state
