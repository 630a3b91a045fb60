"""Quantities as people read them: the name and SI unit of a scene key (from the scene's own
declarations) or of a summary figure (from its key's unit suffix), and the unit to show it in.

Values are stored in SI everywhere; plots show them in the unit of the field: a toner's mass
in ng, a developed layer in mg/cm^2, a radius in um, a voltage in V. :func:`axis_label` gives
both the label and the factor that turns SI values into the shown unit.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterable
from typing import Any

__all__ = ["AS_DRAWN", "Quantity", "axis_label", "display_unit", "quantity"]

#: the declared unit of a distribution's parameters: that of the quantity the distribution
#: draws (m for radii, C/kg for Q/M), declared on the field that holds it
AS_DRAWN = "as drawn"


@dataclasses.dataclass(frozen=True)
class Quantity:
    """What a key measures: a short name and its SI unit ('' for a count or a ratio)."""

    name: str
    unit: str


#: SI units with the units a figure may be shown in (factor: shown value per SI value); the
#: first whose range holds the largest |value| is used (a unit listed alone is always used)
_SCALES: dict[str, list[tuple[str, float]]] = {
    "m": [("m", 1.0), ("mm", 1e3), ("µm", 1e6), ("nm", 1e9)],
    "kg": [("kg", 1.0), ("g", 1e3), ("mg", 1e6), ("µg", 1e9), ("ng", 1e12), ("pg", 1e15)],
    "s": [("s", 1.0), ("ms", 1e3), ("µs", 1e6), ("ns", 1e9)],
    "N": [("N", 1.0), ("mN", 1e3), ("µN", 1e6), ("nN", 1e9), ("pN", 1e12)],
    "Pa": [("GPa", 1e-9), ("MPa", 1e-6), ("kPa", 1e-3), ("Pa", 1.0)],
    "C": [("C", 1.0), ("mC", 1e3), ("µC", 1e6), ("nC", 1e9), ("pC", 1e12), ("fC", 1e15)],
    # the toner trade's units: developed layers in mg/cm^2, charge to mass in uC/g
    "kg/m^2": [("mg/cm²", 100.0)],
    "C/kg": [("µC/g", 1e3)],
    "m/s": [("m/s", 1.0), ("mm/s", 1e3)],
}

#: unit suffixes of summary.json keys (longest first) and the SI unit they stand for
_SUFFIXES = [
    ("_kg_m2", "kg/m^2"),
    ("_per_s", "1/s"),
    ("_kg", "kg"),
    ("_m", "m"),
    ("_s", "s"),
    ("_J", "J"),
    ("_C", "C"),
    ("_N", "N"),
    ("_V", "V"),
]


def display_unit(si_unit: str, values: Iterable[float] = ()) -> tuple[str, float]:
    """The unit to show SI values in and the factor to multiply them by: the largest unit in
    which the largest |value| is at least 1 (so 3.8e-11 kg shows as 38 ng), or the only unit
    of the trade (kg/m^2 as mg/cm^2); an unknown unit is shown as it is."""
    scales = _SCALES.get(si_unit)
    if not scales:
        return si_unit, 1.0
    if len(scales) == 1:
        return scales[0]
    finite = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    if not finite:
        return si_unit, 1.0
    big = max(finite)
    for unit, factor in scales:
        if big * factor >= 1.0 - 1e-12:
            return unit, factor
    return scales[-1]


def _scene_field(key: str) -> tuple[Any, str]:
    """The dataclass field a dotted scene key names (list indices and mapping names skipped:
    particles.0.count, materials.glass.density) and the unit of the field whose section holds
    it (a distribution's mean is in the unit of what it draws); (None, '') if none."""
    from .config import SceneConfig

    cls: Any = SceneConfig
    f = None
    outer_unit = ""
    item = False  # the part is an index of a list or a name in a mapping
    for part in key.split("."):
        if item:
            item = False
            continue
        if cls is None:
            return None, ""
        fields = {x.name: x for x in dataclasses.fields(cls)}
        if part not in fields:
            return None, ""
        if f is not None:
            outer_unit = f.metadata.get("unit", "")
        f = fields[part]
        tp = typing.get_type_hints(cls)[part]
        item = typing.get_origin(tp) in (list, dict)
        cls = _section_of(tp)
    return f, outer_unit


def _section_of(tp: Any) -> Any:
    """The dataclass inside a field's type (a section, a list or mapping of sections), or None."""
    for a in [
        tp,
        *typing.get_args(tp),
        *(x for t in typing.get_args(tp) for x in typing.get_args(t)),
    ]:
        if dataclasses.is_dataclass(a):
            return a
    return None


def quantity(key: str) -> Quantity:
    """The name and SI unit of a scene key (its declared meaning, cut at the first ';' or
    '(' and after the key's own name: 'v_high: roll voltage, high level', V) or of a summary
    figure (its path in words, the unit from its suffix: 'development, image area: mass',
    kg); a count or a ratio has no unit."""
    f, outer_unit = _scene_field(key)
    if f is not None:
        short = f.metadata.get("doc", "").split(";")[0].split(" (")[0].strip()
        short = short.split(":", 1)[1].strip() if ":" in short else short
        if len(short) > 40:  # a long meaning: its first words
            short = short[: short.rfind(" ", 0, 40)] + " ..."
        name = ".".join([p for p in key.split(".") if not p.isdigit()][-2:])
        unit = f.metadata.get("unit", "")
        return Quantity(
            f"{name}: {short}" if short else name, outer_unit if unit == AS_DRAWN else unit
        )
    parts = key.split(".")
    last, unit = parts[-1], ""
    for suffix, si in _SUFFIXES:
        if last.endswith(suffix) and len(last) > len(suffix):
            last, unit = last[: -len(suffix)], si
            break
    words = last.replace("_", " ")
    where = ", ".join(p.replace("_", " ") for p in parts[:-1])
    return Quantity(f"{where}: {words}" if where else words, unit)


def axis_label(key: str, values: Iterable[float] = ()) -> tuple[str, float]:
    """An axis label 'name (unit)' for key, with the unit chosen for values (SI), and the
    factor that turns the SI values into that unit."""
    q = quantity(key)
    unit, factor = display_unit(q.unit, list(values))
    return (f"{q.name} ({unit})" if unit else q.name), factor
