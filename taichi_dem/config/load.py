"""Loading a scene: a YAML file or a dict, ``key.path=value`` overrides, build and validate."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from .errors import SceneError
from .scene import SceneConfig
from .schema import _build, given, json_schema, reference_markdown, warnings_of
from .validate import _validate
from .yaml_io import load_yaml_file, yaml_load, yaml_problem

# ----------------------------------------------------------------------------- public API


def _parse_override(item: str) -> tuple[str, list[str], Any]:
    """``key.path=value`` -> (key, key parts, value parsed as YAML)."""
    if "=" not in item:
        raise SceneError(item, "an override is written key.path=value")
    key, text = item.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not all(parts):
        raise SceneError(key, f"--set {item!r}: the key is a dotted path like simulation.dt")
    try:
        value = yaml_load(text, key, f"in --set {item!r}")
    except yaml.YAMLError as exc:
        raise SceneError(
            key, f"--set {item!r}: the value is not valid YAML: {yaml_problem(exc)}"
        ) from None
    return key, parts, value


def _contains(value: Any, parts: list[str]) -> bool:
    """Whether the key path ``parts`` exists inside ``value`` (mappings and lists)."""
    for part in parts:
        if isinstance(value, dict) and part in value:
            value = value[part]
        elif isinstance(value, list) and part.isdigit() and int(part) < len(value):
            value = value[int(part)]
        else:
            return False
    return True


def _refuse_overlap(done: list[tuple[list[str], Any, str]], parts: list[str], item: str) -> None:
    """Refuse an override that sets (part of) what an earlier override set: one would be lost."""
    for p, value, earlier in done:
        n = min(len(p), len(parts))
        if p[:n] != parts[:n]:
            continue
        if len(parts) <= len(p):  # same key, or this one replaces the earlier one's parent
            raise SceneError(
                ".".join(p),
                f"--set {earlier!r} is replaced by the later --set {item!r}; give one of them",
            )
        if _contains(value, parts[len(p) :]):
            raise SceneError(
                ".".join(parts),
                f"--set {item!r} changes a value that --set {earlier!r} already gives; give "
                "it once",
            )


def apply_overrides(raw: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` overrides (value parsed as YAML) to a raw scene dict.

    List entries are addressed by index (``particles.0.count=20``). Two overrides of the same
    value (or of a value and its parent) are refused, since one of them would be lost.
    """
    raw = copy.deepcopy(raw)
    done: list[tuple[list[str], Any, str]] = []
    for item in overrides:
        key, parts, value = _parse_override(item)
        _refuse_overlap(done, parts, item)
        done.append((parts, value, item))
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
            node[int(last)] = copy.deepcopy(value)
        else:
            node[last] = copy.deepcopy(value)
    return raw


def load_scene(
    source: str | Path | dict[str, Any], overrides: list[str] | None = None
) -> SceneConfig:
    """Load and validate a scene from a YAML file path or a dict; raises SceneError.

    A file scene's ``name`` defaults to the file name and its ``base_dir`` to its folder.
    Values that have no effect are ignored; :func:`scene_warnings` lists them.
    """
    base_dir = "."
    stem = None
    if isinstance(source, dict):
        raw = copy.deepcopy(source)
    else:
        path = Path(source)
        raw = load_yaml_file(path, "scene file")
        base_dir = str(path.parent)
        stem = path.stem
    if not isinstance(raw, dict):
        raise SceneError("", "a scene is a mapping of sections (simulation, materials, ...)")
    raw = apply_overrides(raw, overrides or [])
    scene = _build(SceneConfig, raw, "")
    if stem is not None and not given(scene, "name"):
        scene.name = stem
    if not given(scene, "base_dir"):
        scene.base_dir = base_dir
    _validate(scene)
    resolved = copy.deepcopy(raw)
    resolved["name"] = scene.name
    if any(g.kind == "csv" for g in scene.particles):
        resolved["base_dir"] = str(Path(scene.base_dir).resolve())
    scene.__dict__[SOURCE] = resolved
    return scene


#: the resolved raw scene (overrides applied, name and base_dir set) kept on a loaded scene
SOURCE = "_scene_source"


def scene_warnings(scene: SceneConfig) -> list[str]:
    """The warnings of a loaded scene: one line per value that has no effect under the other
    values (it is ignored), naming both keys. A run prints each once and lists them in
    summary.json."""
    return warnings_of(scene)


def scene_source(scene: SceneConfig) -> dict[str, Any]:
    """The raw mapping a loaded scene was built from (load_scene of it gives the same scene)."""
    src = scene.__dict__.get(SOURCE)
    if src is None:
        raise ValueError("scene_source: the scene was not made by load_scene")
    return copy.deepcopy(src)


def schema_markdown() -> str:
    """The reference of every scene key (type, unit, default, meaning) as Markdown."""
    return reference_markdown(SceneConfig)


def schema_json() -> str:
    """The JSON Schema (draft 7) of scene files, from the same declarations as the loader and
    the Markdown reference; editors with a YAML language server validate and complete scene
    files against it (docs/user-guide/scene.schema.json)."""
    import json

    doc = json_schema(
        SceneConfig,
        "taichi_dem scene file",
        "A taichi_dem scene (SI units). Generated by `python -m taichi_dem --schema json` from "
        "the declarations in taichi_dem/config; the loader checks more than this schema can "
        "say (cross-key rules, files, geometry) and warns about values without effect. "
        "Reference: docs/user-guide/scene_keys.md.",
    )
    return json.dumps(doc, indent=1)
