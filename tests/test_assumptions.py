"""Every assumption of the physics checked against the scene (issue 25): the development field
and the space charge assume the OPC at y = 0 and the roll at y = gap; particles that leave
the region the physics holds in are counted, warned about, and stop a guarded run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taichi_dem import load_scene
from taichi_dem.cli import main

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"


@pytest.mark.parametrize(
    "override,keys",
    [
        ("walls.1.point=[0.0, 3.0e-4]", ("walls.1.point", "forces.electrostatic.gap = 0.0002")),
        ("walls.0.point=[0.0, 1.0e-5]", ("walls.0.point", "puts the OPC at y = 0")),
        ("forces.electrostatic.gap=3.0e-4", ("walls.1.point", "forces.electrostatic.gap = 0.0003")),
    ],
    ids=["roll-above-gap", "opc-above-zero", "gap-changed-alone"],
)
def test_electrodes_elsewhere_than_the_field_assumes_are_refused(capsys, override, keys):
    """The toner scene with its roll wall at 300 um while the gap is 200 um, its OPC wall at
    10 um, or the gap changed to 300 um without moving the roll: the field (Eqs. 32-38) and
    the electrode images would act as if the electrodes were at 0 and gap; refused, exit 2,
    one line naming the wall's key and the field's assumption."""
    assert main([str(TONER), "--check", "--set", override]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for k in keys:
        assert k in err, err


def test_particles_outside_the_gap_are_refused(capsys):
    """The toner scene without walls and its toner layer hung below y = 300 um, above the
    200 um gap: outside the gap the field would be the clamped value of the roll's surface;
    refused, naming the particle group and forces.electrostatic.gap."""
    over = ["walls=[]", "particles.0.surface_y=3.0e-4"]
    args = [a for o in over for a in ("--set", o)]
    assert main([str(TONER), "--check", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert "particles.0: particle" in err and "forces.electrostatic.gap = 0.0002" in err, err


def test_the_shipped_field_scenes_are_accepted():
    """The shipped toner scenes put their electrodes at 0 and gap: no refusal."""
    for name in ("toner", "toner_many", "toner_space_charge"):
        load_scene(ROOT / "configs" / f"{name}.yaml")


def _thrown(tmp_path, guard, **domain):
    """A bead thrown up at 1 m/s from y = 5 mm under gravity (the other far away on the
    floor), 10,000 steps of 1 us, a sample every 100 steps, guard on or off."""
    import faultkit as fk

    s = fk.tiny(
        steps=10_000,
        simulation={"guard": guard},
        output={"png": False, "video": False, "fps": None, "timeseries_samples": 100},
    )
    s["particles"][0]["items"] = [
        {"x": 0.0, "y": 0.005, "vy": 1.0, "radius": fk.R},
        {"x": 0.1, "y": 0.0011, "radius": fk.R},
    ]
    s["domain"] = domain
    return fk.write_scene(tmp_path, s)


def test_a_particle_leaving_the_domain_is_counted_and_warned(tmp_path):
    """Without the guard, a bead thrown above domain.ymax = 10 mm completes the run; the
    summary counts it (lost_particles: 1, outside_domain) at the first sample after it
    crossed, step 5200, and warns naming the particle and domain.ymax.

    Reference: free flight y(t) = 5 mm + (1 m/s) t - g t^2 / 2 reaches 10 mm at
    t = 5.129 ms (step 5129); the samples are every 100 steps."""
    import json

    path = _thrown(tmp_path, False, ymax=0.01)
    out = tmp_path / "o"
    assert main([str(path), "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    lost = summary["lost_particles"]
    assert lost["count"] == lost["outside_domain"] == 1 and lost["first_step"] == 5200
    assert lost["first_particle"] == 0
    warned = [w for w in summary["warnings"] if "left the region the physics holds in" in w]
    assert len(warned) == 1 and "above domain.ymax = 0.01 m" in warned[0]


def test_the_guard_stops_on_a_lost_particle_like_lammps(tmp_path, capsys):
    """With simulation.guard the same run stops at that sample, as LAMMPS stops on lost
    atoms: exit 3, one line naming the particle, where it is and simulation.guard; the
    summary says stopped, and state_last_good.npz holds that step."""
    import json

    import numpy as np

    path = _thrown(tmp_path, True, ymax=0.01)
    out = tmp_path / "o"
    capsys.readouterr()
    assert main([str(path), "--quiet", "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "lost particles: 1 of 2 left the region the physics holds in by step 5200" in err
    assert "particle 0 at" in err and "above domain.ymax = 0.01 m" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("stopped: lost particles")
    assert int(np.load(out / "state_last_good.npz")["step"]) == 5200 == summary["steps"]


def test_no_particle_is_lost_across_a_periodic_seam_or_without_a_domain(tmp_path):
    """Must not fire: the bead thrown sideways across the seam of a periodic box (x in
    [-5, 5] mm) with ymin/ymax that it never reaches, and the bead thrown up in a scene that
    gives no domain: no lost particles, no warning."""
    import json

    import faultkit as fk

    for i, domain in enumerate(
        [{"xmin": -0.005, "xmax": 0.005, "ymin": -0.001, "ymax": 0.2, "periodic_x": True}, {}]
    ):
        s = json.loads(_thrown(tmp_path, True, **domain).read_text())
        if domain:
            s["particles"][0]["items"] = [
                {"x": 0.004, "y": 0.005, "vx": 1.0, "vy": 1.0, "radius": fk.R},
                {"x": -0.003, "y": 0.0011, "radius": fk.R},
            ]
        path = fk.write_scene(tmp_path, s)
        out = tmp_path / f"o{i}"
        assert main([str(path), "--quiet", "--out", str(out)]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["lost_particles"]["count"] == 0 and "warnings" not in summary


def test_a_particle_behind_a_half_plane_is_lost(tmp_path):
    """A bead moved behind the floor (Python API, set_state) is found at the first sample,
    before the first step: with the guard the run stops naming the wall (walls.0)."""
    import faultkit as fk

    from taichi_dem import Simulation
    from taichi_dem.operations import LostParticlesError
    from taichi_dem.runner import run_scene

    s = fk.tiny(output={"png": False, "video": False, "fps": None})
    sim = Simulation(s)
    sim.set_state(y=np.array([-0.5, 0.0013]))
    with pytest.raises(LostParticlesError, match="particle 0 at .* is behind the wall walls.0"):
        run_scene(sim, tmp_path / "o", quiet=True)
