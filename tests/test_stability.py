"""Numerical stability on hard cases, the blow-up guard, determinism, and compiling only the
physics a scene enables."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import FLOOR, GLASS, scene, ten_to_one_pour

from taichi_dem import BlowUpError, SceneError, Simulation
from taichi_dem.beds import bed_particles, bed_scene
from taichi_dem.cli import main

R = 0.005
M = 4.0 / 3.0 * math.pi * R**3 * GLASS["density"]
ROOT = Path(__file__).resolve().parent.parent
LINEAR = {"normal": "linear", "linear_stiffness": 1e6, "tangential": False}


CEILING = {"kind": "halfplane", "point": [0.0, 2.2 * R], "normal": [0.0, -1.0], "material": "wall"}


def _drop(dt: float, boxed: bool = False) -> dict:
    """A sphere falling at 1 m/s onto a floor (linear spring, critical damping); boxed: a
    ceiling 0.2 r above its top keeps it bouncing."""
    items = [{"x": 0.0, "y": R + 1e-4, "vy": -1.0, "radius": R}]
    walls = [FLOOR, CEILING] if boxed else [FLOOR]
    return scene(items, dt, 1, walls=walls, forces={"gravity": [0.0, -9.81]}, contact=dict(LINEAR))


def _limit() -> float:
    return Simulation(_drop(1e-7)).limit.dt_limit


@pytest.mark.slow
def test_dt_at_09_limit_runs_with_bounded_energy():
    """At dt = 0.9 x the stability limit (exact here: one linear contact mode with critical
    damping, omega dt <= c(zeta=1) of damped symplectic Euler) the energy never exceeds its
    initial value and the sphere comes to rest on the floor at the static overlap m g / K.

    Reference: spectral radius < 1 of the step matrix (taichi_dem.stability); m g / K.
    """
    lim = _limit()
    sim = Simulation(_drop(0.9 * lim))
    e0 = 0.5 * M * 1.0**2 + M * 9.81 * 1e-4
    for _ in range(200):
        sim.advance(200)
        st = sim.state()
        pe = M * 9.81 * (st["y"][0] - R) + 0.5 * 1e6 * max(R - st["y"][0], 0.0) ** 2
        assert sim.kinetic_energy() + pe <= e0 * (1 + 1e-9)
    assert R - sim.state()["y"][0] == pytest.approx(M * 9.81 / 1e6, rel=1e-3)


@pytest.mark.slow
def test_dt_at_15_limit_refused_then_guard_stops(tmp_path, capsys):
    """dt = 1.5 x the limit is refused at load with the limit in the message; with
    simulation.allow_unstable_dt the run goes ahead and the blow-up guard stops it, naming
    step, particle and values, and writes the last good state (finite) to the output folder.

    Reference: the same exact stability bound; beyond it the contact oscillation grows
    geometrically until the sphere moves more than its radius in one step.
    """
    lim = _limit()
    with pytest.raises(SceneError, match=f"stability limit is {lim:.4g} s"):
        Simulation(_drop(1.5 * lim))
    assert Simulation(_drop(lim, boxed=True)).limit.dt_limit == pytest.approx(lim)
    s = _drop(1.5 * lim, boxed=True)
    s["simulation"].update({"allow_unstable_dt": True, "steps": 100000})
    s["output"] = {"frames": 2, "video": False}
    path = tmp_path / "unstable.yaml"
    path.write_text(json.dumps(s))
    out = tmp_path / "out"
    rc = main([str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3
    assert "blow-up guard: step" in err and "particle 0" in err
    last = np.load(out / "state_last_good.npz")
    assert np.isfinite(last["y"]).all() and np.isfinite(last["vy"]).all()
    assert int(last["step"]) < 100000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("stopped: blow-up guard")
    assert (out / "timeseries.csv").stat().st_size > 0


def test_guard_stops_on_nan_in_the_step():
    """A NaN velocity stops the run in the very next step, with that step and particle,
    and the state is restored to the last good one (before the failing step)."""
    items = [{"x": 0.0, "y": 0.1, "radius": R}, {"x": 0.1, "y": 0.1, "radius": R}]
    sim = Simulation(scene(items, 1e-6, 1))
    sim.advance(10)
    sim.set_state(vx=np.array([0.0, np.nan]))
    with pytest.raises(BlowUpError) as info:
        sim.advance(100)
    assert info.value.step == 10 and info.value.particle == 1
    assert sim.step_count == 10
    assert np.isfinite(sim.state()["x"]).all()


@pytest.mark.slow
def test_fast_wall_impact_does_not_tunnel():
    """A sphere hitting a wall head-on at 50 m/s with a stable dt (0.5 x the limit computed
    for its 20% peak overlap) rebounds and never passes the wall: its centre stays above the
    floor by more than r - 1.1 delta_max, delta_max the Hertz peak overlap.

    Reference: Hertz delta_max = (15 m v^2 / (16 E* sqrt(R)))^(2/5) with R* = r, m* = m.
    """
    from taichi_dem.materials import effective_modulus

    v = 50.0
    e_star = effective_modulus(4.9e9, 0.23, 3.9e9, 0.25)
    d_max = (15 * M * v * v / (16 * e_star * math.sqrt(R))) ** 0.4
    items = [{"x": 0.0, "y": R + 1e-5, "vy": -v, "radius": R}]
    probe = Simulation(
        scene(items, 1e-9, 1, walls=[FLOOR], contact={"max_overlap_ratio": 0.2, "damping": "none"})
    )
    dt = 0.5 * probe.limit.dt_limit
    sim = Simulation(
        scene(items, dt, 1, walls=[FLOOR], contact={"max_overlap_ratio": 0.2, "damping": "none"})
    )
    lowest = math.inf
    for _ in range(2000):
        sim.advance(1)
        y = float(sim.kinematics()[:, :2][0, 1])
        lowest = min(lowest, y)
        if float(sim.kinematics()[:, 2:4][0, 1]) > 0 and y > R:
            break
    assert d_max / R > 0.1  # a hard case: 16% overlap
    assert lowest > R - 1.1 * d_max
    assert sim.state()["vy"][0] == pytest.approx(v, rel=0.02)


def test_deep_initial_overlap_refused():
    """Explicit particles with nearly coincident centres are refused, naming the pair."""
    items = [{"x": 0.0, "y": 0.0, "radius": R}, {"x": 1e-4, "y": 0.0, "radius": R}]
    with pytest.raises(SceneError, match="particles 0 and 1 overlap by 0.0099 m"):
        Simulation(scene(items, 1e-6, 1))


@pytest.mark.slow
def test_ten_to_one_bed_settles():
    """A bed poured from sizes spanning 10:1 (1-10 mm, log-normal) settles without
    explosion: every particle stays in the vessel, overlaps stay below 5% of the smaller
    radius, and the kinetic energy falls below 1e-6 of the bed's potential energy (not to
    zero: the model has no rolling resistance, so a sphere left rolling on the floor keeps
    rolling; measured ~1e-9).

    Reference: energy dissipation of the critically damped contacts (Eqs. 30-31).
    """
    s = ten_to_one_pour()
    sim = Simulation(s)
    r = sim.particles.radius
    assert r.max() / r.min() > 9
    worst = 0.0
    for _ in range(60):  # 0.6 s: the pour lands by ~0.45 s
        sim.advance(10000)
        worst = max(worst, sim.diagnostics()["max_overlap_ratio"])
    st = sim.state()
    m = 4 / 3 * math.pi * r**3 * GLASS["density"]
    pe = float((m * 9.81 * st["y"]).sum())
    assert worst < 0.05
    assert sim.kinetic_energy() < 1e-6 * pe
    assert np.all(np.abs(st["x"]) <= 0.08) and np.all(st["y"] > 0)


@pytest.mark.slow
def test_settled_bed_stays_at_rest():
    """A settled bed of 1000 particles run for 1e6 more steps stays at rest: the kinetic
    energy does not grow above its value after settling (or 1e-12 J, whichever is larger),
    and no particle creeps more than 1e-3 of the small radius (5 um).

    Reference: a static, critically damped bed is an equilibrium; any drift is numerical.
    """
    p, width = bed_particles(1000, seed=3, small_fraction=0.0)
    sim = Simulation(bed_scene(width, "float64"), particles=p)
    sim.advance(200_000)  # settling: the stack rearranges, then rests (KE ~ 1e-18 J)
    ke0 = sim.kinetic_energy()
    x0 = sim.state()
    kes = []
    for _ in range(10):
        sim.advance(100_000)
        kes.append(sim.kinetic_energy())
    x1 = sim.state()
    creep = np.hypot(x1["x"] - x0["x"], x1["y"] - x0["y"]).max()
    assert sim.step_count == 1_200_000
    assert max(kes) <= max(ke0, 1e-12)
    assert creep < 1e-3 * 0.005


def test_identical_input_gives_identical_output():
    """Determinism on the CPU: two runs of the same scene (fused layout, the CPU default)
    give bit-identical states after 120,000 steps of a pour with thousands of collisions.
    (The parallel layout is checked the same way, against the fused one, in
    test_contact_table.py.)"""
    over = ["simulation.end_time=0.3"]
    a = Simulation(ROOT / "configs/packing.yaml", overrides=over)
    b = Simulation(ROOT / "configs/packing.yaml", overrides=over)
    a.advance(120000)
    b.advance(120000)
    sa, sb = a.state(), b.state()
    for k in ("x", "y", "vx", "vy", "omega"):
        assert np.array_equal(sa[k], sb[k])
    assert a.diagnostics()["contacts"] > 50


def test_disabled_physics_is_never_compiled(monkeypatch):
    """A scene that leaves electrostatics off never compiles the field: the field func is
    replaced by one that fails when traced, and the packing scene still compiles and runs;
    the toner scene, which enables it, trips it (positive control). Kernels are compiled per
    structure, so the cache is cleared first to force both compilations."""
    import taichi_dem.field_kernels as es
    from taichi_dem import engine

    def boom(*_a, **_k):
        raise AssertionError("field kernel built")

    engine.clear_cache()
    monkeypatch.setattr(es, "field_series", boom)
    sim = Simulation(
        ROOT / "configs/packing.yaml",
        overrides=["simulation.end_time=null", "simulation.steps=100"],
    )
    sim.advance(100)
    assert [name for name, _ in sim.structure.body_forces] == ["gravity"]
    toner = Simulation(ROOT / "configs/toner.yaml")
    with pytest.raises(Exception, match="field kernel built"):
        toner.advance(1)
    engine.clear_cache()
