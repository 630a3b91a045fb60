"""The GPU code path (SPIR-V through Vulkan; a software device on CI) and the live GUI (on a
virtual X display). Skipped where the machine has neither."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import skip_unless_required

from taichi_dem import Simulation
from taichi_dem.runtime import current_arch, init_taichi

ROOT = Path(__file__).resolve().parent.parent


def _vulkan() -> bool:
    try:
        init_taichi("vulkan", "float32")
        ok = current_arch() == "vulkan"
    except Exception:
        ok = False
    return ok


@pytest.fixture
def vulkan():
    if not _vulkan():
        init_taichi("cpu", "float64")
        skip_unless_required("vulkan", "no Vulkan device (install mesa-vulkan-drivers)")
    yield
    init_taichi("cpu", "float64")


def test_vulkan_matches_cpu(vulkan):
    """The parallel layout compiled to SPIR-V (Vulkan, float32) follows the CPU float32 run
    of a 200-particle hexagonal bed settling on its floor (pair and wall contacts with
    history, the table build) to 1e-6 m, and runs the toner field kernel to the same first
    landings within 0.5 um (1/8 of a toner radius; float32 arithmetic differs in rounding
    between LLVM and SPIR-V). The scenes are small and short: the software Vulkan device of
    CI costs about 40 ms a step whatever the scene (one dispatch per loop), so the toner runs
    at dt = 3e-8 s (inside its stability limit of 3.2e-8 s; 1,167 steps instead of 3,500),
    and the test checks the code path, not the physics.

    Reference: the CPU (LLVM) float32 run of the same scenes.
    """
    from taichi_dem.beds import bed_particles, bed_scene

    res = {}
    for arch in ("vulkan", "cpu"):
        init_taichi(arch, "float32")
        p, width = bed_particles(200, seed=2, small_fraction=0.0)
        bed = bed_scene(width, "float32")
        bed["simulation"]["mode"] = "parallel"
        sim = Simulation(bed, arch=arch, particles=p)
        sim.advance(300)
        assert sim.arch == arch.replace("cpu", "x64")
        assert sim.diagnostics()["contacts"] > 150 and sim.rebuilds >= 1
        tn = Simulation(
            ROOT / "configs/toner.yaml",
            arch=arch,
            overrides=[
                "simulation.precision=float32",
                "forces.electrostatic.periods=null",
                "simulation.end_time=3.5e-5",
                "simulation.dt=3e-8",
                "particles.0.count=12",
                "particles.0.surface_y=2.5e-5",
            ],
        )
        tn.advance(tn.scene.simulation.n_steps)
        res[arch] = (sim.state(), tn.first_wall_contact())
    (sv, (tv, xv)), (sc, (tc, xc)) = res["vulkan"], res["cpu"]
    assert np.abs(sv["y"] - sc["y"]).max() < 1e-6
    assert np.abs(sv["x"] - sc["x"]).max() < 1e-6
    landed = tc[:, 0] >= 0
    assert landed.sum() >= 6 and np.array_equal(landed, tv[:, 0] >= 0)
    assert np.abs(xv[landed, 0] - xc[landed, 0]).max() < 5e-7


def test_gui_opens_a_live_window(tmp_path):
    """--gui opens a live Taichi window on a (virtual) display and the run completes."""
    if shutil.which("Xvfb") is None:
        skip_unless_required("xvfb", "Xvfb not installed (apt-get install xvfb)")
    disp = ":97"
    xvfb = subprocess.Popen(
        ["Xvfb", disp, "-screen", "0", "1024x768x24"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)
        env = dict(os.environ, DISPLAY=disp)
        out = tmp_path / "gui"
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "taichi_dem",
                str(ROOT / "configs/packing.yaml"),
                "--gui",
                "--set",
                "simulation.end_time=null",
                "--set",
                "simulation.steps=2000",
                "--set",
                "output.frames=4",
                "--set",
                "output.video=false",
                "--set",
                "output.fps=null",
                "--out",
                str(out),
                "--quiet",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        xvfb.terminate()
        xvfb.wait()
    assert p.returncode == 0, p.stderr
    assert "no display" not in p.stderr and "cannot open a window" not in p.stderr
    assert len(list((out / "frames").glob("*.png"))) == 5
