"""Scene files: typed, validated scene description with every default in one place.

A scene is a YAML mapping (or a Python dict) that is checked on load into the dataclasses
below. Every key, its SI unit, its default and what it means is declared once, in the
``field(metadata=...)`` of these dataclasses; ``docs/scene_keys.md`` is generated from them
(``python -m taichi_dem --schema``).

Errors are :class:`SceneError` and always name the key path, the bad value and what would
be valid.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Union

import yaml


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 1e-6 and 4.9e9 as floats (YAML 1.2 style, not 1.1)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def yaml_load(text: str) -> Any:
    """Parse YAML text with scientific notation read as numbers."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - SafeLoader subclass


class SceneError(ValueError):
    """A scene value is missing, of the wrong type or out of range."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


def _meta(doc: str, unit: str = "", check: Any = None) -> dict[str, Any]:
    return {"doc": doc, "unit": unit, "check": check}


def _positive(v: Any) -> str | None:
    return None if v > 0 else "must be > 0"


def _non_negative(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def _fraction(v: Any) -> str | None:
    return None if 0 <= v <= 1 else "must be in [0, 1]"


def _poisson(v: Any) -> str | None:
    return None if -1 < v < 0.5 else "must be in (-1, 0.5)"


def _restitution(v: Any) -> str | None:
    return None if 0 < v <= 1 else "must be in (0, 1]"


# ----------------------------------------------------------------------------- sections


@dataclass
class SimulationConfig:
    """Time stepping and numerics."""

    dt: float = field(metadata=_meta("time step", "s", _positive))
    end_time: float | None = field(
        default=None, metadata=_meta("simulated time to run (or give steps)", "s", _positive)
    )
    steps: int | None = field(
        default=None, metadata=_meta("number of steps to run (overrides end_time)", "", _positive)
    )
    precision: Literal["float32", "float64"] = field(
        default="float64", metadata=_meta("floating point precision of all particle state")
    )
    seed: int = field(default=0, metadata=_meta("random seed for particle generation"))
    allow_unstable_dt: bool = field(
        default=False,
        metadata=_meta(
            "run even when dt exceeds the contact stability limit (the blow-up guard still "
            "stops a diverging run)"
        ),
    )
    mode: Literal["auto", "fused", "parallel"] = field(
        default="auto",
        metadata=_meta(
            "kernel layout: 'fused' runs many steps per kernel launch on one thread (small "
            "scenes), 'parallel' one launch per step with parallel loops (large scenes), "
            "'auto' picks by particle count"
        ),
    )
    guard: bool = field(
        default=True,
        metadata=_meta(
            "blow-up guard: stop on NaN/inf or a particle moving farther than its radius in "
            "one step"
        ),
    )

    @property
    def n_steps(self) -> int:
        if self.steps is not None:
            return int(self.steps)
        assert self.end_time is not None
        return int(round(self.end_time / self.dt))


@dataclass
class MaterialConfig:
    """An elastic solid (particles or walls)."""

    youngs_modulus: float = field(metadata=_meta("Young's modulus E", "Pa", _positive))
    poisson_ratio: float = field(metadata=_meta("Poisson ratio nu", "", _poisson))
    density: float = field(
        default=1000.0, metadata=_meta("mass density (unused for walls)", "kg/m^3", _positive)
    )

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) in Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass
class ContactConfig:
    """Contact law: incremental Voigt model with Coulomb slider (Eqs. 6-19, 26-31)."""

    normal: Literal["hertz", "linear"] = field(
        default="hertz",
        metadata=_meta(
            "normal stiffness: 'hertz' tangent stiffness K_n = 2 E* sqrt(R* delta) "
            "(Eqs. 26-28 in overlap form) or 'linear' constant K_n"
        ),
    )
    linear_stiffness: float | None = field(
        default=None,
        metadata=_meta("K_n for normal: linear (required then)", "N/m", _positive),
    )
    tangential: bool = field(
        default=True, metadata=_meta("tangential spring-dashpot with slider (Eqs. 13-19)")
    )
    damping: Literal["critical", "restitution", "none"] = field(
        default="critical",
        metadata=_meta(
            "'critical': eta = 2 sqrt(m* K) (Eqs. 30-31, the paper's); 'restitution': "
            "damping ratio chosen so a head-on impact rebounds with coefficient e; 'none'"
        ),
    )
    restitution: float | None = field(
        default=None,
        metadata=_meta("coefficient of restitution e (for damping: restitution)", "", _restitution),
    )
    rotation: bool = field(default=True, metadata=_meta("integrate particle rotation"))
    max_overlap_ratio: float = field(
        default=0.05,
        metadata=_meta(
            "largest overlap / R* the stability limit of dt is computed for (Hertz stiffness "
            "grows with overlap); the run warns when exceeded",
            "",
            _positive,
        ),
    )
    skin: float = field(
        default=0.25,
        metadata=_meta(
            "neighbour-list skin as a fraction of the largest radius; the list is rebuilt "
            "when a particle has moved half of it",
            "",
            _positive,
        ),
    )
    capacity: int = field(
        default=8,
        metadata=_meta(
            "initial neighbour slots per particle (grown automatically on overflow)",
            "",
            _positive,
        ),
    )
    max_capacity: int = field(
        default=1024,
        metadata=_meta("largest number of slots the table may grow to", "", _positive),
    )


@dataclass
class ElectrostaticConfig:
    """Electrostatic field of the development gap (Eqs. 32-38)."""

    enabled: bool = field(default=True, metadata=_meta("apply q E to charged particles"))
    half_period: float = field(
        default=200e-6, metadata=_meta("L: half period of the image pattern", "m", _positive)
    )
    image_half_width: float = field(
        default=30e-6, metadata=_meta("b: half width of the image area", "m", _positive)
    )
    gap: float = field(
        default=200e-6, metadata=_meta("h: OPC to roll gap (roll at y = h)", "m", _positive)
    )
    v_charge: float = field(
        default=500.0, metadata=_meta("V_ch: OPC potential outside the image area", "V")
    )
    n_terms: int = field(
        default=50, metadata=_meta("number of Fourier terms (Eq. 32)", "", _positive)
    )
    method: Literal["recurrence", "direct"] = field(
        default="recurrence",
        metadata=_meta(
            "'direct' evaluates cos/sin/exp per term, 'recurrence' builds them from their "
            "first powers (same sum, far fewer transcendentals)"
        ),
    )
    v_high: float = field(default=1200.0, metadata=_meta("roll voltage, high level", "V"))
    v_low: float = field(default=-300.0, metadata=_meta("roll voltage, low level", "V"))
    frequency: float = field(
        default=2000.0, metadata=_meta("roll voltage frequency", "Hz", _positive)
    )
    duty: float = field(
        default=0.3, metadata=_meta("fraction of a period at v_high", "", _fraction)
    )
    high_first: bool = field(
        default=True, metadata=_meta("each period starts with the v_high part")
    )
    periods: int | None = field(
        default=None,
        metadata=_meta(
            "run this many periods of the roll voltage (sets the end time)", "", _positive
        ),
    )


@dataclass
class DragConfig:
    """Stokes air drag F = -6 pi mu_air r v (beyond the paper)."""

    air_viscosity: float = field(
        default=1.81e-5, metadata=_meta("dynamic viscosity of air", "Pa s", _positive)
    )


@dataclass
class ForcesConfig:
    """Body forces. Each is compiled in only when present."""

    gravity: list[float] | None = field(
        default=None, metadata=_meta("gravity vector [gx, gy] (none: no gravity)", "m/s^2")
    )
    electrostatic: ElectrostaticConfig | None = field(
        default=None, metadata=_meta("electrostatic development field (Eqs. 32-38)")
    )
    drag: DragConfig | None = field(default=None, metadata=_meta("Stokes air drag"))


@dataclass
class WallConfig:
    """A straight wall: kind 'halfplane' (point + inward normal) or 'segment' (p0, p1)."""

    kind: Literal["halfplane", "segment"] = field(metadata=_meta("wall type"))
    material: str = field(metadata=_meta("material name of the wall"))
    name: str | None = field(
        default=None, metadata=_meta("label (the toner scene uses 'opc' and 'roll')")
    )
    point: list[float] | None = field(
        default=None, metadata=_meta("halfplane: a point on its surface", "m")
    )
    normal: list[float] | None = field(
        default=None, metadata=_meta("halfplane: normal pointing into the free side")
    )
    p0: list[float] | None = field(default=None, metadata=_meta("segment: first end", "m"))
    p1: list[float] | None = field(default=None, metadata=_meta("segment: second end", "m"))


@dataclass
class VesselConfig:
    """Shorthand for an open-topped box: a floor and two side walls (half-planes)."""

    xmin: float = field(metadata=_meta("inner left wall position", "m"))
    xmax: float = field(metadata=_meta("inner right wall position", "m"))
    floor: float = field(default=0.0, metadata=_meta("floor height", "m"))
    material: str = field(default="wall", metadata=_meta("wall material name"))


@dataclass
class DomainConfig:
    """Simulation box used for binning and drawing; particles may leave it (binning clamps)."""

    xmin: float | None = field(default=None, metadata=_meta("left edge", "m"))
    xmax: float | None = field(default=None, metadata=_meta("right edge", "m"))
    ymin: float | None = field(default=None, metadata=_meta("bottom edge", "m"))
    ymax: float | None = field(default=None, metadata=_meta("top edge", "m"))
    periodic_x: bool = field(default=False, metadata=_meta("periodic in x with period xmax - xmin"))


@dataclass
class Distribution:
    """A random variable: normal or lognormal (median and sigma of log), clipped to [min, max]."""

    distribution: Literal["normal", "lognormal"] = field(metadata=_meta("law"))
    mean: float | None = field(default=None, metadata=_meta("normal: mean"))
    std: float | None = field(default=None, metadata=_meta("normal: standard deviation"))
    median: float | None = field(default=None, metadata=_meta("lognormal: median"))
    sigma: float | None = field(default=None, metadata=_meta("lognormal: sigma of ln"))
    min: float | None = field(default=None, metadata=_meta("lower clip"))
    max: float | None = field(default=None, metadata=_meta("upper clip"))


@dataclass
class ParticleGroup:
    """A set of particles: kind 'pour', 'layer', 'list' or 'csv' (see docs/scene_keys.md)."""

    kind: Literal["pour", "layer", "list", "csv"] = field(metadata=_meta("how to make them"))
    material: str | None = field(
        default=None, metadata=_meta("material name (list/csv rows may name their own)")
    )
    count: int | None = field(
        default=None, metadata=_meta("pour/layer: number of particles", "", _positive)
    )
    radii: list[float] | None = field(
        default=None, metadata=_meta("pour/layer: radii to draw from", "m")
    )
    fractions: list[float] | None = field(
        default=None, metadata=_meta("pour/layer: number fraction of each radius")
    )
    radius_distribution: Distribution | None = field(
        default=None, metadata=_meta("pour/layer: radius drawn from a distribution", "m")
    )
    region: list[float] | None = field(
        default=None,
        metadata=_meta("pour: [xmin, ymin, xmax, ymax] box the particles are placed in", "m"),
    )
    velocity: list[float] | None = field(
        default=None, metadata=_meta("pour/layer: initial velocity [vx, vy]", "m/s")
    )
    surface_y: float | None = field(
        default=None, metadata=_meta("layer: height of the surface the layer rests on", "m")
    )
    side: Literal["below", "above"] = field(
        default="below", metadata=_meta("layer: particles hang below or sit above surface_y")
    )
    x_range: list[float] | None = field(
        default=None, metadata=_meta("layer: [xmin, xmax] covered by the layer", "m")
    )
    gap: float = field(
        default=0.0, metadata=_meta("layer: clearance between neighbours", "m", _non_negative)
    )
    charge_to_mass: float | None = field(
        default=None,
        metadata=_meta("Q/M of every particle (20 uC/g = 0.02 C/kg)", "C/kg"),
    )
    charge_to_mass_distribution: Distribution | None = field(
        default=None, metadata=_meta("Q/M drawn per particle from a distribution", "C/kg")
    )
    items: list[dict[str, Any]] | None = field(
        default=None,
        metadata=_meta("list: rows {x, y, radius, vx, vy, omega, material, charge} (SI units)"),
    )
    file: str | None = field(
        default=None,
        metadata=_meta(
            "csv: path (relative to the scene file) with a header row of the same "
            "columns as list items"
        ),
    )


@dataclass
class OutputConfig:
    """What a run writes."""

    dir: str | None = field(
        default=None, metadata=_meta("output folder (default renders/<scene name>)")
    )
    frames: int = field(
        default=100, metadata=_meta("number of frames over the run (PNG + video)", "", _positive)
    )
    timeseries_samples: int = field(
        default=500, metadata=_meta("rows of timeseries.csv over the run", "", _positive)
    )
    image_width: int = field(default=800, metadata=_meta("frame width", "px", _positive))
    fps: int = field(default=25, metadata=_meta("video frames per second", "1/s", _positive))
    png: bool = field(default=True, metadata=_meta("write PNG frames"))
    video: bool = field(default=True, metadata=_meta("write the MP4 video"))
    state: bool = field(default=True, metadata=_meta("write state_final.npz"))


@dataclass
class SceneConfig:
    """A whole scene."""

    simulation: SimulationConfig = field(metadata=_meta("time stepping"))
    materials: dict[str, MaterialConfig] = field(metadata=_meta("named materials"))
    friction: dict[str, float] = field(
        metadata=_meta(
            "Coulomb friction coefficient per material pair, keys 'a/b' (order free); every "
            "pair that can touch must be given"
        )
    )
    particles: list[ParticleGroup] = field(metadata=_meta("particle groups"))
    name: str = field(default="scene", metadata=_meta("scene name (default output folder)"))
    walls: list[WallConfig] = field(default_factory=list, metadata=_meta("straight walls"))
    vessel: VesselConfig | None = field(default=None, metadata=_meta("vessel shorthand"))
    domain: DomainConfig = field(default_factory=DomainConfig, metadata=_meta("simulation box"))
    contact: ContactConfig = field(default_factory=ContactConfig, metadata=_meta("contact law"))
    forces: ForcesConfig = field(default_factory=ForcesConfig, metadata=_meta("body forces"))
    output: OutputConfig = field(default_factory=OutputConfig, metadata=_meta("outputs"))
    base_dir: str = field(
        default=".", metadata=_meta("folder relative paths are taken from (set on load)")
    )

    def all_walls(self) -> list[WallConfig]:
        """Explicit walls plus those of the vessel shorthand."""
        walls = list(self.walls)
        if self.vessel is not None:
            v = self.vessel
            walls += [
                WallConfig("halfplane", v.material, point=[0.0, v.floor], normal=[0.0, 1.0]),
                WallConfig("halfplane", v.material, point=[v.xmin, 0.0], normal=[1.0, 0.0]),
                WallConfig("halfplane", v.material, point=[v.xmax, 0.0], normal=[-1.0, 0.0]),
            ]
        return walls

    def friction_of(self, a: str, b: str) -> float:
        """mu for the pair of materials a and b."""
        for key in (f"{a}/{b}", f"{b}/{a}"):
            if key in self.friction:
                return self.friction[key]
        raise SceneError("friction", f"no coefficient for the pair '{a}/{b}'")


# ----------------------------------------------------------------------------- generic loader


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp) if a is not type(None))
    if origin is list:
        return f"list of {_type_name(typing.get_args(tp)[0])}"
    if origin is dict:
        return f"mapping of {_type_name(typing.get_args(tp)[1])}"
    if dataclasses.is_dataclass(tp):
        return "mapping"
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, args[0], path)
    if origin is Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise SceneError(
                path, f"got {value!r}; valid values are {', '.join(map(repr, choices))}"
            )
        return value
    if origin is list:
        if not isinstance(value, list):
            raise SceneError(path, f"got {value!r}; expected a list")
        (item_tp,) = typing.get_args(tp)
        return [_convert(v, item_tp, f"{path}.{i}") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise SceneError(path, f"got {value!r}; expected a mapping")
        _, val_tp = typing.get_args(tp)
        return {str(k): _convert(v, val_tp, f"{path}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, path)
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(path, f"got {value!r}; expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise SceneError(path, f"got {value!r}; expected an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(path, f"got {value!r}; expected a number")
        if not math.isfinite(value):
            raise SceneError(path, f"got {value!r}; expected a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise SceneError(path, f"got {value!r}; expected a string")
        return value
    raise TypeError(f"unsupported schema type {tp!r} at {path}")


def _build(cls: Any, raw: Any, path: str) -> Any:
    if not isinstance(raw, dict):
        raise SceneError(path, f"got {raw!r}; expected a mapping")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise SceneError(
            f"{where}{unknown[0]}",
            f"unknown key; valid keys here are {', '.join(sorted(fields))}",
        )
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name not in raw:
            no_default = (
                f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
            )
            if no_default:
                raise SceneError(sub, f"missing; expected {_type_name(hints[name])}")
            continue
        value = _convert(raw[name], hints[name], sub)
        check = f.metadata.get("check")
        if check is not None and value is not None:
            items = value if isinstance(value, list) else [value]
            for v in items:
                msg = check(v)
                if msg:
                    raise SceneError(sub, f"got {value!r}; {msg}")
        kwargs[name] = value
    return cls(**kwargs)


# ----------------------------------------------------------------------------- semantic checks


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


def _validate(s: SceneConfig) -> None:
    sim = s.simulation
    es0 = s.forces.electrostatic
    if sim.end_time is None and sim.steps is None and (es0 is None or es0.periods is None):
        raise SceneError(
            "simulation.end_time",
            "missing; give simulation.end_time, simulation.steps or forces.electrostatic.periods",
        )
    if not s.materials:
        raise SceneError("materials", "at least one material is required")
    for key, mu in s.friction.items():
        parts = key.split("/")
        if len(parts) != 2:
            raise SceneError(f"friction.{key}", "keys are 'materialA/materialB'")
        for p in parts:
            if p not in s.materials:
                raise SceneError(
                    f"friction.{key}",
                    f"unknown material '{p}'; defined: {', '.join(s.materials)}",
                )
        if mu < 0:
            raise SceneError(f"friction.{key}", f"got {mu}; must be >= 0")
    c = s.contact
    if c.normal == "linear" and c.linear_stiffness is None:
        raise SceneError("contact.linear_stiffness", "missing; required for normal: linear")
    if c.damping == "restitution" and c.restitution is None:
        raise SceneError("contact.restitution", "missing; required for damping: restitution")
    if c.max_capacity < c.capacity:
        raise SceneError("contact.max_capacity", "must be >= contact.capacity")
    if s.forces.gravity is not None:
        _vec2(s.forces.gravity, "forces.gravity")
    walls = s.all_walls()
    for i, w in enumerate(s.walls):
        p = f"walls.{i}"
        if w.material not in s.materials:
            raise SceneError(f"{p}.material", f"unknown material '{w.material}'")
        if w.kind == "halfplane":
            if w.point is None or w.normal is None:
                raise SceneError(p, "a halfplane needs point and normal")
            _vec2(w.point, f"{p}.point")
            _vec2(w.normal, f"{p}.normal")
            if math.hypot(*w.normal) == 0:
                raise SceneError(f"{p}.normal", "must not be zero")
        else:
            if w.p0 is None or w.p1 is None:
                raise SceneError(p, "a segment needs p0 and p1")
            _vec2(w.p0, f"{p}.p0")
            _vec2(w.p1, f"{p}.p1")
            if w.p0 == w.p1:
                raise SceneError(f"{p}.p1", "must differ from p0")
    if s.vessel is not None:
        if s.vessel.xmax <= s.vessel.xmin:
            raise SceneError("vessel.xmax", f"got {s.vessel.xmax}; must be > vessel.xmin")
        if s.vessel.material not in s.materials:
            raise SceneError("vessel.material", f"unknown material '{s.vessel.material}'")
    d = s.domain
    if d.periodic_x and (d.xmin is None or d.xmax is None or d.xmax <= d.xmin):
        raise SceneError("domain.periodic_x", "needs domain.xmin < domain.xmax")
    if d.periodic_x and any(w.kind == "segment" or (w.normal and w.normal[0] != 0) for w in walls):
        raise SceneError("domain.periodic_x", "only horizontal half-plane walls are allowed")
    es = s.forces.electrostatic
    if es is not None:
        if es.image_half_width >= es.half_period:
            raise SceneError(
                "forces.electrostatic.image_half_width",
                f"got {es.image_half_width}; must be < half_period = {es.half_period}",
            )
        if d.periodic_x:
            ratio = (d.xmax - d.xmin) / (2 * es.half_period)  # type: ignore[operator]
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise SceneError(
                    "domain.xmax",
                    f"the periodic width {d.xmax - d.xmin:g} m must be a whole number of field "  # type: ignore[operator]
                    f"periods 2 L = {2 * es.half_period:g} m",
                )
        if es.periods is not None:
            sim.end_time = es.periods / es.frequency
            sim.steps = None
    if not s.particles:
        raise SceneError("particles", "at least one particle group is required")
    for i, g in enumerate(s.particles):
        p = f"particles.{i}"
        if g.material is not None and g.material not in s.materials:
            raise SceneError(f"{p}.material", f"unknown material '{g.material}'")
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
                _check_distribution(
                    g.charge_to_mass_distribution, f"{p}.charge_to_mass_distribution"
                )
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
        if g.kind == "list" and not g.items:
            raise SceneError(f"{p}.items", "missing or empty")
        if g.kind == "csv" and not g.file:
            raise SceneError(f"{p}.file", "missing")


# ----------------------------------------------------------------------------- public API


def apply_overrides(raw: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` overrides (value parsed as YAML) to a raw scene dict.

    List entries are addressed by index (``particles.0.count=20``).
    """
    raw = copy.deepcopy(raw)
    for item in overrides:
        if "=" not in item:
            raise SceneError(item, "an override is written key.path=value")
        key, text = item.split("=", 1)
        value = yaml_load(text)
        parts = key.strip().split(".")
        node: Any = raw
        for j, part in enumerate(parts[:-1]):
            here = ".".join(parts[: j + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise SceneError(here, f"no list entry {part!r} (list has {len(node)})")
                node = node[int(part)]
            else:
                if part not in node or node[part] is None:
                    node[part] = {}
                node = node[part]
            if not isinstance(node, (dict, list)):
                raise SceneError(here, f"is {node!r}, not a mapping; cannot set {key}")
        last = parts[-1]
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise SceneError(key, f"no list entry {last!r}")
            node[int(last)] = value
        else:
            node[last] = value
    return raw


def load_scene(
    source: str | Path | dict[str, Any], overrides: list[str] | None = None
) -> SceneConfig:
    """Load and validate a scene from a YAML file path or a dict; raises SceneError."""
    base_dir = "."
    if isinstance(source, dict):
        raw = copy.deepcopy(source)
    else:
        path = Path(source)
        if not path.exists():
            raise SceneError("", f"scene file {str(path)!r} does not exist")
        try:
            raw = yaml_load(path.read_text())
        except yaml.YAMLError as exc:
            raise SceneError("", f"{path} is not valid YAML: {exc}") from exc
        base_dir = str(path.parent)
        if isinstance(raw, dict):
            raw.setdefault("name", path.stem)
    if not isinstance(raw, dict):
        raise SceneError("", "a scene is a mapping of sections (simulation, materials, ...)")
    raw.setdefault("base_dir", base_dir)
    raw = apply_overrides(raw, overrides or [])
    scene = _build(SceneConfig, raw, "")
    _validate(scene)
    return scene


def schema_markdown() -> str:
    """The reference of every scene key (type, unit, default, meaning) as Markdown."""
    lines = ["# Scene file keys", "", "Generated by `python -m taichi_dem --schema`.", ""]

    def emit(cls: Any, prefix: str, seen: set[Any]) -> None:
        if cls in seen:
            return
        seen.add(cls)
        lines.append(f"## `{prefix or 'top level'}`")
        lines.append("")
        lines.append((cls.__doc__ or "").strip())
        lines.append("")
        lines.append("| key | type | unit | default | meaning |")
        lines.append("|---|---|---|---|---|")
        hints = typing.get_type_hints(cls)
        nested = []
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING:
                default = "" if f.default is None else repr(f.default)
            elif f.default_factory is not dataclasses.MISSING:
                default = "(section)" if dataclasses.is_dataclass(f.default_factory) else "[]"
            else:
                default = "**required**"
            tp = hints[f.name]
            lines.append(
                f"| `{f.name}` | {_type_name(tp)} | {f.metadata.get('unit', '')} | {default} | "
                f"{f.metadata.get('doc', '')} |"
            )
            for a in [
                tp,
                *typing.get_args(tp),
                *sum((typing.get_args(x) for x in typing.get_args(tp)), ()),
            ]:
                if dataclasses.is_dataclass(a):
                    nested.append((a, f"{prefix}.{f.name}" if prefix else f.name))
        lines.append("")
        for a, p in nested:
            emit(a, p, seen)

    emit(SceneConfig, "", set())
    return "\n".join(lines)
