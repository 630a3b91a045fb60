"""Scene validation (every error names key, value and what is valid, and writes nothing) and
the command line on a shortened packing scene."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from taichi_dem import SceneError
from taichi_dem.cli import main

PACKING = Path(__file__).resolve().parent.parent / "configs" / "packing.yaml"

# (override, text the message must contain)
BAD = [
    ("simulation.dtt=1e-6", "simulation.dtt: unknown key; valid keys here are"),
    ("simulation.dt=fast", "simulation.dt: got 'fast'; expected a number"),
    ("simulation.dt=-1e-6", "simulation.dt: got -1e-06; must be > 0"),
    ("simulation.dt=1e-4", "the contact stability limit is"),
    ("simulation.precision=float16", "valid values are 'float32', 'float64'"),
    (
        "materials.particle.youngs_modulus=0",
        "materials.particle.youngs_modulus: got 0.0; must be > 0",
    ),
    ("materials.particle.poisson_ratio=0.5", "must be in (-1, 0.5)"),
    ("materials.wall.poisson_ratio=-1.0", "materials.wall.poisson_ratio: got -1.0"),
    ("particles.0.radii=[0.01, -0.005]", "particles.0.radii: got [0.01, -0.005]"),
    ("particles.0.count=null", "particles.0.count: missing"),
    ("friction={'particle/particle': 0.25}", "no coefficient for the pair 'particle/wall'"),
    ("vessel.material=steel", "vessel.material: unknown material 'steel'"),
    ("contact.normal=linear", "contact.linear_stiffness: missing"),
    ("output.frames=0", "output.frames: got 0; must be > 0"),
]


@pytest.mark.parametrize("override,message", BAD)
def test_validation_errors_name_key_and_write_nothing(tmp_path, capsys, override, message):
    """Each bad value stops the CLI with exit code 2 and a message naming the key path, the
    bad value and what is valid, before any output is written."""
    out = tmp_path / "out"
    rc = main([str(PACKING), "--set", override, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err
    assert not out.exists()


def _explicit(items: list[dict], walls: list[dict] | None = None) -> dict:
    """A minimal scene of explicit particles of material 'p'."""
    return {
        "simulation": {"dt": 1e-6, "steps": 10},
        "materials": {"p": {"youngs_modulus": 1e9, "poisson_ratio": 0.3, "density": 2000}},
        "friction": {"p/p": 0.3},
        "walls": walls or [],
        "particles": [{"kind": "list", "material": "p", "items": items}],
    }


def test_overlapping_explicit_particles_are_refused():
    """Explicit particles that overlap at the start are refused with the pair named."""
    from taichi_dem import Simulation

    s = _explicit([{"x": 0, "y": 0, "radius": 0.01}, {"x": 0.015, "y": 0, "radius": 0.01}])
    with pytest.raises(SceneError, match="particles 0 and 1 overlap by 0.005 m"):
        Simulation(s)


def test_particle_outside_wall_is_refused():
    """A particle on the wrong side of (or cutting into) a wall is refused, naming both."""
    from taichi_dem import Simulation

    floor = {"kind": "halfplane", "point": [0, 0], "normal": [0, 1], "material": "p"}
    s = _explicit([{"x": 0, "y": -0.05, "radius": 0.01}], [floor])
    with pytest.raises(SceneError, match="particle 0 at .* is outside or inside the wall walls.0"):
        Simulation(s)


def test_missing_material_in_list_row():
    """A list row naming an unknown material gets the row's key path and the valid names."""
    s = _explicit([{"x": 0, "y": 0, "radius": 0.01, "material": "steel"}])
    from taichi_dem import Simulation

    with pytest.raises(SceneError, match=r"particles.0.items.0.material: unknown material"):
        Simulation(s)


def test_csv_particles(tmp_path):
    """Particles listed in a CSV file (path relative to the scene file) load with their
    velocities and radii."""
    (tmp_path / "p.csv").write_text("x,y,radius,vx\n0,0,0.01,1.5\n0.05,0,0.005,0\n")
    s = _explicit([])
    s["particles"] = [{"kind": "csv", "material": "p", "file": "p.csv"}]
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(s))
    from taichi_dem import Simulation

    sim = Simulation(tmp_path / "s.yaml")
    st = sim.state()
    np.testing.assert_allclose(st["radius"], [0.01, 0.005])
    np.testing.assert_allclose(st["vx"], [1.5, 0.0])


def test_packing_cli_writes_every_output(tmp_path):
    """The packing scene, shortened with --set, runs through the CLI and writes frames,
    video, final state, time series and a summary with the documented keys."""
    out = tmp_path / "pk"
    rc = main(
        [
            str(PACKING),
            "--set",
            "simulation.end_time=0.01",
            "--set",
            "output.frames=4",
            "--set",
            "output.timeseries_samples=20",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    assert len(list((out / "frames").glob("frame_*.png"))) == 5
    assert (out / "packing.mp4").stat().st_size > 1000
    st = np.load(out / "state_final.npz")
    for k in ("x", "y", "vx", "vy", "omega", "radius", "material", "contacts"):
        assert st[k].shape == (149,)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 4000
    for k in (
        "simulated_time_s",
        "wall_time_s",
        "particle_steps_per_s",
        "final_kinetic_energy_J",
        "mean_coordination",
    ):
        assert k in summary
    assert set(summary["wall_time_s"]) >= {"compile", "run"}
    rows = list(csv.reader((out / "timeseries.csv").open()))
    assert rows[0] == ["time_s", "step", "kinetic_energy_J", "contacts", "max_overlap_over_radius"]
    assert len(rows) == 22


def test_gui_without_display_says_so(tmp_path, capsys, monkeypatch):
    """--gui without a display says so clearly and still runs headless."""
    monkeypatch.delenv("DISPLAY", raising=False)
    rc = main(
        [
            str(PACKING),
            "--set",
            "simulation.end_time=null",
            "--set",
            "simulation.steps=200",
            "--set",
            "output.frames=1",
            "--set",
            "output.video=false",
            "--set",
            "output.fps=null",
            "--out",
            str(tmp_path / "g"),
            "--quiet",
            "--gui",
        ]
    )
    assert rc == 0
    assert "no display found" in capsys.readouterr().err


def test_schema_prints_the_reference(capsys):
    """--schema prints the Markdown reference (schema_markdown, whose every key is checked
    against the dataclasses in tests/test_json_schema.py), and --schema json the JSON Schema,
    parseable JSON; an unknown format is an argparse error (exit 2) naming the choices."""
    import json

    from taichi_dem.config import schema_markdown

    assert main(["--schema"]) == 0
    assert capsys.readouterr().out == schema_markdown() + "\n"
    assert main(["--schema", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "taichi_dem scene file"
    with pytest.raises(SystemExit) as info:
        main(["--schema", "xml"])
    assert info.value.code == 2
    assert "invalid choice: 'xml' (choose from 'markdown', 'json')" in capsys.readouterr().err
