"""Closed-form checks of the contact law, the integrator and the mass convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FLOOR, GLASS, WALL, scene

from taichi_dem import Simulation
from taichi_dem.materials import effective_modulus
from taichi_dem.simulation import mass_and_inertia

R = 0.005  # m
RHO = GLASS["density"]
M = 4.0 / 3.0 * math.pi * R**3 * RHO


def two_body(v: float, dt: float, steps: int, **sections) -> Simulation:
    """Two equal spheres approaching head-on along x with speed v each (gap 1e-6 r)."""
    gap = 1e-6 * R
    items = [
        {"x": -R - gap, "y": 0.0, "vx": v, "radius": R},
        {"x": R + gap, "y": 0.0, "vx": -v, "radius": R},
    ]
    return Simulation(scene(items, dt, steps, **sections))


def impact_history(sim: Simulation, max_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Overlap and relative velocity after every step, stepping one step per launch."""
    x = sim.kinematics()[:, :2]
    v = sim.kinematics()[:, 2:4]
    overlaps = [2 * R - abs(x[1, 0] - x[0, 0])]  # before the first step (no contact yet)
    vrel = [v[0, 0] - v[1, 0]]
    for _ in range(max_steps):
        sim.advance(1)
        x = sim.kinematics()[:, :2]
        v = sim.kinematics()[:, 2:4]
        overlaps.append(2 * R - abs(x[1, 0] - x[0, 0]))
        vrel.append(v[0, 0] - v[1, 0])
        if len(overlaps) > 3 and overlaps[-1] < 0 and max(overlaps) > 0:
            break
    return np.array(overlaps), np.array(vrel)


def contact_duration(overlaps: np.ndarray, dt: float) -> float:
    """Time between the zero crossings of the overlap, linearly interpolated."""
    pos = np.nonzero(overlaps > 0)[0]
    a, b = pos[0], pos[-1]
    t_in = (a - overlaps[a] / (overlaps[a] - overlaps[a - 1])) * dt
    t_out = (b + overlaps[b] / (overlaps[b] - overlaps[b + 1])) * dt
    return t_out - t_in


def test_mass_convention():
    """Spheres moving in a plane: the mass and the moment of inertia about the axis normal to
    the plane are those of a solid sphere of the particle's density, in the engine's own
    per-particle table (prop: radius, m, 1/m, 1/J) as well as in mass_and_inertia.

    Reference: an independent integration over the sphere by 20-point Gauss-Legendre
    quadrature in slices normal to the rotation axis (exact for these polynomials): a slice
    at height z is a disc of radius a = sqrt(r^2 - z^2), mass rho pi a^2 dz, moment
    rho pi a^4 / 2 dz.
    """
    z, w = np.polynomial.legendre.leggauss(20)
    radii = np.array([R, 0.002, 4e-6])
    for r in radii:
        zz, ww = r * z, r * w
        m_ref = float((RHO * np.pi * (r * r - zz * zz) * ww).sum())
        j_ref = float((RHO * np.pi * (r * r - zz * zz) ** 2 / 2 * ww).sum())
        m, j = mass_and_inertia(np.array([r]), np.array([RHO]))
        assert m[0] == pytest.approx(m_ref, rel=1e-13) and j[0] == pytest.approx(j_ref, rel=1e-13)
    items = [{"x": 0.05 * k, "y": 0.0, "radius": float(r)} for k, r in enumerate(radii)]
    sim = Simulation(scene(items, 1e-9, 1))
    assert np.allclose(sim.model.mass, mass_and_inertia(radii, np.full(3, RHO))[0], rtol=1e-14)
    prop = sim.model.dev["prop"].to_numpy()  # the device table the kernels read
    for k, r in enumerate(radii):
        zz, ww = r * z, r * w
        m_ref = float((RHO * np.pi * (r * r - zz * zz) * ww).sum())
        j_ref = float((RHO * np.pi * (r * r - zz * zz) ** 2 / 2 * ww).sum())
        assert prop[k, 1] == pytest.approx(m_ref, rel=1e-13)
        assert 1.0 / prop[k, 2] == pytest.approx(m_ref, rel=1e-13)
        assert 1.0 / prop[k, 3] == pytest.approx(j_ref, rel=1e-13)


def test_free_flight_matches_symplectic_euler():
    """Free flight under gravity: v_k = v0 + k g dt, y_k = y0 + k v0 dt + g dt^2 k(k+1)/2.

    Reference: closed form of symplectic Euler (velocity first, then position).
    """
    g, dt, k = -9.81, 1e-4, 1000
    items = [{"x": 0.0, "y": 10.0, "vx": 0.3, "vy": 2.0, "radius": R}]
    sim = Simulation(scene(items, dt, k, forces={"gravity": [0.0, g]}))
    sim.advance(k)
    st = sim.state()
    assert st["vy"][0] == pytest.approx(2.0 + k * g * dt, rel=1e-12)
    assert st["y"][0] == pytest.approx(
        10.0 + k * 2.0 * dt + g * dt * dt * k * (k + 1) / 2, rel=1e-12
    )
    assert st["x"][0] == pytest.approx(0.3 * k * dt, rel=1e-12)


def test_linear_impact_contact_time_and_restitution():
    """Linear spring, no damping: contact time pi sqrt(m*/K) and restitution 1.

    Reference: undamped harmonic oscillator of the reduced mass m* = m/2.
    """
    k, v = 1e6, 0.5
    t_c = math.pi * math.sqrt(0.5 * M / k)
    dt = t_c / 200
    sim = two_body(
        v,
        dt,
        10**6,
        contact={"normal": "linear", "linear_stiffness": k, "damping": "none", "tangential": False},
    )
    ov, vr = impact_history(sim, 1000)
    assert contact_duration(ov, dt) == pytest.approx(t_c, rel=0.01)
    assert -vr[-1] / (2 * v) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("normal", ["linear", "hertz"])
@pytest.mark.parametrize("e", [0.3, 0.8])
def test_restitution_from_e(normal, e):
    """Damping from a coefficient of restitution e rebounds with e within 1%.

    Reference: e is the ratio of separation to approach speed; for linear contacts
    zeta = -ln e / sqrt(pi^2 + ln^2 e), for Hertz contacts the numerically inverted
    e(zeta) of the Tsuji-type dashpot eta = 2 zeta sqrt(m* K_n(delta)).
    """
    v = 0.5
    contact = {"normal": normal, "damping": "restitution", "restitution": e, "tangential": False}
    if normal == "linear":
        contact["linear_stiffness"] = 1e6
        dt = math.pi * math.sqrt(0.5 * M / 1e6) / 200
    else:
        e_star = effective_modulus(4.9e9, 0.23, 4.9e9, 0.23)
        dt = 2.87 * ((0.5 * M) ** 2 / (0.5 * R * e_star**2 * 2 * v)) ** 0.2 / 400
    sim = two_body(v, dt, 10**7, contact=contact)
    ov, vr = impact_history(sim, 5000)
    assert ov.max() > 0 and ov[-1] < 0  # the contact has ended
    assert -vr[-1] / (2 * v) == pytest.approx(e, rel=0.01)


def test_hertz_contact_time_and_max_overlap():
    """Head-on Hertz impact: t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5) and
    delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5) within 2% at dt <= t_c/50.

    Reference: Hertz impact theory (Johnson, Contact Mechanics, ch. 11), v the approach speed.
    """
    v = 1.0  # each particle; approach speed 2v
    e_star = effective_modulus(4.9e9, 0.23, 4.9e9, 0.23)
    m_star, r_star, w = 0.5 * M, 0.5 * R, 2 * v
    t_c = 2.87 * (m_star**2 / (r_star * e_star**2 * w)) ** 0.2
    d_max = (15 * m_star * w * w / (16 * e_star * math.sqrt(r_star))) ** 0.4
    dt = t_c / 50
    sim = two_body(v, dt, 10**6, contact={"damping": "none", "tangential": False})
    ov, vr = impact_history(sim, 500)
    assert contact_duration(ov, dt) == pytest.approx(t_c, rel=0.02)
    assert ov.max() == pytest.approx(d_max, rel=0.02)
    assert -vr[-1] / w == pytest.approx(1.0, abs=0.01)


@pytest.mark.slow
def test_sliding_to_rolling():
    """A sphere launched sliding on a floor with friction mu starts pure rolling at
    t = 2 u0 / (7 mu g) with speed 5 u0 / 7 (2% tolerance).

    Reference: rigid-body Coulomb friction for a sphere, J = 2/5 m r^2.
    """
    u0, g, mu = 1.0, 9.81, 0.17
    dt = 2.5e-6
    items = [{"x": 0.0, "y": R, "vx": u0, "radius": R}]
    sim = Simulation(scene(items, dt, 10**6, walls=[FLOOR], forces={"gravity": [0.0, -g]}))
    t_roll = 2 * u0 / (7 * mu * g)
    chunk = 200
    times, slip = [], []
    for _ in range(int(1.5 * t_roll / (chunk * dt))):
        sim.advance(chunk)
        st = sim.state()
        times.append(sim.time)
        slip.append(st["vx"][0] + st["omega"][0] * R)
    slip = np.array(slip)
    k = int(np.nonzero(slip < 1e-3 * u0)[0][0])
    # interpolate the time at which the slip velocity reaches zero
    t_stop = times[k - 1] + (times[k] - times[k - 1]) * slip[k - 1] / (slip[k - 1] - slip[k])
    assert t_stop == pytest.approx(t_roll, rel=0.02)
    st = sim.state()
    assert st["vx"][0] == pytest.approx(5 * u0 / 7, rel=0.02)
    assert st["omega"][0] * R == pytest.approx(-5 * u0 / 7, rel=0.02)


def _gas(n: int, seed: int, walls: bool) -> dict:
    rng = np.random.default_rng(seed)
    side = int(math.ceil(math.sqrt(n)))
    items = []
    for k in range(n):
        i, j = divmod(k, side)
        r = R * rng.uniform(0.6, 1.0)
        items.append(
            {
                "x": 2.5 * R * i,
                "y": 2.5 * R * j,
                "vx": rng.normal(0, 1.0),
                "vy": rng.normal(0, 1.0),
                "radius": r,
            }
        )
    w = []
    if walls:
        lo, hi = -2 * R, 2.5 * R * side + R
        w = [
            {"kind": "halfplane", "point": [lo, lo], "normal": [1.0, 0.0], "material": "wall"},
            {"kind": "halfplane", "point": [hi, hi], "normal": [-1.0, 0.0], "material": "wall"},
            {"kind": "halfplane", "point": [lo, lo], "normal": [0.0, 1.0], "material": "wall"},
            {"kind": "halfplane", "point": [hi, hi], "normal": [0.0, -1.0], "material": "wall"},
        ]
    return {"items": items, "walls": w}


def test_momentum_conserved_in_collisions():
    """Particle collisions (no walls, no gravity, with friction and rotation) conserve linear
    momentum to round-off: |P_end - P_0| < 1e-12 sum m|v|.

    Reference: Newton's third law; pair forces are added as +f to one particle and -f to the
    other (Eqs. 20-21). The test holds only if particles collide: at least two particles change
    velocity (only contacts can change one here) and contacts are seen at some of 20 samples.
    """
    g = _gas(25, 3, walls=False)
    sim = Simulation(scene(g["items"], 2e-6, 20000))
    st0 = sim.state()
    m, _ = mass_and_inertia(st0["radius"], np.full(st0["radius"].size, RHO))
    p0 = np.array([(m * st0["vx"]).sum(), (m * st0["vy"]).sum()])
    scale = (m * np.hypot(st0["vx"], st0["vy"])).sum()
    touched = 0
    for _ in range(20):
        sim.advance(1000)
        touched += sim.diagnostics()["contacts"] > 0
    st = sim.state()
    p1 = np.array([(m * st["vx"]).sum(), (m * st["vy"]).sum()])
    assert np.abs(p1 - p0).max() < 1e-12 * scale
    # collisions happened: without walls and body forces only contacts change a velocity
    changed = np.hypot(st["vx"] - st0["vx"], st["vy"] - st0["vy"]) > 1e-3 * np.hypot(
        st0["vx"], st0["vy"]
    )
    assert changed.sum() >= 2 and touched >= 1, (changed.sum(), touched)


def _hertz_energy(sim: Simulation) -> float:
    """Kinetic plus Hertz elastic energy (8/15) E* sqrt(R*) delta^(5/2) of all contacts."""
    st = sim.state()
    e_pp = effective_modulus(4.9e9, 0.23, 4.9e9, 0.23)
    e_pw = effective_modulus(4.9e9, 0.23, 3.9e9, 0.25)
    pos = np.stack([st["x"], st["y"]], 1)
    r = st["radius"]
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    delta = r[:, None] + r[None] - d
    iu = np.triu_indices(r.size, 1)
    dl, rs = delta[iu], (r[:, None] * r[None] / (r[:, None] + r[None]))[iu]
    pe = (8 / 15 * e_pp * np.sqrt(rs[dl > 0]) * dl[dl > 0] ** 2.5).sum()
    for w in sim.scene.all_walls():
        dw = r - (pos - np.array(w.point)) @ np.array(w.normal)
        pe += (8 / 15 * e_pw * np.sqrt(r[dw > 0]) * dw[dw > 0] ** 2.5).sum()
    return sim.kinetic_energy() + pe


def test_energy_conserved_without_damping_or_friction():
    """Elastic Hertz collisions in a closed box, no damping and no friction: total energy
    (kinetic + Hertz elastic (8/15) E* sqrt(R*) delta^(5/2)) stays within 0.5% of its start
    over 20,000 steps at dt = 0.1 of the stability limit.

    Reference: energy conservation of a conservative system; the bound is the symplectic
    Euler energy error for dt/t_c ~ 1/60.
    """
    g = _gas(25, 5, walls=True)
    s = scene(
        g["items"], 1e-6, 20000, walls=g["walls"], contact={"damping": "none", "tangential": False}
    )
    sim = Simulation(s)
    e0 = _hertz_energy(sim)
    touched = 0
    for _ in range(20):
        sim.advance(1000)
        touched += sim.diagnostics()["contacts"] > 0
        assert _hertz_energy(sim) == pytest.approx(e0, rel=5e-3)
    assert sim.rebuilds > 1
    assert touched >= 1  # energy passed through contacts (else only free flight was checked)


def test_wall_material_sets_stiffness():
    """A wall contact uses E* of the particle and the wall material (Eq. 28): a static sphere
    on a floor under gravity settles at the Hertz overlap (3 m g / (4 E* sqrt(r)))^(2/3).

    Reference: Hertz force (4/3) E* sqrt(R*) delta^1.5 = m g with R* = r for a plane.
    """
    g = 9.81
    e_star = effective_modulus(4.9e9, 0.23, WALL["youngs_modulus"], WALL["poisson_ratio"])
    d_eq = (3 * M * g / (4 * e_star * math.sqrt(R))) ** (2 / 3)
    items = [{"x": 0.0, "y": R, "radius": R}]
    sim = Simulation(scene(items, 2e-6, 1, walls=[FLOOR], forces={"gravity": [0.0, -g]}))
    sim.advance(20000)
    assert R - sim.state()["y"][0] == pytest.approx(d_eq, rel=1e-3)


STEEL = {"youngs_modulus": 2.0e11, "poisson_ratio": 0.3, "density": 7800.0}


@pytest.mark.parametrize("top", ["glass", "steel"])
def test_pair_and_wall_materials_set_the_stack_overlaps(top):
    """A sphere of material top resting on a glass sphere on a floor, under gravity: each
    contact settles at the Hertz overlap of its own material pair (Eq. 28), delta = (3 F /
    (4 E* sqrt(R*)))^(2/3), with F = m_top g and R* = r / 2 between the spheres, F = (m_glass
    + m_top) g and R* = r on the floor. The wall material is listed first, so the particles'
    material indices are not 0: glass on glass is the one-material structure (the index a
    runtime value), glass under steel the mixed one (each particle's index read per contact).

    Reference: Hertz force (4/3) E* sqrt(R*) delta^1.5 balancing the weight above a contact.
    """
    g = 9.81
    mats = {"wall": dict(WALL), "glass": dict(GLASS), "steel": dict(STEEL)}
    m_top = 4.0 / 3.0 * math.pi * R**3 * mats[top]["density"]
    e_pair = effective_modulus(4.9e9, 0.23, mats[top]["youngs_modulus"], mats[top]["poisson_ratio"])
    e_wall = effective_modulus(4.9e9, 0.23, WALL["youngs_modulus"], WALL["poisson_ratio"])
    d_pair = (3 * m_top * g / (4 * e_pair * math.sqrt(R / 2))) ** (2 / 3)
    d_wall = (3 * (M + m_top) * g / (4 * e_wall * math.sqrt(R))) ** (2 / 3)
    groups = [
        {"kind": "list", "material": "glass", "items": [{"x": 0.0, "y": R, "radius": R}]},
        {"kind": "list", "material": top, "items": [{"x": 0.0, "y": 3 * R, "radius": R}]},
    ]
    friction = {"glass/glass": 0.2, "glass/wall": 0.2, f"glass/{top}": 0.2, f"{top}/wall": 0.2}
    s = scene([], 1.5e-6, 1, walls=[FLOOR], forces={"gravity": [0.0, -g]}, friction=friction)
    s.update(materials=mats, particles=groups)
    sim = Simulation(s)
    assert sim.structure.mixed_materials == (top != "glass")
    sim.advance(50000)
    y = sim.state()["y"]
    # measured: both overlaps within 1.7e-6 of the closed form (what damping leaves moving)
    assert R - y[0] == pytest.approx(d_wall, rel=1e-5)
    assert 2 * R - (y[1] - y[0]) == pytest.approx(d_pair, rel=1e-5)


def test_segment_wall_contact():
    """A segment wall acts like a plane along its length and ends at its endpoints: a sphere
    dropped onto a tilted segment (30 deg, frictionless) slides off its lower end with the
    speed of the frictionless incline, sqrt(2 g dh), dh the height lost while touching, and a
    sphere dropped beside the segment falls past it untouched.

    Reference: energy conservation on a frictionless incline (no rolling without friction).
    """
    g, ang = 9.81, math.radians(30)
    p0, p1 = (-0.05, 0.05 * math.tan(ang)), (0.05, -0.05 * math.tan(ang))
    seg = {"kind": "segment", "p0": list(p0), "p1": list(p1), "material": "wall"}
    ny = math.cos(ang)  # y component of the segment's upward unit normal
    x0 = -0.03
    y0 = -x0 * math.tan(ang) + R / ny + 1e-6
    items = [{"x": x0, "y": y0, "radius": R}, {"x": 0.2, "y": 0.0, "radius": R}]
    s = scene(
        items,
        2e-6,
        1,
        walls=[seg],
        forces={"gravity": [0.0, -g]},
        friction={"glass/glass": 0.0, "glass/wall": 0.0},
    )
    sim = Simulation(s)
    left_at = None
    for _ in range(1000):
        sim.advance(250)
        st = sim.state()
        if st["x"][0] > p1[0] + R and left_at is None:
            left_at = (st["x"][0], st["y"][0], st["vx"][0], st["vy"][0])
            break
    assert left_at is not None
    x, y, vx, vy = left_at
    # past the end of the segment the sphere is in free fall: energy still balances
    dh = y0 - y
    assert math.hypot(vx, vy) == pytest.approx(math.sqrt(2 * g * dh), rel=0.01)
    assert vx > 0 and vy < 0
    # the segment ends: the sphere falls below where an infinite plane would have held it
    sim.advance(50000)
    st = sim.state()
    resting_on_plane = -st["x"][0] * math.tan(ang) + R / ny
    assert st["y"][0] < resting_on_plane - 2 * R
    st = sim.state()
    assert st["x"][1] == 0.2 and st["vx"][1] == 0.0  # the bystander fell straight
    assert st["vy"][1] == pytest.approx(-g * sim.time, rel=1e-9)
