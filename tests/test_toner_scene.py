"""The toner development scene on the engine: charged flight, one period of development,
float32 against float64, and the CLI outputs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from taichi_dem import Simulation, load_scene
from taichi_dem.cli import main
from taichi_dem.toner import development_summary

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"


def uniform_field_toner(v: float) -> list[str]:
    """Overrides: one toner (r = 4 um, Q/M 0.02 C/kg) at y = 190 um, V_ch = 0 and a constant
    roll voltage v (V), so the field is the uniform part E = -v/h alone."""
    return [
        "particles=[{kind: list, material: toner, charge_to_mass: 0.02, items: "
        "[{x: 0.0, y: 1.9e-4, radius: 4.0e-6}]}]",
        "forces.electrostatic.v_charge=0.0",
        f"forces.electrostatic.v_high={v}",
        f"forces.electrostatic.v_low={v}",
        "forces.electrostatic.periods=null",
        "simulation.steps=1",
        "simulation.seed=null",  # nothing is drawn at random
    ]


def test_charged_particle_in_uniform_field():
    """A single charged toner in the uniform part of the field alone (V_ch = 0, constant roll
    voltage V) follows y = y0 + q E t^2 / (2 m) with E = -V/h, until it meets the OPC at
    t = sqrt(2 (y0 - r) m / (q |E|)).

    Reference: constant-acceleration kinematics; symplectic Euler adds a dt a t/2 offset,
    below 1e-3 here.
    """
    r, h, v = 4e-6, 200e-6, 1200.0
    over = uniform_field_toner(v)
    sim = Simulation(TONER, overrides=over)
    a = 0.02 * v / h  # q E / m, m/s^2, towards the OPC
    y0 = 1.9e-4
    k = 3000
    sim.advance(k)
    t = sim.time
    assert sim.state()["y"][0] == pytest.approx(y0 - 0.5 * a * t * t, rel=1e-3)
    t_land = math.sqrt(2 * (y0 - r) / a)
    sim.advance(int(1.2 * t_land / sim.scene.simulation.dt) - k)
    t_first, _ = sim.first_wall_contact()
    assert t_first[0, 0] == pytest.approx(t_land, rel=2e-3)
    assert sim.state()["y"][0] < r  # resting on (pressed into) the OPC


@pytest.fixture(scope="module")
def one_period() -> dict:
    """The default toner scene run for one full period (500 us, 50,000 steps)."""
    sim = Simulation(TONER)
    sim.advance(sim.scene.simulation.n_steps)
    assert sim.step_count == 50000
    out = development_summary(sim)
    out["x"] = sim.state()["x"]
    out["landing"] = sim.first_wall_contact()
    return out


def free_flight_developed(dt: float = 2e-7) -> int:
    """Toner of the toner scene that end one period on the OPC inside the image area when each
    flies alone: q E / m from the numpy reference field (electrostatics.field, Eqs. 32-38)
    under the Fig. 8 waveform, symplectic Euler at dt, the OPC and the roll as frictionless
    stops (a toner pressed into a plate stays on it and slides along it), no toner-toner
    contacts. The same count (19) at dt = 1e-8, 5e-8, 1e-7 and 2e-7 s."""
    from taichi_dem.electrostatics import FieldParams, field
    from taichi_dem.generate import build_particles

    s = load_scene(TONER)
    es, parts = s.forces.electrostatic, build_particles(s)
    p = FieldParams(es.half_period, es.image_half_width, es.gap, es.v_charge, es.n_terms)
    r = parts.radius
    qm = 0.02  # C/kg, the scene's Q/M
    x, y = parts.x.copy(), parts.y.copy()
    vx, vy = np.zeros_like(x), np.zeros_like(y)
    period, h, ll = 1.0 / es.frequency, es.gap, es.half_period
    for k in range(int(round(period / dt))):
        v = es.v_high if k * dt < es.duty * period else es.v_low
        ex, ey = field(x, np.clip(y, 0.0, h), v, p)
        vx += qm * ex * dt
        vy += qm * ey * dt
        x = (x + vx * dt + ll) % (2 * ll) - ll
        y += vy * dt
        lo, hi = y < r, y > h - r
        y[lo], vy[lo] = r[lo], np.maximum(vy[lo], 0.0)
        y[hi], vy[hi] = (h - r)[hi], np.minimum(vy[hi], 0.0)
    return int(((np.abs(x) < es.image_half_width) & (y < 0.5 * h)).sum())


def test_one_period_develops_the_image_area(one_period):
    """After one period of the Fig. 8 waveform (+1200 V first, then -300 V) toner lies on the
    OPC inside the image area, no toner is fog or still in flight, and none went through a
    wall (Fig. 11); as many as fly there alone.

    Reference: the image area at 0 V is a potential well for positive toner (Fig. 10), while
    over the 500 V OPC the -300 V roll pulls toner back; the count against an independent
    integration of each toner alone in the numpy reference field (free_flight_developed: 19).
    The engine's toner also touch each other where they pile up in the well (20 developed at
    c25a4a4): the counts agree within 2.
    """
    d = one_period
    ref = free_flight_developed()
    assert ref > 0
    assert abs(d["image_area"]["count"] - ref) <= 2, (d["image_area"]["count"], ref)
    assert d["lost"]["count"] == 0
    assert d["fog"]["count"] == 0
    assert d["in_flight"]["count"] == 0
    assert d["image_area"]["count"] + d["on_roll"]["count"] == 45


@pytest.mark.slow
def test_float32_matches_float64_landings(one_period):
    """float32 and float64 runs of the toner scene give the same first-landing x of every
    toner within 0.1 um and the same developed count.

    Reference: the float64 run (one_period fixture). The stated tolerance is 0.1 um =
    1/40 of a toner radius; float32 resolves 400 um to 3e-11 m, so differences come from
    rounding in the contacts during the crossing, not from positions.
    """
    from taichi_dem.runtime import init_taichi

    sim = Simulation(TONER, overrides=["simulation.precision=float32"])
    sim.advance(sim.scene.simulation.n_steps)
    d32 = development_summary(sim)
    t32, x32 = sim.first_wall_contact()
    init_taichi("cpu", "float64")
    t64, x64 = one_period["landing"]
    assert d32["image_area"]["count"] == one_period["image_area"]["count"]
    landed = t64[:, 0] >= 0
    assert np.array_equal(landed, t32[:, 0] >= 0)
    assert np.abs(x32[landed, 0] - x64[landed, 0]).max() < 1e-7
    assert np.abs(t32[landed, 0] - t64[landed, 0]).max() < 1e-7  # s


@pytest.mark.slow
def test_toner_cli_writes_every_output(tmp_path):
    """The toner scene, shortened with --set, runs from the CLI and writes frames, video,
    potential.png, waveform.png, state, time series and a summary with the development
    result."""
    out = tmp_path / "tn"
    rc = main(
        [
            str(TONER),
            "--set",
            "forces.electrostatic.periods=null",
            "--set",
            "simulation.end_time=2e-5",
            "--set",
            "output.frames=3",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    for f in (
        "toner.mp4",
        "potential.png",
        "waveform.png",
        "state_final.npz",
        "timeseries.csv",
        "summary.json",
    ):
        assert (out / f).stat().st_size > 0, f
    assert len(list((out / "frames").glob("*.png"))) == 4
    summary = json.loads((out / "summary.json").read_text())
    dev = summary["development"]
    for k in ("image_area", "fog", "in_flight", "on_roll", "lost", "first_landing"):
        assert k in dev
    assert dev["in_flight"]["count"] + dev["on_roll"]["count"] == 45
    # the paper's 50 terms at the smallest radius (2.5 um): 14 % off near the image edge
    # against the closed form (test_latent_image.test_truncation_error_and_terms_needed)
    trunc = dev["field"]["truncation_at_smallest_radius"]
    assert dev["field"]["n_terms"] == 50 and trunc["y_m"] == pytest.approx(2.5e-6)
    assert trunc["rel_error"] == pytest.approx(0.136, abs=0.002)


def test_periodic_width_must_be_whole_field_periods():
    """A periodic region that is not a whole number of field periods 2L is refused, naming
    the key and the period."""
    from taichi_dem import SceneError

    with pytest.raises(SceneError, match="domain.xmax: .*whole number of field periods"):
        load_scene(TONER, ["domain.xmax=3.0e-4"])


@pytest.mark.slow
def test_stokes_drag_terminal_velocity():
    """With Stokes air drag a charged toner in a uniform field (V_ch = 0, constant roll
    voltage) reaches the terminal velocity v = q E / (6 pi mu r), E = V / h.

    Reference: Stokes drag balance and its exponential approach v_term (1 - exp(-t/tau)),
    tau = m / (6 pi mu r) = 0.22 ms for r = 4 um.
    """
    r, h, v, mu = 4e-6, 200e-6, 4.0, 1.81e-5
    over = [*uniform_field_toner(v), f"forces.drag={{air_viscosity: {mu}}}"]
    sim = Simulation(TONER, overrides=over)
    m = 4 / 3 * math.pi * r**3 * 1100.0
    tau = m / (6 * math.pi * mu * r)
    sim.advance(int(6 * tau / 1e-8))
    v_term = 0.02 * m * (v / h) / (6 * math.pi * mu * r)
    assert sim.state()["y"][0] > r  # still in flight
    # v(t) = v_term (1 - exp(-t / tau)): at 6 tau the deficit is exp(-6) = 0.25%
    assert -sim.state()["vy"][0] == pytest.approx(v_term * (1 - math.exp(-6)), rel=2e-4)


def test_size_and_charge_distributions():
    """Toner radius (log-normal) and Q/M (normal) are drawn per particle with the given
    median/sigma and mean/std, clipped to their bounds, reproducibly from the seed.

    Reference: sample statistics of 1000 draws (median within 3%, std within 10%)."""
    from taichi_dem.generate import build_particles

    s = load_scene(ROOT / "configs/toner_many.yaml")
    p = build_particles(s)
    assert p.n == 1000
    assert np.median(p.radius) == pytest.approx(3.2e-6, rel=0.03)
    assert p.radius.min() >= 2e-6 and p.radius.max() <= 5e-6
    assert p.charge_to_mass.mean() == pytest.approx(0.02, rel=0.03)
    assert p.charge_to_mass.std() == pytest.approx(0.004, rel=0.1)
    assert np.array_equal(build_particles(s).radius, p.radius)
