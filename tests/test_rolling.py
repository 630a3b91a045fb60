"""Rolling resistance (contact.rolling, elastic-plastic spring-dashpot torque)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FLOOR, scene, ten_to_one_pour

from taichi_dem import Simulation

R = 0.005


def test_rolling_sphere_stops_at_the_closed_form_distance():
    """A sphere rolling without slip on a floor (v0 = 0.2 m/s, omega = -v0/R) under a
    rolling-resistance torque mu_r R m g (mu_r = 0.05) stops after s = 7 v0^2 / (10 mu_r g)
    = 57.08 mm, within 0.15 % (measured 0.08 %: the elastic recoil of the rolling spring at
    the stop and the first contact's settling), and stays at rest.

    Reference: rigid-body dynamics of a rolling sphere, J = 2/5 m R^2: the friction force
    needed to keep it rolling is 5/7 mu_r m g (well below mu m g), the deceleration 5/7 mu_r g.
    """
    v0, g, mu_r = 0.2, 9.81, 0.05
    items = [{"x": 0.0, "y": R, "vx": v0, "omega": -v0 / R, "radius": R}]
    s = scene(
        items,
        2.5e-6,
        1,
        walls=[FLOOR],
        forces={"gravity": [0.0, -g]},
        contact={"rolling": {"coefficient": mu_r}},
    )
    sim = Simulation(s)
    sim.advance(int(1.2 * v0 / (5 / 7 * mu_r * g) / 2.5e-6))  # 20 % past the stop
    k = sim.kinematics()[0]
    assert k[0] == pytest.approx(7 * v0**2 / (10 * mu_r * g), rel=1.5e-3)  # the closed form
    assert abs(k[2]) < 1e-7 and abs(k[4] * R) < 1e-7


def _pour(rolling: dict | None) -> Simulation:
    return Simulation(
        ten_to_one_pour(contact={"rolling": rolling}) if rolling else ten_to_one_pour()
    )


@pytest.mark.slow
def test_ten_to_one_bed_settles_with_nothing_rolling():
    """The 10:1 bed of test_stability (150 particles, 1-10 mm) poured and left for 0.8 s:
    without rolling resistance a sphere on the floor keeps rolling (the paper's model has no
    rolling friction: 1.2 mm/s measured); with mu_r = 0.1 every particle is at rest (speed
    and omega r below 1e-9 m/s; measured 4e-17) and the kinetic energy is below 1e-20 of the
    potential energy.

    Reference: a static bed is an equilibrium; with rolling resistance no mode of free motion
    remains (positive control: the same pour without it)."""
    free = _pour(None)
    held = _pour({"coefficient": 0.1})
    for sim in (free, held):
        sim.advance(800_000)
    kf, kh = free.kinematics(), held.kinematics()
    r = held.particles.radius
    assert np.hypot(kf[:, 2], kf[:, 3]).max() > 1e-4
    assert np.hypot(kh[:, 2], kh[:, 3]).max() < 1e-9
    assert np.abs(kh[:, 4] * r).max() < 1e-9
    pe = float((4 / 3 * math.pi * r**3 * 2500.0 * 9.81 * kh[:, 1]).sum())
    assert held.kinetic_energy() < 1e-20 * pe


def test_rolling_needs_a_coefficient():
    """contact.rolling without its coefficient is refused, naming the key."""
    from taichi_dem import SceneError

    s = scene([{"x": 0.0, "y": R, "radius": R}], 2.5e-6, 1, walls=[FLOOR])
    s["contact"] = {"rolling": {"damping_ratio": 0.3}}
    with pytest.raises(SceneError, match="contact.rolling.coefficient: missing"):
        Simulation(s)
