"""The JSON Schema of scene files (``python -m taichi_dem --schema json``) against the loader.

Reference: an independent validator, the ``jsonschema`` package (Draft7Validator), run on the
committed schema file that the shipped configs' modelines point to. The schema is generated
from the loader's own declarations, so the tests check what an editor would see: the file is
current, every shipped scene is valid under it, each bad scene in a set of typed, ranged,
enumerated, unknown and missing values is rejected by both at the same key, and the scenes the
loader accepts (with or without warnings) the schema accepts too (the loader is the stricter:
cross-key rules, files and geometry are its alone).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import typing
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from taichi_dem import SceneError, load_scene
from taichi_dem.cli import main
from taichi_dem.config import SceneConfig, apply_overrides, schema_json, schema_markdown
from taichi_dem.config.yaml_io import load_yaml_file

ROOT = Path(__file__).resolve().parent.parent
SCHEMA_FILE = ROOT / "docs" / "user-guide" / "scene.schema.json"
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
MODELINE = "# yaml-language-server: $schema="


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft7Validator:
    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


def test_schema_file_is_current(capsys):
    """The committed schema is what `python -m taichi_dem --schema json` prints (regenerate it
    with that command when a key changes)."""
    assert main(["--schema", "json"]) == 0
    printed = capsys.readouterr().out
    assert printed == schema_json() + "\n"
    assert SCHEMA_FILE.read_text() == printed, (
        "docs/user-guide/scene.schema.json is stale: python -m taichi_dem --schema json > "
        "docs/user-guide/scene.schema.json"
    )


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_config_is_valid_and_points_to_the_schema(path, validator):
    """Each shipped scene: its first line is the YAML language server's modeline naming the
    schema file by a path relative to the scene (the server's rule), the schema accepts it,
    and the loader loads it without a warning."""
    first = path.read_text().splitlines()[0]
    assert first.startswith(MODELINE), f"{path.name}: first line {first!r}"
    target = (path.parent / first[len(MODELINE) :].strip()).resolve()
    assert target == SCHEMA_FILE.resolve(), f"{path.name}: the modeline names {target}"
    errors = [e.message for e in validator.iter_errors(load_yaml_file(path, "scene file"))]
    assert errors == []
    from taichi_dem.config import scene_warnings

    assert scene_warnings(load_scene(path)) == []


PACKING = ROOT / "configs" / "packing.yaml"
TONER = ROOT / "configs" / "toner.yaml"
SPACE = ROOT / "configs" / "toner_space_charge.yaml"

#: (scene, overrides, the key path both must name): wrong types, ranges, choices, unknown and
#: missing keys, each the kind of error the schema can state
BAD = [
    (PACKING, ["simulation.dt='fast'"], "simulation.dt"),
    (PACKING, ["simulation.dt=-1e-6"], "simulation.dt"),
    (PACKING, ["simulation.dt=0"], "simulation.dt"),
    (PACKING, ["simulation.dt=null"], "simulation.dt"),
    (PACKING, ["simulation.dtt=1e-6"], "simulation"),
    (PACKING, ["simulation.precision=float16"], "simulation.precision"),
    (PACKING, ["simulation.end_time=null", "simulation.steps=true"], "simulation.steps"),
    (PACKING, ["simulation.end_time=null", "simulation.steps=2.5"], "simulation.steps"),
    (PACKING, ["simulation.guard=1"], "simulation.guard"),
    (PACKING, ["materials.particle.poisson_ratio=0.5"], "materials.particle.poisson_ratio"),
    (PACKING, ["materials.particle.density=0"], "materials.particle.density"),
    (PACKING, ["materials.particle.youngs_modulus=null"], "materials.particle.youngs_modulus"),
    (PACKING, ["particles.0.kind=heap"], "particles.0.kind"),
    (PACKING, ["particles.0.colour=red"], "particles.0"),
    (PACKING, ["particles.0.count=0"], "particles.0.count"),
    (PACKING, ["particles.0.radii=0.01"], "particles.0.radii"),
    (PACKING, ["contact.damping=viscous"], "contact.damping"),
    (PACKING, ["contact.restitution=0", "contact.damping=restitution"], "contact.restitution"),
    (PACKING, ["contact.tangential={stiffness: hooke}"], "contact.tangential"),
    (PACKING, ["contact.tangential=3"], "contact.tangential"),
    (PACKING, ["contact.rolling={damping_ratio: 0.3}"], "contact.rolling"),
    (PACKING, ["output.image_width=10"], "output.image_width"),
    (PACKING, ["output.frames=-1"], "output.frames"),
    (PACKING, ["walls=[{kind: halfplane, point: [0, 0], normal: [0, 1]}]"], "walls.0"),
    (PACKING, ["shape=round"], ""),
    (TONER, ["forces.electrostatic.method=fft"], "forces.electrostatic.method"),
    (TONER, ["forces.electrostatic.duty=1.5"], "forces.electrostatic.duty"),
    (SPACE, ["forces.space_charge.n_sub=5"], "forces.space_charge.n_sub"),
    (SPACE, ["forces.space_charge.refresh_every=0"], "forces.space_charge.refresh_every"),
    (SPACE, ["forces.space_charge.tolerance=1"], "forces.space_charge.tolerance"),
    (SPACE, ["forces.space_charge.depth=-1.0"], "forces.space_charge.depth"),
]


def _raw(scene: Path, overrides: list[str]) -> dict[str, Any]:
    return apply_overrides(load_yaml_file(scene, "scene file"), overrides)


def _schema_path(error: jsonschema.ValidationError) -> str:
    """The key path of the deepest error (as the loader writes it: dots, list indices)."""
    best = jsonschema.exceptions.best_match([error])
    while best.context:
        best = min(best.context, key=lambda e: -len(e.absolute_path))
    return ".".join(str(p) for p in best.absolute_path)


@pytest.mark.parametrize("scene,overrides,key", BAD, ids=lambda v: str(v)[:40])
def test_bad_scene_rejected_by_both_at_the_same_key(scene, overrides, key, validator):
    """Both reject; the loader's one-line error names the key path, and the schema's error
    lies at that path or at its section (an unknown key is an error of its section in JSON
    Schema, additionalProperties)."""
    raw = _raw(scene, overrides)
    errors = list(validator.iter_errors(raw))
    assert errors, f"the schema accepts {overrides}"
    with pytest.raises(SceneError) as info:
        load_scene(copy.deepcopy(raw) | {"name": "bad"})
    loader_path = info.value.path
    assert loader_path.startswith(key), (loader_path, key)
    paths = [_schema_path(e) for e in errors]
    assert any(loader_path == p or loader_path.startswith(p + ".") or p == key for p in paths), (
        loader_path,
        paths,
    )


#: scenes the loader accepts, some with values without effect (warnings)
GOOD = [
    (PACKING, []),
    (PACKING, ["particles.0.kind=list", "particles.0.items=[{x: 0.0, y: 0.1, radius: 0.01}]"]),
    (PACKING, ["contact.restitution=0.8", "output.video=false", "contact.tangential=false"]),
    (PACKING, ["contact.tangential={stiffness: mindlin}", "simulation.steps=null"]),
    (PACKING, ["contact.damping=null", "output=null", "simulation.end_time=2.0"]),
    (PACKING, ["simulation.end_time=null", "simulation.steps=4.0"]),
    (TONER, ["forces.electrostatic.enabled=false"]),
    (SPACE, ["forces.space_charge.enabled=false"]),
    (SPACE, ["contact.adhesion={pull_off_force: 1.0e-9}"]),
]


@pytest.mark.parametrize("scene,overrides", GOOD, ids=lambda v: str(v)[:40])
def test_scene_the_loader_accepts_is_valid(scene, overrides, validator):
    """The loader accepts the scene (warnings allowed), so the schema must: no false
    rejection in an editor."""
    load_scene(scene, overrides)
    errors = [
        f"{list(e.absolute_path)}: {e.message}"
        for e in validator.iter_errors(_raw(scene, overrides))
    ]
    assert errors == []


def _fields(cls: Any, prefix: str = "", seen: set | None = None) -> list[tuple[str, str, Any]]:
    """(section path, key, dataclass field) of every key reachable from cls, found by walking
    the dataclasses themselves (not the generators' code); a section used in two places (a
    distribution of radii and of Q/M) is documented at the first."""
    seen = set() if seen is None else seen
    if cls in seen:
        return []
    seen.add(cls)
    out = []
    hints = typing.get_type_hints(cls)
    nested = []
    for f in dataclasses.fields(cls):
        out.append((prefix, f.name, f))
        tp = hints[f.name]
        args = typing.get_args(tp)
        for a in [tp, *args, *(x for t in args for x in typing.get_args(t))]:
            if dataclasses.is_dataclass(a):
                nested.append((a, f"{prefix}.{f.name}" if prefix else f.name))
    for a, p in nested:
        out += _fields(a, p, seen)
    return out


def test_every_key_is_documented_in_both_references():
    """Every key of every section (walked from SceneConfig's dataclasses) has a row in its
    section of the Markdown reference, with its unit, and a property with the same meaning and
    unit in the JSON Schema's definition of its section."""
    md = schema_markdown()
    schema = json.loads(schema_json())
    seen = set()
    for section, key, f in _fields(SceneConfig):
        head = f"## `{section or 'top level'}`"
        assert head in md, head
        part = md.split(head, 1)[1].split("\n## ", 1)[0]
        unit = f.metadata.get("unit", "")
        doc = f.metadata.get("doc", "")
        assert f"| `{key}` |" in part and f"| {unit} |" in part and doc in part, (section, key)
        seen.add((section, key))
    for name, d in schema["definitions"].items():
        for key, prop in d["properties"].items():
            assert prop["description"].split(" [")[0] in md, (name, key)
    assert len(seen) == sum(len(d["properties"]) for d in schema["definitions"].values()) + len(
        schema["properties"]
    ), "a key of the JSON Schema is not in the dataclasses, or one is missing from it"
