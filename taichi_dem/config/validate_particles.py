"""Semantic checks of the particle groups and of their list items and CSV rows.

Per-kind keys (count on a list group, region on a layer, ...) are ignored with a warning by the
schema's ``applies`` declarations; here: required keys per kind, values that are set twice
(radii and radius_distribution, a group Q/M and per-row charges, ...: errors) and values
without effect (charges without an electrostatic field: warnings). CSV files are read here, so
a bad file stops the load.
"""

from __future__ import annotations

from typing import Any

from .errors import SceneError
from .files import csv_path, read_csv_rows
from .particles import Distribution, ParticleGroup
from .scene import SceneConfig
from .schema import given, warn


def _vec2(v: list[float] | None, path: str) -> None:
    if v is not None and len(v) != 2:
        raise SceneError(path, f"got {v!r}; expected two numbers [x, y]")


def _check_distribution(d: Distribution, path: str) -> None:
    if d.distribution == "normal":
        if d.mean is None or d.std is None:
            raise SceneError(path, "a normal distribution needs mean and std")
        if d.std < 0:
            raise SceneError(f"{path}.std", f"got {d.std}; must be >= 0")
    else:
        if d.median is None or d.sigma is None:
            raise SceneError(path, "a lognormal distribution needs median and sigma")
        if d.median <= 0 or d.sigma < 0:
            raise SceneError(path, "lognormal needs median > 0 and sigma >= 0")
    if d.min is not None and d.max is not None and d.max < d.min:
        raise SceneError(f"{path}.max", f"got {d.max!r}; must be >= {path}.min = {d.min!r}")


def _one_of(g: ParticleGroup, p: str, a: str, b: str, why: str) -> None:
    """Refuse keys a and b given together (b wins silently otherwise)."""
    if given(g, a) and given(g, b):
        raise SceneError(
            f"{p}.{a}",
            f"got {getattr(g, a)!r} beside {p}.{b}, which {why}; give one of them",
        )


def _is_given(row: dict[str, Any], key: str) -> bool:
    """A row value counts as given unless absent, null or an empty CSV cell."""
    return row.get(key) not in (None, "")


def field_on(s: SceneConfig) -> bool:
    """Whether charges feel a force: an enabled forces.electrostatic field."""
    es = s.forces.electrostatic
    return es is not None and es.enabled


def check_rows(s: SceneConfig, g: ParticleGroup, p: str, rows: list[tuple[str, Any]]) -> None:
    """Conflicts between a list/csv group and its rows, given as (key path, row)."""
    mappings = [(w, r) for w, r in rows if isinstance(r, dict)]
    for where, row in mappings:
        if _is_given(row, "charge"):
            if g.charge_to_mass is not None:
                raise SceneError(
                    f"{where}.charge",
                    f"got {row['charge']!r} under {p}.charge_to_mass = {g.charge_to_mass!r}, "
                    "which sets the charge of every particle of the group; give one of them "
                    "(remove the per-row charges or the group's charge_to_mass)",
                )
            if not field_on(s):
                warn(
                    s,
                    f"{where}.charge",
                    f"got {row['charge']!r}, which has no effect without an enabled "
                    "forces.electrostatic field; ignored",
                )
    own = [(w, r["material"]) for w, r in mappings if _is_given(r, "material")]
    for where, mat in own:
        if not isinstance(mat, str) or mat not in s.materials:
            names = list(s.materials)
            raise SceneError(f"{where}.material", f"unknown material {mat!r}; defined: {names}")
    if g.material is not None and mappings and len(own) == len(rows):
        warn(
            s,
            f"{p}.material",
            f"got {g.material!r}, which has no effect: every row names its own material "
            f"({own[0][0]}.material = {own[0][1]!r}, ...); ignored",
        )


def _check_group(s: SceneConfig, g: ParticleGroup, p: str) -> None:
    if g.material is not None and g.material not in s.materials:
        raise SceneError(f"{p}.material", f"unknown material '{g.material}'")
    _one_of(g, p, "radii", "radius_distribution", "draws the radii")
    _one_of(g, p, "fractions", "radius_distribution", "draws the radii")
    _one_of(g, p, "charge_to_mass", "charge_to_mass_distribution", "draws Q/M per particle")
    if not field_on(s):
        for key in ("charge_to_mass", "charge_to_mass_distribution"):
            if given(g, key):
                warn(
                    s,
                    f"{p}.{key}",
                    f"got {getattr(g, key)!r}, which has no effect without an enabled "
                    "forces.electrostatic field; ignored",
                )
    if g.kind in ("pour", "layer"):
        if g.count is None:
            raise SceneError(f"{p}.count", "missing")
        if g.material is None:
            raise SceneError(f"{p}.material", "missing")
        if g.radius_distribution is None:
            if not g.radii:
                raise SceneError(f"{p}.radii", "missing; or give radius_distribution")
            for r in g.radii:
                if r <= 0:
                    raise SceneError(f"{p}.radii", f"got {g.radii}; radii must be > 0")
            fr = g.fractions or [1.0 / len(g.radii)] * len(g.radii)
            if len(fr) != len(g.radii) or any(f < 0 for f in fr) or abs(sum(fr) - 1) > 1e-6:
                raise SceneError(
                    f"{p}.fractions",
                    f"got {g.fractions}; need one non-negative number per radius, sum 1",
                )
        else:
            _check_distribution(g.radius_distribution, f"{p}.radius_distribution")
        _vec2(g.velocity, f"{p}.velocity")
        if g.charge_to_mass_distribution is not None:
            _check_distribution(g.charge_to_mass_distribution, f"{p}.charge_to_mass_distribution")
    if g.kind == "pour":
        if g.region is None or len(g.region) != 4:
            raise SceneError(f"{p}.region", f"got {g.region}; need [xmin, ymin, xmax, ymax]")
        if g.region[2] <= g.region[0] or g.region[3] <= g.region[1]:
            raise SceneError(f"{p}.region", f"got {g.region}; need xmin < xmax, ymin < ymax")
    if g.kind == "layer":
        if g.surface_y is None:
            raise SceneError(f"{p}.surface_y", "missing")
        if g.x_range is None or len(g.x_range) != 2 or g.x_range[1] <= g.x_range[0]:
            raise SceneError(f"{p}.x_range", f"got {g.x_range}; need [xmin, xmax]")
    if g.kind == "list":
        if not g.items:
            raise SceneError(f"{p}.items", "missing or empty")
        check_rows(s, g, p, [(f"{p}.items.{i}", row) for i, row in enumerate(g.items)])
    if g.kind == "csv":
        if not g.file:
            raise SceneError(f"{p}.file", "missing")
        rows = read_csv_rows(g.file, s.base_dir, f"{p}.file")
        f = csv_path(g.file, s.base_dir)
        check_rows(s, g, p, [(f"{p}.file {f} line {line}", row) for line, row in rows])


def check_particles(s: SceneConfig) -> None:
    """Every particle group of the scene."""
    if not s.particles:
        raise SceneError("particles", "at least one particle group is required")
    for i, g in enumerate(s.particles):
        _check_group(s, g, f"particles.{i}")
