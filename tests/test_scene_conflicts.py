"""Scene inputs that conflict are refused on load; inputs without effect are warned about.

Reference for every test here: the scene-file rule (docs/user-guide/scene_keys.md, top). Two
keys that set the same thing (a key given twice, steps beside periods, radii beside
radius_distribution, ...) are an error whose one-line message names both keys (or both
positions) and what to do; the CLI exits with code 2 before writing output. A key without
effect under the other values is ignored with a one-line warning naming both keys, printed
once and listed in summary.json (the project brief's rule: no-effect values warn, conflicts
are errors).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from taichi_dem import SceneError, load_scene
from taichi_dem.cli import main
from taichi_dem.config import scene_warnings
from taichi_dem.generate import build_particles

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "configs" / "packing.yaml"
TONER = ROOT / "configs" / "toner.yaml"

MAT = {"youngs_modulus": 1e9, "poisson_ratio": 0.3, "density": 2000.0}
ROW = {"x": 0.0, "y": 0.0, "radius": 0.01}
FIELD = {"electrostatic": {"half_period": 0.1, "image_half_width": 0.01}}


def _scene(group: dict[str, Any], **sections: Any) -> dict[str, Any]:
    """A minimal scene of material 'p' with one particle group."""
    s: dict[str, Any] = {
        "simulation": {"dt": 1e-6, "steps": 10},
        "materials": {"p": dict(MAT)},
        "friction": {"p/p": 0.3},
        "particles": [group],
    }
    s.update(copy.deepcopy(sections))
    return s


def _list(**keys: Any) -> dict[str, Any]:
    return {"kind": "list", "material": "p", "items": [dict(ROW)], **keys}


def _pour(**keys: Any) -> dict[str, Any]:
    return {
        "kind": "pour",
        "material": "p",
        "count": 3,
        "radii": [0.01],
        "region": [0.0, 0.0, 1.0, 1.0],
        **keys,
    }


def _layer(**keys: Any) -> dict[str, Any]:
    return {
        "kind": "layer",
        "material": "p",
        "count": 3,
        "radii": [0.01],
        "surface_y": 0.0,
        "x_range": [0.0, 1.0],
        **keys,
    }


def _csv(tmp: Path, text: str = "x,y,radius\n0,0,0.01\n", **keys: Any) -> dict[str, Any]:
    (tmp / "p.csv").write_text(text)
    return {"kind": "csv", "material": "p", "file": str(tmp / "p.csv"), **keys}


def _refused(scene: Any, *parts: str, overrides: list[str] | None = None) -> str:
    """Load (and build the particles of) a scene; return the SceneError text, which must
    contain every part."""
    with pytest.raises(SceneError) as info:
        build_particles(load_scene(scene, overrides))
    text = str(info.value)
    for part in parts:
        assert part in text, text
    assert "\n" not in text
    return text


def _warned(scene: Any, *parts: str, overrides: list[str] | None = None) -> str:
    """Load (and build the particles of) a scene: it loads, with exactly one warning, one line
    holding every part; return it."""
    s = load_scene(scene, overrides)
    build_particles(s)
    ws = scene_warnings(s)
    assert len(ws) == 1, ws
    for part in parts:
        assert part in ws[0], ws[0]
    assert "\n" not in ws[0]
    return ws[0]


def _cli_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path, *args: str) -> str:
    """Run the CLI; it must exit with 2, write nothing and print one 'scene error' line."""
    out = tmp_path / "out"
    rc = main([*args, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert not out.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("scene error: "), err
    return lines[0]


# ----------------------------------------------------------------------------- YAML duplicates


def test_duplicate_key_in_a_group_names_path_and_both_lines(tmp_path, capsys):
    """A key given twice in one particle group (PyYAML keeps the last) is refused with its key
    path and both line numbers."""
    path = tmp_path / "dup.yaml"
    path.write_text(
        PACKING.read_text().replace("    count: 149\n", "    count: 149\n    count: 20\n")
    )
    lines = path.read_text().splitlines()
    first = lines.index("    count: 149") + 1
    err = _cli_refused(capsys, tmp_path, str(path))
    assert f"particles.0.count: given twice, at lines {first} and {first + 1} of {path}" in err
    assert "remove or rename one of them" in err


def test_duplicate_section_names_both_lines(tmp_path):
    """A second 'particles:' section (the first group would vanish) is refused with both line
    numbers."""
    text = yaml.safe_dump(_scene(_list()), sort_keys=False)
    text += "particles:\n- {kind: list, material: p, items: [{x: 1, y: 0, radius: 0.01}]}\n"
    path = tmp_path / "two.yaml"
    path.write_text(text)
    lines = path.read_text().splitlines()
    a, b = (i + 1 for i, line in enumerate(lines) if line.startswith("particles:"))
    _refused(path, f"particles: given twice, at lines {a} and {b}")


def test_duplicate_key_inside_a_list_item(tmp_path):
    """A duplicate inside a flow mapping of a list item names the item's key path."""
    path = tmp_path / "item.yaml"
    text = yaml.safe_dump(_scene(_list()), sort_keys=False)
    path.write_text(text.replace("items:", "items: [{x: 0, x: 1, y: 0, radius: 0.01}]\n  old:"))
    _refused(path, "particles.0.items.0.x: given twice, at line")


def test_duplicate_key_in_a_set_value(tmp_path, capsys):
    """A duplicate inside a --set value names the key path and both columns of the value."""
    err = _cli_refused(
        capsys, tmp_path, str(PACKING), "--set", "contact={damping: none, damping: critical}"
    )
    assert "contact.damping: given twice, at columns 2 and 17 in --set" in err


def test_yaml_merge_keys_may_override():
    """'<<: *base' followed by an explicit key is YAML's override, not a duplicate."""
    from taichi_dem.config import yaml_load

    assert yaml_load("b: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n")["c"] == {"x": 3, "y": 2}


# ----------------------------------------------------------------------------- run length


@pytest.mark.parametrize(
    "override,key",
    [
        ("simulation.steps=100", "simulation.steps"),
        ("simulation.end_time=1e-4", "simulation.end_time"),
    ],
)
def test_steps_or_end_time_beside_periods(tmp_path, capsys, override, key):
    """simulation.steps or end_time given while forces.electrostatic.periods sets the run
    length is refused naming both keys and how to drop periods."""
    err = _cli_refused(capsys, tmp_path, str(TONER), "--set", override)
    assert f"{key}: got " in err
    assert "while forces.electrostatic.periods = 1 sets the run length" in err
    assert "--set forces.electrostatic.periods=null" in err


def test_periods_in_file_beside_steps_in_file(tmp_path):
    """The same conflict with both keys in the scene file."""
    s = yaml.safe_load(TONER.read_text())
    s["simulation"]["steps"] = 10
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(s))
    _refused(path, "simulation.steps: got 10 while forces.electrostatic.periods = 1")


def test_steps_beside_end_time():
    """steps and end_time both given (steps used to win silently) are refused."""
    _refused(
        PACKING,
        "simulation.steps: got 5 beside simulation.end_time = 0.55; give one of them",
        overrides=["simulation.steps=5"],
    )
    assert (
        load_scene(PACKING, ["simulation.end_time=null", "simulation.steps=5"]).simulation.n_steps
        == 5
    )


def test_end_time_shorter_than_one_step():
    """An end time below one step (it used to announce 0 steps and run 1) names end_time and
    dt; so does a periods / frequency below one step."""
    _refused(
        PACKING,
        "simulation.end_time: got 1e-06 s, shorter than one step simulation.dt = 2.5e-06 s",
        overrides=["simulation.end_time=1e-6"],
    )
    _refused(
        TONER,
        "forces.electrostatic.periods: 1 period(s) at frequency 1e+09 Hz last 1e-09 s, shorter "
        "than one step simulation.dt = 1e-08 s",
        overrides=["forces.electrostatic.frequency=1e9"],
    )
    assert load_scene(PACKING, ["simulation.end_time=2.5e-6"]).simulation.n_steps == 1


# ----------------------------------------------------------------------------- group kinds


LIST_ONLY_WRONG = [
    ("velocity", [1.0, 0.0]),
    ("count", 5),
    ("radii", [0.01]),
    ("fractions", [1.0]),
    ("radius_distribution", {"distribution": "normal", "mean": 0.01, "std": 0.0}),
    ("region", [0.0, 0.0, 1.0, 1.0]),
    ("surface_y", 0.0),
    ("side", "above"),
    ("x_range", [0.0, 1.0]),
    ("gap", 0.0),
    ("charge_to_mass_distribution", {"distribution": "normal", "mean": 0.02, "std": 0.0}),
    ("file", "p.csv"),
]


@pytest.mark.parametrize("key,value", LIST_ONLY_WRONG)
def test_pour_layer_and_csv_keys_on_a_list_group(key, value):
    """Every pour/layer/csv key on a list group has no effect: one warning naming the key and
    the kind; the group is the list's one row."""
    _warned(
        _scene(_list(**{key: value}), forces=FIELD),
        f"particles.0.{key}: got ",
        "which has no effect with particles.0.kind = 'list'; ignored",
        f"({key} applies only with kind: ",
    )
    s = load_scene(_scene(_list(**{key: value}), forces=FIELD))
    assert build_particles(s).n == 1


@pytest.mark.parametrize("key,value", [("velocity", [1.0, 0.0]), ("count", 5), ("items", [ROW])])
def test_wrong_keys_on_a_csv_group(tmp_path, key, value):
    """velocity, count and items on a csv group: one warning each."""
    _warned(
        _scene(_csv(tmp_path, **{key: value})),
        f"particles.0.{key}: got ",
        "which has no effect with particles.0.kind = 'csv'",
    )


@pytest.mark.parametrize("key,value", [("items", [ROW]), ("file", "p.csv")])
def test_list_and_csv_keys_on_a_pour_group(key, value):
    """items and file on a pour group: one warning; the pour's 3 particles are made."""
    _warned(_scene(_pour(**{key: value})), f"particles.0.{key}: got ", "kind = 'pour'")
    assert build_particles(load_scene(_scene(_pour(**{key: value})))).n == 3


@pytest.mark.parametrize(
    "key,value", [("surface_y", 0.0), ("side", "below"), ("x_range", [0.0, 1.0]), ("gap", 0.0)]
)
def test_layer_keys_on_a_pour_group(key, value):
    """Layer-only keys on a pour group warn (also a value equal to the default)."""
    _warned(
        _scene(_pour(**{key: value})),
        f"particles.0.{key}: got ",
        "which has no effect with particles.0.kind = 'pour'",
        f"({key} applies only with kind: 'layer'; remove it or set it to null to silence this)",
    )


def test_pour_key_on_a_layer_group():
    """The pour region on a layer group warns."""
    _warned(
        _scene(_layer(region=[0.0, 0.0, 1.0, 1.0])),
        "particles.0.region: got [0.0, 0.0, 1.0, 1.0], which has no effect with "
        "particles.0.kind = 'layer'",
    )


def test_switching_a_group_to_list_needs_no_other_change():
    """The issue's case: --set particles.0.kind=list on the packing scene, with the pour's
    keys and simulation.seed left in place, loads; each key left without effect is one
    warning (count, radii, fractions, region, seed), and the group is the list's one row."""
    s = load_scene(
        PACKING,
        ["particles.0.kind=list", "particles.0.items=[{x: 0.0, y: 0.1, radius: 0.01}]"],
    )
    assert build_particles(s).n == 1
    ws = scene_warnings(s)
    keys = sorted(w.split(":", 1)[0] for w in ws)
    assert keys == sorted(
        [
            "simulation.seed",
            *(f"particles.0.{k}" for k in ("count", "radii", "fractions", "region")),
        ]
    ), ws
    assert all("has no effect" in w and "\n" not in w for w in ws)


def test_null_counts_as_not_given():
    """A key set to null is not given: --set particles.0.kind=list works once the pour keys
    are nulled."""
    nulls = [f"particles.0.{k}=null" for k in ("count", "radii", "fractions", "region")]
    s = load_scene(
        PACKING,
        [
            "particles.0.kind=list",
            *nulls,
            "particles.0.items=[{x: 0.0, y: 0.1, radius: 0.01}]",
            "simulation.seed=null",
        ],
    )
    assert build_particles(s).n == 1
    assert scene_warnings(s) == []


# ----------------------------------------------------------------------------- set twice


def test_item_charge_under_group_charge_to_mass():
    """A per-item charge under a group charge_to_mass (the group value used to win) is
    refused, naming both keys."""
    g = _list(charge_to_mass=0.02, items=[dict(ROW), {**ROW, "x": 0.5, "charge": 1e-9}])
    _refused(
        _scene(g, forces=FIELD),
        "particles.0.items.1.charge: got 1e-09 under particles.0.charge_to_mass = 0.02",
        "give one of them",
    )


def test_csv_row_charge_under_group_charge_to_mass(tmp_path, capsys):
    """The same for a CSV row, named by file and line; an empty cell is not a charge."""
    g = _csv(tmp_path, "x,y,radius,charge\n0,0,0.01,\n0.5,0,0.01,1e-9\n", charge_to_mass=0.02)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_scene(g, forces=FIELD)))
    err = _cli_refused(capsys, tmp_path, str(path))
    assert f"particles.0.file {tmp_path / 'p.csv'} line 3.charge: got '1e-9' under " in err
    assert "particles.0.charge_to_mass = 0.02" in err


@pytest.mark.parametrize(
    "keys,first,second",
    [
        (
            {"radius_distribution": {"distribution": "normal", "mean": 0.01, "std": 0.0}},
            "radii",
            "radius_distribution",
        ),
        (
            {
                "radii": None,
                "fractions": [1.0],
                "radius_distribution": {"distribution": "normal", "mean": 0.01, "std": 0.0},
            },
            "fractions",
            "radius_distribution",
        ),
        (
            {
                "charge_to_mass": 0.02,
                "charge_to_mass_distribution": {"distribution": "normal", "mean": 0.02, "std": 0},
            },
            "charge_to_mass",
            "charge_to_mass_distribution",
        ),
    ],
)
def test_value_beside_its_distribution(keys, first, second):
    """radii or fractions beside radius_distribution, charge_to_mass beside its distribution
    are refused naming both keys."""
    _refused(
        _scene(_pour(**keys), forces=FIELD),
        f"particles.0.{first}: got ",
        f"beside particles.0.{second}",
        "give one of them",
    )


def test_friction_pair_given_in_both_orders():
    """friction 'a/b' and 'b/a' (one of them silently unused) are refused naming both."""
    s = _scene(_list(), friction={"p/p": 0.3, "p/q": 0.1, "q/p": 0.2})
    s["materials"]["q"] = dict(MAT)
    _refused(s, "friction.q/p: the same pair as friction.p/q")


@pytest.mark.parametrize(
    "overrides,message",
    [
        (
            ["simulation.dt=1e-6", "simulation.dt=2e-6"],
            "simulation.dt: --set 'simulation.dt=1e-6' is replaced by the later --set "
            "'simulation.dt=2e-6'",
        ),
        (
            ["particles.0.count=20", "particles=[]"],
            "particles.0.count: --set 'particles.0.count=20' is replaced by the later --set "
            "'particles=[]'",
        ),
        (
            ["contact={damping: none}", "contact.damping=critical"],
            "contact.damping: --set 'contact.damping=critical' changes a value that --set "
            "'contact={damping: none}' already gives",
        ),
    ],
)
def test_overrides_that_overlap(overrides, message):
    """Two --set of the same value (or of a value and its parent) are refused; adding a new
    key inside an earlier --set mapping is fine."""
    _refused(PACKING, message, overrides=overrides)
    load_scene(PACKING, ["contact={damping: none}", "contact.skin=0.3"])


# ----------------------------------------------------------------------------- no effect


@pytest.mark.parametrize(
    "overrides,message",
    [
        (
            ["contact.restitution=0.8"],
            "contact.restitution: got 0.8, which has no effect with contact.damping = "
            "'critical'; ignored (restitution applies only with damping: 'restitution'; remove "
            "it or set it to null to silence this)",
        ),
        (
            ["contact.linear_stiffness=1e6"],
            "contact.linear_stiffness: got 1000000.0, which has no effect with contact.normal = "
            "'hertz'",
        ),
        (
            ["contact.tangential=false", "contact.rotation=true"],
            "contact.rotation: got true, which has no effect with contact.tangential = false, "
            "contact.rolling = null",
        ),
        (
            ["output.video=false", "output.fps=30"],
            "output.fps: got 30, which has no effect with output.video = false",
        ),
        (
            ["walls=[{kind: segment, p0: [0, 0], p1: [1, 0], normal: [0, 1], material: wall}]"],
            "walls.0.normal: got [0.0, 1.0], which has no effect with walls.0.kind = 'segment'",
        ),
        (
            [
                "walls=[{kind: halfplane, point: [0, 0], normal: [0, 1], p1: [1, 0], "
                "material: wall}]"
            ],
            "walls.0.p1: got [1.0, 0.0], which has no effect with walls.0.kind = 'halfplane'",
        ),
        (
            [
                "particles.0.radii=null",
                "particles.0.fractions=null",
                "particles.0.radius_distribution={distribution: normal, mean: 0.008, std: 0.001, "
                "median: 0.008}",
            ],
            "particles.0.radius_distribution.median: got 0.008, which has no effect with "
            "particles.0.radius_distribution.distribution = 'normal'",
        ),
        (
            ["particles.0.charge_to_mass=0.02"],
            "particles.0.charge_to_mass: got 0.02, which has no effect without an enabled "
            "forces.electrostatic field; ignored",
        ),
        (["base_dir=/tmp"], "base_dir: got '/tmp', which has no effect: no particles.*.file"),
    ],
)
def test_values_without_effect_on_packing(overrides, message):
    """Values that the chosen options make ineffective load with one warning naming both
    keys."""
    _warned(PACKING, message, overrides=overrides)


def test_clip_range_is_still_an_error():
    """A bad value is bad input whatever else is given: max below min of a distribution is
    refused."""
    _refused(
        PACKING,
        "particles.0.radius_distribution.max: got 0.007; must be >= "
        "particles.0.radius_distribution.min = 0.009",
        overrides=[
            "particles.0.radii=null",
            "particles.0.fractions=null",
            "particles.0.radius_distribution={distribution: normal, mean: 0.008, std: 0.001, "
            "min: 0.009, max: 0.007}",
        ],
    )


def test_turning_frames_off_needs_no_other_change():
    """The issue's sweep case: output.png and output.video false on the packing scene, whose
    file gives output.fps: 25, loads with one warning (fps has no effect); with fps not given
    there is none."""
    _warned(
        PACKING,
        "output.fps: got 25, which has no effect with output.video = false",
        overrides=["output.png=false", "output.video=false"],
    )
    s = load_scene(PACKING, ["output.png=false", "output.video=false", "output.fps=null"])
    assert scene_warnings(s) == []


def test_space_charge_keys_with_the_field_disabled():
    """The issue's sweep over forces.space_charge.enabled: the space-charge scene with
    enabled false loads; its refresh_every (and every other key of the field it gives) is one
    warning each, naming enabled."""
    s = load_scene(
        ROOT / "configs" / "toner_space_charge.yaml", ["forces.space_charge.enabled=false"]
    )
    ws = scene_warnings(s)
    assert any(
        w.startswith("forces.space_charge.refresh_every: got 8, which has no effect with "
                     "forces.space_charge.enabled = false")
        for w in ws
    ), ws  # fmt: skip
    assert all(w.startswith("forces.space_charge.") and "enabled = false" in w for w in ws), ws


def test_field_keys_with_the_field_disabled():
    """With forces.electrostatic.enabled false, field values warn; frequency warns unless it
    turns periods into time."""
    s = load_scene(TONER, ["forces.electrostatic.enabled=false"])
    ws = scene_warnings(s)
    gap = "forces.electrostatic.gap: got 0.0002, which has no effect with "
    assert any(w.startswith(gap + "forces.electrostatic.enabled = false") for w in ws), ws
    # every warning names the switch: the field's keys, and the toner's Q/M without a field
    assert all("enabled = false" in w or "without an enabled forces.electrostatic" in w
               for w in ws), ws  # fmt: skip
    es = "forces.electrostatic={enabled: false, half_period: 2.0e-4, frequency: 10.0}"
    base = ["particles.0.charge_to_mass=null"]
    _warned(
        TONER,
        "forces.electrostatic.frequency: got 10.0, which has no effect with "
        "forces.electrostatic.enabled = false and no forces.electrostatic.periods; ignored",
        overrides=[*base, es, "simulation.end_time=1e-4"],
    )
    s = load_scene(TONER, [*base, es.replace("}", ", periods: 1}")])
    assert s.simulation.end_time == pytest.approx(0.1)
    assert scene_warnings(s) == []


def test_seed_without_random_groups():
    """simulation.seed with only list/csv groups (nothing is drawn) warns; the issue's case."""
    _warned(
        _scene(_list(), simulation={"dt": 1e-6, "steps": 10, "seed": 3}),
        "simulation.seed: got 3, which has no effect: no particle group is drawn at random",
    )


def test_group_material_when_every_row_names_its_own():
    """A group material that every list item overrides warns, naming an item's key."""
    g = _list(items=[{**ROW, "material": "p"}])
    _warned(
        _scene(g),
        "particles.0.material: got 'p', which has no effect: every row names its own material "
        "(particles.0.items.0.material = 'p', ...)",
    )


def test_row_charge_without_field():
    """A per-item charge without an electrostatic field warns."""
    _warned(
        _scene(_list(items=[{**ROW, "charge": 1e-9}])),
        "particles.0.items.0.charge: got 1e-09, which has no effect without an enabled "
        "forces.electrostatic field",
    )


def test_warning_printed_once_and_listed_in_summary(tmp_path, capsys):
    """A run of a scene with a value without effect (contact.restitution beside critical
    damping) completes; its warning is on stderr exactly once and in summary.json's
    warnings."""
    out = tmp_path / "out"
    args = ["--set", "simulation.end_time=null", "--set", "simulation.steps=20"]
    args += ["--set", "output.frames=1", "--set", "output.video=false"]
    args += ["--set", "contact.restitution=0.8", "--out", str(out)]
    rc = main([str(PACKING), *args])
    err = capsys.readouterr().err
    assert rc == 0, err
    text = "contact.restitution: got 0.8, which has no effect with contact.damping = 'critical'"
    assert err.count(text) == 1, err
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert [w for w in summary["warnings"] if text in w] == [
        w for w in summary["warnings"] if w.startswith("contact.")
    ]
    assert sum(text in w for w in summary["warnings"]) == 1


def test_check_prints_the_warnings(capsys):
    """--check (which runs nothing) prints each warning once."""
    assert main([str(PACKING), "--check", "--set", "contact.restitution=0.8"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: contact.restitution: got 0.8, which has no effect") == 1, err


# ----------------------------------------------------------------------------- names and files


@pytest.mark.parametrize("name", ["a/b", "../up", "a..b", ".hidden", "back\\slash", "sp ace"])
def test_scene_name_must_stay_inside_the_output_folder(tmp_path, capsys, name):
    """A scene name with a path separator, '..' or other characters is refused with the valid
    character set."""
    err = _cli_refused(capsys, tmp_path, str(PACKING), "--set", f"name='{name}'")
    assert f"name: got {name!r}; valid: letters A-Z a-z, digits, '_', '-' and '.'" in err


def test_scene_name_from_the_file_name(tmp_path):
    """A default name taken from an unusable file name says so."""
    path = tmp_path / "my scene.yaml"
    path.write_text(yaml.safe_dump(_scene(_list())))
    _refused(path, "name: got 'my scene' (taken from the scene file name; set name: to fix)")
    assert load_scene(path, ["name=ok-1.2"]).name == "ok-1.2"


def test_scene_path_is_a_folder(tmp_path, capsys):
    """A folder given as the scene file gets one line naming it."""
    err = _cli_refused(capsys, tmp_path, str(tmp_path))
    assert f"scene file {str(tmp_path)!r} is a folder; give the path of a file" in err


def test_scene_file_not_utf8(tmp_path):
    """An unreadable (not UTF-8) scene file gets one line naming it."""
    path = tmp_path / "bin.yaml"
    path.write_bytes(b"name: \xff\xfe\n")
    _refused(path, f"cannot read scene file {str(path)!r}: not UTF-8 text (byte 6)")


def test_csv_file_is_a_folder_or_unreadable(tmp_path):
    """A csv file: that is a folder, not UTF-8 or ragged gets one line naming the path."""
    (tmp_path / "d").mkdir()
    s = _scene({"kind": "csv", "material": "p", "file": "d"}, base_dir=str(tmp_path))
    _refused(s, f"particles.0.file: CSV file {str(tmp_path / 'd')!r} is a folder")
    (tmp_path / "b.csv").write_bytes(b"x,y,radius\n0,0,\xff\n")
    s["particles"][0]["file"] = "b.csv"
    _refused(s, f"particles.0.file: cannot read CSV file {str(tmp_path / 'b.csv')!r}: not UTF-8")
    g = _csv(tmp_path, "x,y,radius,x\n0,0,0.01,1\n")
    _refused(_scene(g), "column 'x' is named twice in the header (columns 1 and 4)")
    g = _csv(tmp_path, "x,y,radius\n0,0,0.01\n0.5,0\n")
    _refused(_scene(g), "line 3: has 2 cells, the header has 3 (x, y, radius)")


def test_unparsable_set_value_is_one_line(tmp_path, capsys):
    """A --set value that is not YAML names the override and the YAML problem on one line
    (no traceback)."""
    err = _cli_refused(capsys, tmp_path, str(PACKING), "--set", "simulation.dt=[1, 2")
    assert "simulation.dt: --set 'simulation.dt=[1, 2': the value is not valid YAML: " in err
    assert "at line 1, column 6" in err


@pytest.mark.parametrize("value", ["0", "-3", "two"])
def test_threads_must_be_positive(capsys, value):
    """--threads 0 (SIGFPE inside Taichi) and negative counts are an argparse error (exit 2)
    naming the flag and the valid range."""
    with pytest.raises(SystemExit) as info:
        main([str(PACKING), "--threads", value, "--check"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert (
        f"argument --threads: got {value!r}; valid: a whole number of CPU threads, 1 or more" in err
    )


def test_scene_key_reference_is_current():
    """docs/user-guide/scene_keys.md is what `python -m taichi_dem --schema` prints (regenerate
    it with that command when a key changes). Reference: the schema declared in
    taichi_dem.config."""
    from pathlib import Path

    from taichi_dem.config import schema_markdown

    doc = Path(__file__).resolve().parent.parent / "docs" / "user-guide" / "scene_keys.md"
    assert doc.read_text() == schema_markdown() + "\n"
