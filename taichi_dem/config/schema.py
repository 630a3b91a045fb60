"""Typed schema machinery: dataclass fields declared with ``field(metadata=_meta(...))`` are
checked and converted from raw YAML values, and the Markdown key reference is generated from
the same declarations."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal, Union

from .errors import SceneError

#: ``applies`` value meaning "any value other than false or null"
ON = "on"


def _meta(
    doc: str,
    unit: str = "",
    check: Any = None,
    applies: tuple[str | tuple[str, ...], tuple[Any, ...] | str] | None = None,
) -> dict[str, Any]:
    """Field metadata: meaning, SI unit, a range check returning an error text or None, and
    ``applies = (sibling key, values)``: the key has an effect only while that sibling of the
    same section has one of these values (``ON``: is neither false nor null; a tuple of keys:
    while any of them does); given otherwise, it is ignored with a warning (:func:`warn`): a
    value without effect is not an error, two values that set the same thing are."""
    return {"doc": doc, "unit": unit, "check": check, "applies": applies}


_GIVEN = "_scene_given_keys"
_WARNINGS = "_scene_warnings"


def warn(obj: Any, path: str, text: str) -> None:
    """Record a warning on a built section (or the scene): ``path: text``, a value that has no
    effect. Collected by :func:`warnings_of`; a run prints each once and lists them in
    summary.json."""
    obj.__dict__.setdefault(_WARNINGS, []).append(f"{path}: {text}" if path else text)


def warnings_of(obj: Any) -> list[str]:
    """Every warning recorded on ``obj`` and the sections under it, in key order, each once."""
    out: list[str] = []

    def walk(v: Any) -> None:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            out.extend(v.__dict__.get(_WARNINGS, ()))
            for f in dataclasses.fields(v):
                walk(getattr(v, f.name))
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)

    walk(obj)
    return list(dict.fromkeys(out))


def given(obj: Any, name: str) -> bool:
    """Whether key ``name`` of a section built by :func:`_build` was given (not null)."""
    return name in getattr(obj, _GIVEN, ())


def yaml_repr(value: Any) -> str:
    """A value as written in a scene file (true/false/null for Python's bool and None)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


@dataclasses.dataclass(frozen=True)
class Range:
    """A range check declared once for the loader and the JSON Schema: ``lo``/``hi`` bounds
    (``None``: none), open or closed; called with a value it returns the error text or None."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    text: str = ""

    def __call__(self, v: Any) -> str | None:
        ok = (self.lo is None or (v > self.lo if self.lo_open else v >= self.lo)) and (
            self.hi is None or (v < self.hi if self.hi_open else v <= self.hi)
        )
        return None if ok else self.text

    def json(self) -> dict[str, float]:
        """The range as JSON Schema keywords (draft 7)."""
        out: dict[str, float] = {}
        if self.lo is not None:
            out["exclusiveMinimum" if self.lo_open else "minimum"] = self.lo
        if self.hi is not None:
            out["exclusiveMaximum" if self.hi_open else "maximum"] = self.hi
        return out


@dataclasses.dataclass(frozen=True)
class Registered:
    """A check that a name is registered in a registry (``module:attribute``, imported when
    checked, so that a component registered before the scene is loaded is accepted). The
    JSON Schema says only that the value is a string: the registry may import Taichi, which
    the schema's generation does not."""

    registry: str

    def names(self) -> list[str]:
        import importlib

        module, attr = self.registry.split(":")
        return sorted(getattr(importlib.import_module(module), attr))

    def __call__(self, v: Any) -> str | None:
        names = self.names()
        return None if v in names else f"must be one of {', '.join(map(repr, names))}"


_positive = Range(lo=0, lo_open=True, text="must be > 0")
_non_negative = Range(lo=0, text="must be >= 0")
_fraction = Range(lo=0, hi=1, text="must be in [0, 1]")
_poisson = Range(lo=-1, hi=0.5, lo_open=True, hi_open=True, text="must be in (-1, 0.5)")
_restitution = Range(lo=0, hi=1, lo_open=True, text="must be in (0, 1]")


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
        # a mapping builds the section member, true/false the bool member (bool | Section)
        for a in args:
            if (isinstance(value, dict) and dataclasses.is_dataclass(a)) or (
                isinstance(value, bool) and a is bool
            ):
                return _convert(value, a, path)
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
    unknown = sorted(str(k) for k in raw if k not in fields)
    if unknown:
        where = f"{path}." if path else ""
        raise SceneError(
            f"{where}{unknown[0]}",
            f"unknown key; valid keys here are {', '.join(sorted(fields))}",
        )
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        no_default = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if name not in raw or (raw[name] is None and not no_default):  # null: the default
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
    obj = cls(**kwargs)
    obj.__dict__[_GIVEN] = frozenset(k for k, v in raw.items() if v is not None)
    _warn_without_effect(obj, fields, path)
    return obj


def _warn_without_effect(obj: Any, fields: dict[str, Any], path: str) -> None:
    """Warn about a given key whose ``applies`` condition (a sibling's value) does not hold:
    it has no effect and is ignored."""
    where = f"{path}." if path else ""
    for name, f in fields.items():
        applies = f.metadata.get("applies")
        if applies is None or not given(obj, name):
            continue
        keys, allowed = applies
        keys = (keys,) if isinstance(keys, str) else keys
        actual = [getattr(obj, k) for k in keys]
        if allowed == ON:
            ok = any(a is not None and a is not False for a in actual)
            valid = " or ".join(f"{k} on" for k in keys)
        else:
            ok = any(a in allowed for a in actual)
            valid = " or ".join(f"{k}: {yaml_repr(a)}" for k in keys for a in allowed)
        if not ok:
            now = ", ".join(f"{where}{k} = {_short(a)}" for k, a in zip(keys, actual))
            warn(
                obj,
                f"{where}{name}",
                f"got {yaml_repr(getattr(obj, name))}, which has no effect with {now}; ignored "
                f"({name} applies only with {valid}; remove it or set it to null to silence "
                "this)",
            )


def _short(value: Any) -> str:
    """A value for a message (a section by its key values)."""
    if dataclasses.is_dataclass(value):
        return "{" + ", ".join(f"{k}: {yaml_repr(v)}" for k, v in vars(value).items()
                               if not k.startswith("_")) + "}"  # fmt: skip
    return yaml_repr(value)


# ----------------------------------------------------------------------------- reference


def reference_markdown(root: Any) -> str:
    """The reference of every key under the dataclass ``root`` (type, unit, default, meaning)."""
    lines = [
        "# Scene file keys",
        "",
        "Generated by `python -m taichi_dem --schema`.",
        "",
        "A key given as `null` counts as not given: its default applies (`--set key=null` "
        "removes a value of the scene file). A key that has no effect under the other values "
        "(e.g. `contact.restitution` without `damping: restitution`, `count` on a `list` group, "
        "`forces.space_charge.refresh_every` with `enabled: false`) is ignored with a warning "
        "naming both keys, printed once and listed in `summary.json`. Two keys that set the "
        "same thing (a key given twice, `simulation.steps` beside `end_time` or "
        "`forces.electrostatic.periods`, `radii` beside `radius_distribution`) are an error "
        "naming both.",
        "",
    ]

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

    emit(root, "", set())
    return "\n".join(lines)


# ----------------------------------------------------------------------------- JSON Schema

#: the JSON Schema draft of :func:`json_schema` (the newest that YAML language servers read)
JSON_SCHEMA_DRAFT = "http://json-schema.org/draft-07/schema#"


def json_schema(root: Any, title: str, description: str = "") -> dict[str, Any]:
    """A JSON Schema (draft 7) of the mapping ``root`` describes, from the same declarations
    the loader reads: each key's type, enum of choices, range (:class:`Range` checks), unit,
    default and meaning; unknown keys are not allowed, keys without a default are required,
    and ``null`` is allowed where it means "the default". What the schema cannot say (cross-key
    rules, values without effect, files, geometry) is checked by the loader alone, which is
    therefore at least as strict: a scene it accepts is valid under this schema."""
    defs: dict[str, Any] = {}

    def of_type(tp: Any) -> dict[str, Any]:
        origin = typing.get_origin(tp)
        if origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            parts = [of_type(a) for a in args]
            return parts[0] if len(parts) == 1 else {"anyOf": parts}
        if origin is Literal:
            return {"enum": list(typing.get_args(tp))}
        if origin is list:
            return {"type": "array", "items": of_type(typing.get_args(tp)[0])}
        if origin is dict:
            return {"type": "object", "additionalProperties": of_type(typing.get_args(tp)[1])}
        if dataclasses.is_dataclass(tp):
            return {"$ref": f"#/definitions/{section(tp)}"}
        simple = {bool: "boolean", int: "integer", float: "number", str: "string"}
        if tp in simple:
            return {"type": simple[tp]}
        if tp is Any:
            return {}
        raise TypeError(f"json_schema: unsupported schema type {tp!r}")

    def with_range(s: dict[str, Any], check: Any) -> dict[str, Any]:
        if check is None:
            return s
        if isinstance(check, Registered):
            return s
        if not isinstance(check, Range):
            raise TypeError(f"json_schema: check {check!r} is not a Range (declare it as one)")
        if s.get("type") == "array":
            return {**s, "items": {**s["items"], **check.json()}}
        if "anyOf" in s:  # a number or a section: the range applies to the number
            return {"anyOf": [{**a, **check.json()} if "type" in a else a for a in s["anyOf"]]}
        return {**s, **check.json()}

    def nullable(s: dict[str, Any]) -> dict[str, Any]:
        if "enum" in s:
            return {**s, "enum": [*s["enum"], None]}
        if isinstance(s.get("type"), str) and set(s) <= {"type", "items"} | _RANGE_KEYS:
            return {**s, "type": [s["type"], "null"]}
        if set(s) == {"anyOf"}:
            return {"anyOf": [*s["anyOf"], {"type": "null"}]}
        return {"anyOf": [s, {"type": "null"}]}

    def properties(cls: Any) -> tuple[dict[str, Any], list[str]]:
        hints = typing.get_type_hints(cls)
        props: dict[str, Any] = {}
        required: list[str] = []
        for f in dataclasses.fields(cls):
            meta = f.metadata
            s = with_range(of_type(hints[f.name]), meta.get("check"))
            doc, unit = meta.get("doc", ""), meta.get("unit", "")
            has_default = not (
                f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
            )
            if has_default:
                s = nullable(s)  # null: the default applies
                if f.default is not dataclasses.MISSING and f.default is not None:
                    s["default"] = f.default
            else:
                required.append(f.name)
            text = f"{doc} [{unit}]" if unit else doc
            props[f.name] = {"description": text, **s, **({"x-unit": unit} if unit else {})}
        return props, required

    def section(cls: Any) -> str:
        name = cls.__name__
        if name not in defs:
            defs[name] = {}  # placeholder: a recursive reference finds it
            props, required = properties(cls)
            defs[name] = {
                "type": "object",
                "description": " ".join((cls.__doc__ or "").split()),
                "properties": props,
                "additionalProperties": False,
                **({"required": required} if required else {}),
            }
        return name

    props, required = properties(root)
    out: dict[str, Any] = {
        "$schema": JSON_SCHEMA_DRAFT,
        "title": title,
        "description": description or " ".join((root.__doc__ or "").split()),
        "type": "object",
        "properties": props,
        "additionalProperties": False,
    }
    if required:
        out["required"] = required
    out["definitions"] = dict(sorted(defs.items()))
    return out


_RANGE_KEYS = {"minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"}
