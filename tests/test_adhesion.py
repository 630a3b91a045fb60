"""contact.adhesion (DMT: a constant pull-off force while in contact) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FLOOR, scene

from taichi_dem import SceneError, Simulation, load_scene
from taichi_dem.materials import effective_modulus

R = 1e-3  # m
RHO = 2500.0
MASS = 4.0 / 3.0 * math.pi * R**3 * RHO
K = 1.0e4  # N/m
F_AD = 1.0e-4  # N
DT = 2e-6


def sphere_on_floor(pull: float, adhesion: dict, normal: str = "linear", y0: float = R) -> dict:
    """A glass sphere resting (just touching) on the floor, pulled away from it by a body
    force `pull` (N; gravity pointing up), with the given contact.adhesion section."""
    contact = {"normal": normal, "tangential": False, "adhesion": adhesion}
    if normal == "linear":
        contact["linear_stiffness"] = K
    return scene(
        [{"x": 0.0, "y": y0, "radius": R}],
        DT,
        1,
        walls=[FLOOR],
        contact=contact,
        forces={"gravity": [0.0, pull / MASS]},
    )


def overlap(sim: Simulation) -> float:
    return R - sim.state()["y"][0]


@pytest.mark.parametrize("fraction", [0.0, 0.5, 0.9])
def test_sphere_holds_below_the_pull_off_force(fraction):
    """A sphere in contact with the floor, pulled away by P = 0, 0.5, 0.9 F_ad, stays in
    contact and comes to rest where the elastic force balances: K delta = F_ad - P (linear
    spring, critical damping). Reference: the static balance; tolerance 1e-9 relative (the
    damped transient after 2000 steps, 30 periods of the contact, leaves 3e-11 to 1e-10)."""
    sim = Simulation(sphere_on_floor(fraction * F_AD, {"pull_off_force": F_AD}, y0=R - 1e-9))
    sim.advance(2000)
    assert sim.wall_contacts()["i"].size == 1
    assert overlap(sim) == pytest.approx((F_AD - fraction * F_AD) / K, rel=1e-9)
    assert abs(sim.state()["vy"][0]) < 1e-9


def test_sphere_leaves_above_the_pull_off_force():
    """Pulled by P = 1.1 F_ad the sphere leaves: the contact is released (e_n <= 0) and the
    sphere accelerates away at (P / m) with no attraction once apart (DMT has no long-range
    part). Reference: free flight y1 + v1 t + (P / m) t^2 / 2 after the release, to 1e-3
    (measured 1.3e-4: the symplectic Euler offset a dt t / 2)."""
    pull = 1.1 * F_AD
    sim = Simulation(sphere_on_floor(pull, {"pull_off_force": F_AD}, y0=R - 1e-9))
    sim.advance(3000)
    assert sim.wall_contacts()["i"].size == 0
    y1, v1 = sim.state()["y"][0], sim.state()["vy"][0]
    sim.advance(2000)
    t = 2000 * DT
    a = pull / MASS
    assert v1 > 0
    assert sim.state()["y"][0] - y1 == pytest.approx(v1 * t + 0.5 * a * t * t, rel=1e-3)


def test_dmt_work_of_adhesion_on_a_wall_and_between_particles():
    """DMT: F_ad = 2 pi w R*. At zero load a sphere on the wall (R* = R) rests at
    delta = 2 pi w R / K and two touching spheres (R* = R / 2, free of other forces) at
    delta = 2 pi w (R / 2) / K. Reference: the static balance K delta = 2 pi w R*, 1e-9."""
    w = F_AD / (2 * math.pi * R)  # J/m^2: F_ad = 1e-4 N on the wall
    sim = Simulation(sphere_on_floor(0.0, {"work_of_adhesion": w}, y0=R - 1e-9))
    sim.advance(2000)
    assert overlap(sim) == pytest.approx(2 * math.pi * w * R / K, rel=1e-9)
    items = [
        {"x": 0.0, "y": 5e-3, "radius": R},
        {"x": 2 * R - 1e-9, "y": 5e-3, "radius": R},
    ]
    contact = {"normal": "linear", "linear_stiffness": K, "tangential": False}
    pair = scene(items, DT, 1, contact={**contact, "adhesion": {"work_of_adhesion": w}})
    sim = Simulation(pair)
    sim.advance(2000)
    x = sim.state()["x"]
    assert 2 * R - (x[1] - x[0]) == pytest.approx(2 * math.pi * w * (R / 2) / K, rel=1e-9)


def test_hertz_rest_overlap_at_zero_load():
    """Hertz contact at zero load rests where (4/3) E* sqrt(R) delta^1.5 = F_ad (DMT: the
    elastic law is unchanged). Reference: that closed form; tolerance 1e-4 (measured 1.7e-5:
    the incremental e_n of Eq. 8 integrates K_n with the mid-step overlap, second order in
    the step)."""
    sim = Simulation(sphere_on_floor(0.0, {"pull_off_force": F_AD}, normal="hertz",
                                     y0=R - 1e-9))  # fmt: skip
    sim.advance(4000)
    e_star = effective_modulus(4.9e9, 0.23, 3.9e9, 0.25)
    delta = (3 * F_AD / (4 * e_star * math.sqrt(R))) ** (2 / 3)
    assert overlap(sim) == pytest.approx(delta, rel=1e-4)
    assert np.abs(sim.state()["vy"]).max() < 1e-6


def test_adhesion_keys_are_checked():
    """contact.adhesion needs exactly one of work_of_adhesion and pull_off_force."""
    base = scene([{"x": 0.0, "y": R, "radius": R}], DT, 1, walls=[FLOOR])
    for section, what in (({}, "missing"), ({"work_of_adhesion": 0.01, "pull_off_force": 1e-7},
                                             "got both")):  # fmt: skip
        s = {**base, "contact": {"adhesion": section}}
        with pytest.raises(SceneError, match=f"contact.adhesion.work_of_adhesion: {what}"):
            load_scene(s)
