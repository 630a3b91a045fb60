"""Particle-group sections: pour, layer, list and csv groups and the random distributions
they draw radii and Q/M from. Keys of one kind only declare it with ``applies``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from .schema import ON, _meta, _non_negative, _positive


@dataclass
class Distribution:
    """A random variable: normal or lognormal (median and sigma of log), clipped to [min, max];
    mean, std, median, min and max are in the unit of what it draws (m for radii, C/kg for
    Q/M), sigma has none."""

    distribution: Literal["normal", "lognormal"] = field(metadata=_meta("law"))
    mean: float | None = field(
        default=None,
        metadata=_meta("normal: mean", "as drawn", applies=("distribution", ("normal",))),
    )
    std: float | None = field(
        default=None,
        metadata=_meta(
            "normal: standard deviation", "as drawn", applies=("distribution", ("normal",))
        ),
    )
    median: float | None = field(
        default=None,
        metadata=_meta("lognormal: median", "as drawn", applies=("distribution", ("lognormal",))),
    )
    sigma: float | None = field(
        default=None,
        metadata=_meta("lognormal: sigma of ln", applies=("distribution", ("lognormal",))),
    )
    min: float | None = field(default=None, metadata=_meta("lower clip", "as drawn"))
    max: float | None = field(default=None, metadata=_meta("upper clip", "as drawn"))


@dataclass
class ParticleGroup:
    """A set of particles: kind 'pour', 'layer', 'list' or 'csv' (docs/user-guide/scene_keys.md)."""

    kind: Literal["pour", "layer", "list", "csv"] = field(metadata=_meta("how to make them"))
    material: str | None = field(
        default=None, metadata=_meta("material name (list/csv rows may name their own)")
    )
    count: int | None = field(
        default=None,
        metadata=_meta(
            "pour/layer: number of particles", "", _positive, applies=("kind", ("pour", "layer"))
        ),
    )
    radii: list[float] | None = field(
        default=None,
        metadata=_meta("pour/layer: radii to draw from", "m", applies=("kind", ("pour", "layer"))),
    )
    fractions: list[float] | None = field(
        default=None,
        metadata=_meta(
            "pour/layer: number fraction of each radius", applies=("kind", ("pour", "layer"))
        ),
    )
    radius_distribution: Distribution | None = field(
        default=None,
        metadata=_meta(
            "pour/layer: radius drawn from a distribution", "m", applies=("kind", ("pour", "layer"))
        ),
    )
    region: list[float] | None = field(
        default=None,
        metadata=_meta(
            "pour: [xmin, ymin, xmax, ymax] box the particles are placed in",
            "m",
            applies=("kind", ("pour",)),
        ),
    )
    velocity: list[float] | None = field(
        default=None,
        metadata=_meta(
            "pour/layer: initial velocity [vx, vy] (list/csv: vx, vy per row)",
            "m/s",
            applies=("kind", ("pour", "layer")),
        ),
    )
    surface_y: float | None = field(
        default=None,
        metadata=_meta(
            "layer: height of the surface the layer rests on", "m", applies=("kind", ("layer",))
        ),
    )
    side: Literal["below", "above"] = field(
        default="below",
        metadata=_meta(
            "layer: particles hang below or sit above surface_y", applies=("kind", ("layer",))
        ),
    )
    x_range: list[float] | None = field(
        default=None,
        metadata=_meta(
            "layer: [xmin, xmax] covered by the layer", "m", applies=("kind", ("layer",))
        ),
    )
    gap: float = field(
        default=0.0,
        metadata=_meta(
            "layer: clearance between neighbours", "m", _non_negative, applies=("kind", ("layer",))
        ),
    )
    charge_to_mass: float | None = field(
        default=None,
        metadata=_meta(
            "Q/M of every particle (20 uC/g = 0.02 C/kg; needs forces.electrostatic); list/csv "
            "rows then give no charge",
            "C/kg",
        ),
    )
    charge_to_mass_distribution: Distribution | None = field(
        default=None,
        metadata=_meta(
            "pour/layer: Q/M drawn per particle from a distribution",
            "C/kg",
            applies=("kind", ("pour", "layer")),
        ),
    )
    charge_scaling: Literal["mass", "surface"] = field(
        default="mass",
        metadata=_meta(
            "how charge scales with size: 'mass' keeps each particle's Q/M as given (q ~ r^3, "
            "the paper), 'surface' makes q ~ r^2 (times each particle's drawn Q/M) with the "
            "group's mass-weighted mean Q/M equal to the given one",
            applies=(("charge_to_mass", "charge_to_mass_distribution"), ON),
        ),
    )
    items: list[dict[str, Any]] | None = field(
        default=None,
        metadata=_meta(
            "list: rows {x, y, radius, vx, vy, omega, material, charge} (SI units)",
            applies=("kind", ("list",)),
        ),
    )
    file: str | None = field(
        default=None,
        metadata=_meta(
            "csv: path (relative to the scene file) with a header row of the same "
            "columns as list items",
            applies=("kind", ("csv",)),
        ),
    )
