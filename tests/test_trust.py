"""Runs a user can trust: no silent wrong results, clear refusals, the output folder's
lifecycle, exit codes and VTK output (issue 8). Fault tests with signals are in
test_faults.py."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import FLOOR, scene

from taichi_dem import BlowUpError, Simulation
from taichi_dem.cli import main

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "configs" / "packing.yaml"
SHORT = [
    "--set",
    "simulation.end_time=0.005",
    "--set",
    "output.video=false",
    "--set",
    "output.fps=null",
    "--quiet",
]
R = 1e-4


@pytest.mark.slow
def test_tall_periodic_box_tiles_its_period_and_sees_the_seam():
    """A periodic box 20 mm wide and 100 m tall needs more than 4e6 cells of the neighbour
    size: the enlarged cells still tile the period exactly (nx cells of period / nx), and two
    particles approaching each other across the seam collide and rebound (their velocities
    reverse) instead of passing through each other.

    Reference: the exact tiling condition nx * cell = period, and momentum exchange of a head-on
    elastic collision of equal spheres (the velocities swap)."""
    w = 0.02
    items = [
        {"x": R + 1e-6, "y": 50.0, "vx": -0.05, "radius": R},
        {"x": w - R - 1e-6, "y": 50.0, "vx": 0.05, "radius": R},
        {"x": 0.01, "y": 0.001, "radius": R},
    ]
    s = scene(items, 1e-7, 1, contact={"damping": "none", "tangential": False})
    s["domain"] = {"xmin": 0.0, "xmax": w, "ymin": 0.0, "ymax": 100.0, "periodic_x": True}
    sim = Simulation(s)
    g = sim.model.grid
    assert g.nx * g.ny <= 4_000_000 < (w / (2.25 * R)) * (100.0 / (2.25 * R))
    assert g.nx * g.cell == pytest.approx(w, rel=1e-12) and g.period == w
    sim.advance(20_000)
    k = sim.kinematics()
    assert k[0, 2] > 0.049 and k[1, 2] < -0.049  # rebounded across the seam


@pytest.mark.slow
@pytest.mark.parametrize("guard", [True, False])
def test_fast_particle_does_not_tunnel_through_a_segment(guard):
    """A soft particle (E = 1 kPa: dt is stable, but the contact cannot stop it) moving 0.98
    of its radius per step onto a thin segment would pass through it; the run stops with a
    BlowUpError naming the wall, with or without the blow-up guard, and the state is that of
    the step before, with the centre still above the segment.

    Reference: the geometry of the move (the centre path intersects the segment)."""
    dt = 1e-5
    v = 0.98 * R / dt
    items = [{"x": 0.0, "y": 3 * R, "vy": -v, "radius": R}]
    seg = {"kind": "segment", "p0": [-0.01, 0.0], "p1": [0.01, 0.0], "material": "wall"}
    s = scene(items, dt, 1, walls=[seg], simulation={"guard": guard})
    s["materials"]["glass"]["youngs_modulus"] = 1e3
    sim = Simulation(s)
    with pytest.raises(BlowUpError, match="passed through the wall walls.0"):
        sim.advance(100)
    assert sim.kinematics()[0, 1] > 0.0


def test_float32_size_ratio_beyond_resolution_warns_with_the_key():
    """float32 keeps positions relative to lattice points H apart (H = 2^-5 m = 31 mm for
    10 mm beads), so it resolves the float32 spacing at 2 H (the largest relative
    coordinate) anywhere in the domain: enough for the 10 mm bead, not for a 2 um grain
    beside it (1e-3 of its radius is 2e-9 m). The Simulation warns and names
    simulation.precision; 5 mm beads 1000 m from the origin (the old failure of absolute
    float32 positions) do not warn.

    Reference: the float32 spacing at 2 H = 2^-4 m, 2^(-4 - 23) m = 7.45e-9 m."""
    items = [{"x": 0.0, "y": 0.01, "radius": 0.01}, {"x": 0.05, "y": 0.01, "radius": 2e-6}]
    s = scene(items, 1e-9, 1, walls=[FLOOR], simulation={"precision": "float32"})
    sim = Simulation(s)
    assert sim.model.lattice == 2.0**-5
    assert any("7.45e-09 m" in w and "simulation.precision" in w for w in sim.warnings)
    floor = {**FLOOR, "point": [0.0, 1000.0]}
    far = [{"x": 0.0, "y": 1000.005, "radius": 0.005}]
    assert (
        Simulation(scene(far, 1e-6, 1, walls=[floor], simulation={"precision": "float32"})).warnings
        == []
    )
    s["simulation"]["precision"] = "float64"
    assert Simulation(s).warnings == []
    from taichi_dem.runtime import init_taichi

    init_taichi("cpu", "float64")


@pytest.mark.slow
def test_diverging_run_without_guard_reports_the_energy_growth(tmp_path):
    """Two spheres colliding on linear springs without damping at 1.5 times the stability
    limit, guard off, no walls: the run completes, but the summary warns that the kinetic
    energy grew far beyond what the scene can supply.

    Reference: the energy bound of the scene (initial kinetic energy; no body forces)."""
    items = [
        {"x": -R - 1e-7, "y": 0.0, "vx": 0.1, "radius": R},
        {"x": R + 1e-7, "y": 0.0, "vx": -0.1, "radius": R},
    ]
    contact = {"normal": "linear", "linear_stiffness": 1e4, "damping": "none", "tangential": False}
    s = scene(items, 1e-9, 1, contact=contact)
    lim = Simulation(s).limit.dt_limit
    s["simulation"].update(
        {"dt": 1.5 * lim, "steps": 400, "allow_unstable_dt": True, "guard": False}
    )
    s["output"] = {"frames": 1, "video": False, "png": False}
    path = tmp_path / "div.json"
    path.write_text(json.dumps(s))
    assert main([str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert any("diverged (simulation.guard is off)" in w for w in summary["warnings"])


@pytest.mark.slow
def test_nonempty_output_folder_lifecycle(tmp_path, capsys):
    """A folder holding files is refused (exit 2, naming --overwrite and --resume);
    --overwrite removes only what a run writes (stale frames go, the user's notes stay) and
    the folder then holds exactly the frames the summary counts."""
    out = tmp_path / "o"
    six, two = ["--set", "output.frames=6"], ["--set", "output.frames=2"]
    assert main([str(PACKING), *SHORT, *six, "--out", str(out)]) == 0
    assert len(list((out / "frames").glob("*.png"))) == 7
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main([str(PACKING), *SHORT, *two, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not empty" in err and "--overwrite" in err and "--resume" in err
    assert len(err.splitlines()) == 1
    assert main([str(PACKING), *SHORT, *two, "--out", str(out), "--overwrite"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(list((out / "frames").glob("*.png"))) == summary["frames"] == 3
    assert (out / "notes.txt").read_text() == "mine"


def test_a_locked_output_folder_is_refused(tmp_path, capsys):
    """While a run holds the output folder's lock, a second run into it is refused."""
    from taichi_dem.runner import FolderLock

    out = tmp_path / "o"
    out.mkdir()
    with FolderLock(out):
        assert main([str(PACKING), *SHORT, "--out", str(out), "--overwrite"]) == 2
    assert "is in use by another run (pid" in capsys.readouterr().err


@pytest.mark.parametrize(
    "setup,message",
    [
        (lambda p: p.write_text("x"), "is a file, not a folder"),
        (lambda p: (p.mkdir(), (p / "frames").write_text("x")), "holds a file named 'frames'"),
    ],
)
def test_unusable_output_folders_are_refused(tmp_path, capsys, setup, message):
    """--out that is a file, or holds a file named frames: exit 2 with one line."""
    out = tmp_path / "o"
    setup(out)
    assert main([str(PACKING), *SHORT, "--out", str(out), "--overwrite"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_unwritable_output_folder_is_refused(capsys):
    """--out where no folder can be made: exit 2 naming the path."""
    assert main([str(PACKING), *SHORT, "--out", "/proc/taichi_dem_out"]) == 2
    assert "/proc/taichi_dem_out" in capsys.readouterr().err


@pytest.mark.slow
def test_capacity_beyond_max_is_one_line_exit_4(tmp_path, capsys):
    """A contact table that would have to exceed contact.max_capacity stops the run with
    exit code 4 and one line naming the key (no traceback)."""
    items = []
    for row in range(5):
        for col in range(5):
            x, y = 2 * R * col + R * (row % 2), R * math.sqrt(3) * row
            items.append({"x": x, "y": y, "vx": -10 * (x - 4 * R), "radius": R})
    s = scene(items, 1e-7, 200, contact={"capacity": 1, "max_capacity": 2})
    s["output"] = {"frames": 1, "video": False, "png": False}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(s))
    assert main([str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 4
    err = capsys.readouterr().err.strip()
    assert "contact.max_capacity = 2" in err and len(err.splitlines()) == 1


def test_huge_scene_is_refused_by_its_memory_estimate(tmp_path, capsys):
    """--check of a scene of 1e8 particles prints the memory estimate and refuses (exit 4)
    at once, before generating a single particle."""
    rc = main([str(PACKING), "--set", "particles.0.count=100000000", "--check"])
    err = capsys.readouterr().err
    assert rc == 4
    assert "100,000,000 particles need about" in err and "GiB" in err


def test_more_than_two_to_the_31_steps_in_one_call():
    """advance() accepts any number of steps: launches never exceed 2^30 steps and the step
    count is exact (a kernel's step argument would overflow at 2^31)."""
    sim = Simulation(PACKING, overrides=["simulation.end_time=0.01"])
    calls = []

    def fake_run(args, nsteps, step0):
        calls.append((nsteps, step0))
        return nsteps

    sim.engine = type("E", (), {"run": staticmethod(fake_run)})()
    sim._launch_steps = 1 << 40
    sim.advance(3 * 2**31 + 7)
    assert sim.step_count == 3 * 2**31 + 7
    assert max(n for n, _ in calls) <= 2**30
    assert calls[-1][1] == sim.step_count - calls[-1][0]


def test_help_documents_exit_codes(capsys):
    """--help lists every exit code."""
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for code in ("0 ", "1 ", "2 ", "3 ", "4 ", "5 ", "130", "143"):
        assert f"  {code}" in text


@pytest.mark.slow
def test_vtk_frames_read_back_with_an_independent_reader(tmp_path):
    """output.vtk writes particles and contacts per frame with .pvd indices; meshio reads
    the last frame back with the positions, radii, velocities, coordination and charge of
    the final state, and one line per pair contact with |e_n| as normal_force.

    Reference: the simulation's own arrays, read back through meshio's VTU reader."""
    meshio = pytest.importorskip("meshio")
    from taichi_dem.runner import run_scene

    sim = Simulation(
        ROOT / "configs/toner.yaml",
        overrides=[
            "forces.electrostatic.periods=null",
            "simulation.end_time=8e-5",
            "output.frames=2",
            "output.video=false",
            "output.fps=null",
            "output.png=false",
            "output.vtk=true",
        ],
    )
    run_scene(sim, tmp_path / "v", quiet=True)
    st = sim.state()
    pc = sim.contacts()
    m = meshio.read(tmp_path / "v" / "vtk" / "particles_00002.vtu")
    np.testing.assert_array_equal(m.points[:, 0], st["x"])
    np.testing.assert_array_equal(m.points[:, 1], st["y"])
    np.testing.assert_array_equal(m.point_data["radius"], st["radius"])
    np.testing.assert_array_equal(m.point_data["velocity"][:, 1], st["vy"])
    np.testing.assert_array_equal(m.point_data["coordination"], st["contacts"])
    np.testing.assert_array_equal(m.point_data["charge"], sim.model.charge)
    c = meshio.read(tmp_path / "v" / "vtk" / "contacts_00002.vtu")
    lines = c.cells_dict["line"]
    assert lines.shape[0] == pc["i"].size > 0
    np.testing.assert_array_equal(c.cell_data["normal_force"][0], np.abs(pc["en"]))
    pvd = (tmp_path / "v" / "particles.pvd").read_text()
    assert pvd.count("<DataSet") == 3 and "particles_00002.vtu" in pvd
