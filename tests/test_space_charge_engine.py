"""forces.space_charge in the engine: the force it applies against the float64 reference of
taichi_dem.strip_field (itself checked against the image series, the cot formula and an FD
Poisson solve in test_strip_field.py), both layouts, what compiles, and the scene checks.

The applied force is read from one step: a particle at rest with no other force gets
v = F dt / m (symplectic Euler), so F = m v / dt to rounding (1e-15 relative)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taichi_dem import SceneError, Simulation, checkpoint, load_scene
from taichi_dem import strip_field as sf
from taichi_dem.config import scene_warnings
from taichi_dem.forces.space_charge import space_charge_setup

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"
H = 200e-6
DEPTH = 8e-6
DT = 1e-8
#: Stokes drag: zero on particles at rest (the force tests), on here so that every fused
#: space-charge test shares one compiled structure (test_space_charge_limit, _scene)
DRAG = "forces.drag={air_viscosity: 1.81e-5}"


def quiet_gap(
    items: str, width: float = 400e-6, extra: tuple[str, ...] = (), centre: float = 0.0
) -> list[str]:
    """Overrides of the toner scene: the given particles (Q/M 0.02 C/kg), no applied field
    (V_ch = 0, both roll levels 0 V), a periodic box [centre - width/2, centre + width/2),
    space charge (line charges, the rows' far-field limit: the model these tests check) and
    drag on (no drag force at rest)."""
    half = width / 2
    return [
        f"particles=[{{kind: list, material: toner, charge_to_mass: 0.02, items: [{items}]}}]",
        "forces.electrostatic.v_charge=0.0",
        "forces.electrostatic.v_high=0.0",
        "forces.electrostatic.v_low=0.0",
        "forces.electrostatic.periods=null",
        "simulation.steps=1",
        "simulation.seed=null",
        f"domain.xmin={centre - half}",
        f"domain.xmax={centre + half}",
        f"forces.space_charge={{depth: {DEPTH}, charges: lines}}",
        DRAG,
        *extra,
    ]


def applied_force(sim: Simulation, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n, 2) force in N that one step applies to particles placed at rest at (x, y)."""
    zero = np.zeros(sim.n)
    sim.set_state(x=x, y=y, vx=zero, vy=zero, omega=zero)
    sim.advance(1)
    st = sim.state()
    return np.stack([st["vx"], st["vy"]], 1) * sim.model.mass[:, None] / DT


def reference_force(sim: Simulation, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """q E from strip_field (all pairs, periodic copies to 1e-15, own image), float64."""
    d = sim.scene.domain
    geom = sf.StripGeometry(H, d.xmax - d.xmin)
    q = sim.model.charge
    e = sf.field_at_particles(np.stack([x - d.xmin, y], 1), q / DEPTH, geom)
    return q[:, None] * e


PAIR = "{x: 0.0, y: 5.0e-5, radius: 4.0e-6}, {x: 1.0e-5, y: 5.0e-5, radius: 2.5e-6}"


@pytest.mark.parametrize("tolerance", ["1e-10", "1e-4"])
def test_pair_force_equals_strip_reference(tolerance):
    """Two toner (4 and 2.5 um, 5.9 and 1.44 fC, D = 8 um) in a 1.6 mm box: the force the
    engine applies on each equals q E of the reference within 1e-4 relative (of the larger
    component of the pair's force), at separations from touching (centres r1 + r2 + 1 nm
    apart) to 3 h in x, stacked in y, near either plate, and across the periodic seam; with
    the default far tolerance (1e-4 per source, relative to lambda / (4 eps0 h)) and a tight
    one. Measured: 2e-12 (tight) and 8e-12 (default; the bound is per source at the cut-off)."""
    width = 1.6e-3
    sim = Simulation(TONER, overrides=quiet_gap(PAIR, width, (
        f"forces.space_charge.tolerance={tolerance}",)))  # fmt: skip
    r1, r2 = 4e-6, 2.5e-6
    touch = r1 + r2 + 1e-9
    cases = [  # (x1, y1, x2, y2), m
        (0.0, 50e-6, touch, 50e-6),
        (0.0, 100e-6, 0.0, 100e-6 + touch),
        (0.0, r1 + 1e-9, touch * 0.6, r1 + 0.8 * touch),
        (0.0, H - r1 - 1e-9, 30e-6, H - r2 - 1e-9),
        (0.0, 30e-6, 21e-6, 40e-6),  # just beyond the cut-off w = 20 um: far modes
        (0.0, 80e-6, 45e-6, 30e-6),
        (0.0, 30e-6, 0.5 * H, 60e-6),
        (0.0, 100e-6, H, 100e-6),
        (0.0, 20e-6, 2 * H, 40e-6),
        (0.0, 100e-6, 3 * H, 110e-6),
        (-width / 2 + 3e-6, 50e-6, width / 2 - 3.6e-6, 52e-6),  # 7 um across the seam
        (-width / 2 + 1e-6, 150e-6, width / 2 - 1e-6 - 0.5 * H, 150e-6),  # h/2 across it
    ]
    worst = 0.0
    for x1, y1, x2, y2 in cases:
        x, y = np.array([x1, x2]), np.array([y1, y2])
        f = applied_force(sim, x, y)
        ref = reference_force(sim, x, y)
        for i in range(2):
            err = np.abs(f[i] - ref[i]).max() / np.abs(ref[i]).max()
            worst = max(worst, err)
            assert err < 1e-4, (x1, y1, x2, y2, i, f[i], ref[i])
    print(f"\ntolerance {tolerance}: worst relative error {worst:.1e}")


@pytest.mark.parametrize("width", [400e-6, 2e-3])
def test_single_charge_image_force(width):
    """One 4 um toner (5.9 fC): the force towards the plates equals the 2D closed form
    F = -q lambda / (4 eps0 h) cot(pi y / h) (strip_field.self_image_field_y, checked
    against the image series) plus its periodic copies (strip_field.self_field), within 1e-4,
    from touching the OPC to touching the roll, zero at mid-gap (to 1e-12 of q lambda /
    (4 eps0 h)); 9.757 nN at contact (docs/physics/space_charge.md). No x force. Measured: 1e-15."""
    sim = Simulation(TONER, overrides=quiet_gap("{x: 0.0, y: 5.0e-5, radius: 4.0e-6}", width))
    q = sim.model.charge[0]
    scale = q * q / DEPTH / (4 * sf.EPS0 * H)  # q K: the force scale (zero at mid-gap)
    for yy in (4e-6 + 1e-9, 10e-6, 50e-6, 100e-6, 150e-6, H - 4e-6 - 1e-9):
        x, y = np.array([17e-6]), np.array([yy])
        f = applied_force(sim, x, y)[0]
        ref = reference_force(sim, x, y)[0]
        closed = q * sf.self_image_field_y(yy, q / DEPTH, H)
        assert abs(f[1] - ref[1]) <= 1e-4 * abs(ref[1]) + 1e-12 * scale
        assert abs(f[0]) <= 1e-12 * scale
        if width > 1e-3:  # copies 10 h away change the image force by < 1e-13
            assert abs(f[1] - closed) <= 1e-4 * abs(closed) + 1e-12 * scale
    sim.set_state(x=np.array([0.0]), y=np.array([4e-6 + 1e-9]))
    contact = q * sf.self_image_field_y(4e-6, q / DEPTH, H)
    assert contact == pytest.approx(-9.757e-9, rel=1e-3)


def rows(count: int = 60) -> str:
    """Override: count toner hanging from the roll (4 / 2.5 um), 30 of 3 um on the OPC."""
    return (
        f"particles=[{{kind: layer, count: {count}, radii: [4.0e-6, 2.5e-6], material: toner, "
        "surface_y: 2.0e-4, side: below, x_range: [-2.0e-4, 2.0e-4], charge_to_mass: 0.02}, "
        "{kind: layer, count: 30, radii: [3.0e-6], material: toner, surface_y: 0.0, side: above, "
        "x_range: [-2.0e-4, 2.0e-4], charge_to_mass: 0.02}]"
    )


def _kept(k: int, mode: str = "fused") -> Simulation:
    """The 90-toner rows scene with the field evaluated every k steps."""
    over = [rows(), "forces.electrostatic.periods=null", "simulation.steps=400",
            f"forces.space_charge={{depth: {DEPTH}, refresh_every: {k}, charges: lines}}", DRAG,
            f"simulation.mode={mode}"]  # fmt: skip
    return Simulation(TONER, overrides=over)


@pytest.mark.slow
def test_fused_and_parallel_layouts_agree_to_the_bit():
    """The toner scene with 90 toner on both plates and space charge on: 400 steps of the
    fused layout (one thread, serial stages) and of the parallel layout (parallel tasks,
    coloured near pairs) give the same positions to the bit. Reference: the fused run."""
    runs = []
    for mode in ("fused", "parallel"):
        sim = _kept(1, mode)
        sim.advance(400)
        runs.append(sim.kinematics())
    assert np.array_equal(runs[0], runs[1])
    assert np.abs(runs[0][:, 2:4]).max() > 0  # they moved


def _compiled(sim: Simulation) -> int:
    kernels = (sim.engine.run_fused, sim.engine.step_parallel, sim.engine.diagnostics_kernel)
    return sum(len(k._primal.compiled_kernels) for k in kernels)


def test_runtime_values_compile_nothing():
    """A second space-charge simulation with another depth, cut-off, tolerance, n_sub, image
    force off, roll voltage, box width and particle count shares the engine of the first and
    compiles no new kernel instance. Reference: Taichi's per-kernel cache."""
    over = ["forces.electrostatic.periods=null", "simulation.steps=20", DRAG]
    a = Simulation(TONER, overrides=[rows(), *over, f"forces.space_charge={{depth: {DEPTH}}}"])
    a.advance(20)
    before = _compiled(a)
    b = Simulation(
        TONER,
        overrides=[
            rows(40),
            *over,
            "forces.space_charge={depth: 5.0e-6, cutoff: 3.0e-5, tolerance: 1e-6, n_sub: 2, "
            "image_force: false}",
            "forces.electrostatic.v_high=900.0",
            "domain.xmin=-4.0e-4",
            "domain.xmax=4.0e-4",
        ],
    )
    assert b.engine is a.engine
    b.advance(20)
    assert _compiled(b) == before


def test_setup_modes_follow_the_tolerance():
    """The mode count is the smallest meeting the tolerance at the far distance (one bin of
    floor(P / w) per cut-off): 37 for w = 20 um, 1e-4 (docs/physics/space_charge.md)."""
    s = load_scene(TONER, [f"forces.space_charge={{depth: {DEPTH}}}"])
    setup = space_charge_setup(s)
    assert setup.n_bins == 20 and setup.width_m == pytest.approx(20e-6)
    assert setup.n_modes == 37 and setup.bound_per_source <= 1e-4


@pytest.mark.parametrize(
    "over,match",
    [
        (["forces.space_charge={depth: 8.0e-6, tolerance: 1e-3, n_modes: 10}"],
         r"forces.space_charge.tolerance: .*give one of them"),
        (["forces.space_charge={depth: 8.0e-6}", "domain.periodic_x=false"],
         r"forces.space_charge: needs domain.periodic_x: true"),
        (["forces.space_charge={depth: 8.0e-6}", "forces.electrostatic.enabled=false",
          "forces.electrostatic.gap=null", "forces.electrostatic.v_charge=null",
          "forces.electrostatic.n_terms=null", "forces.electrostatic.method=null",
          "forces.electrostatic.v_high=null", "forces.electrostatic.v_low=null",
          "forces.electrostatic.duty=null", "forces.electrostatic.high_first=null",
          "particles.0.charge_to_mass=null"],
         r"forces.space_charge: needs an enabled forces.electrostatic"),
        (["forces.space_charge={depth: 8.0e-6, cutoff: 2.0e-4}"],
         r"forces.space_charge.cutoff: got 0.0002 m, too long .* cutoff <= 0.000133333 m"),
        (["forces.space_charge={cutoff: 1.0e-5}"], r"forces.space_charge.depth: missing"),
        (["forces.space_charge={depth: 8.0e-6, n_sub: 3}"], r"forces.space_charge.n_sub: .*1 or 2"),
        (["forces.space_charge={depth: 8.0e-6, refresh_every: 0}"],
         r"forces.space_charge.refresh_every: .*whole number of steps, 1 to 1000000"),
    ],
)  # fmt: skip
def test_scene_checks(over, match):
    """Bad forces.space_charge sections are refused with one line naming the key."""
    with pytest.raises(SceneError, match=match):
        load_scene(TONER, over)


@pytest.mark.parametrize("key,value", [("cutoff", "1.0e-5"), ("refresh_every", "2")])
def test_keys_of_a_disabled_field_warn(key, value):
    """A key of a disabled forces.space_charge has no effect: the scene loads with one
    warning naming the key and enabled (the project's rule: no-effect values warn)."""
    sc = f"forces.space_charge={{depth: 8.0e-6, enabled: false, {key}: {value}}}"
    s = load_scene(TONER, [sc])
    ws = scene_warnings(s)
    assert len(ws) == 1 and ws[0].startswith(
        f"forces.space_charge.{key}: got {value.replace('1.0e-5', '1e-05')}, which has no "
        "effect with forces.space_charge.enabled = false"
    ), ws


def _field(sim: Simulation) -> np.ndarray:
    return sim.st.fcache.to_numpy()


def test_refresh_every_keeps_the_field_of_its_last_evaluation():
    """refresh_every: 3 evaluates the pair field in steps 0, 3, 6, ... and keeps it in between
    (each toner's own image field is the force's, every step): the field kept in steps 6-8 is
    the one of the positions at the start of step 6, to the bit the field an every-step run
    evaluates from that state, and within 1e-6 of the rms field of the float64 all-pairs
    reference less the own images (strip_field.field_at_particles, self_image_field_y; the far
    truncation bound is 1e-4 per source, the measured error ~1e-7); step 9 evaluates anew.
    After set_state the next step evaluates whatever its number (the kept field would be of
    the old positions). Reference: an every-step (refresh_every: 1) simulation loaded with the
    same state, and strip_field."""
    sim, every = _kept(3), _kept(1)
    sim.advance(6)
    s6, k6 = sim.save_state(), sim.kinematics()
    every.load_state(s6)
    every.advance(1)
    sim.advance(1)
    assert np.array_equal(_field(sim), _field(every))
    d = sim.scene.domain
    lam = sim.model.charge / DEPTH
    ref = sf.field_at_particles(
        np.stack([k6[:, 0] - d.xmin, k6[:, 1]], 1), lam, sf.StripGeometry(H, d.xmax - d.xmin)
    )
    ref[:, 1] -= sf.self_image_field_y(k6[:, 1], lam, H)  # the kept field is the pairs'
    rms = np.sqrt((ref**2).sum(1).mean())
    assert np.abs(_field(sim) - ref).max() < 1e-6 * rms
    e6 = _field(sim)
    sim.advance(2)  # steps 7, 8 keep it while the toner move
    assert np.array_equal(_field(sim), e6)
    assert not np.array_equal(sim.kinematics(), k6)
    s9 = sim.save_state()
    sim.advance(1)  # step 9 evaluates
    every.load_state(s9)
    every.advance(1)
    assert not np.array_equal(_field(sim), e6)
    assert np.array_equal(_field(sim), _field(every))
    k = sim.kinematics()
    sim.set_state(y=k[:, 1] - 1e-6)  # step 10 would keep the field of step 9
    every.load_state(sim.save_state())
    sim.advance(1)
    every.advance(1)
    assert np.array_equal(_field(sim), _field(every))


@pytest.mark.parametrize("mode", ["fused", "parallel"])
@pytest.mark.slow
def test_resume_between_refreshes_is_bit_identical(tmp_path, mode):
    """refresh_every: 3, a checkpoint at step 7 (two steps after an evaluation at 6): 7 steps,
    checkpoint, a new Simulation from it, 7 more steps give the positions and velocities of
    14 straight steps to the bit, because the kept field is part of the State (fcache).
    Reference: the uninterrupted run."""
    straight = _kept(3, mode)
    straight.advance(14)
    first = _kept(3, mode)
    first.advance(7)
    resumed = checkpoint.restore(checkpoint.save(first, tmp_path / "ck.npz"), scene=None)
    resumed.advance(7)
    assert np.array_equal(straight.kinematics(), resumed.kinematics())
    assert np.abs(straight.kinematics()[:, 2:4]).max() > 0


def test_format_3_checkpoint_resumes_with_a_fresh_field(tmp_path):
    """A checkpoint in the previous format (3: ten flags, no fcache), taken at step 7 of a
    refresh_every: 3 run, resumes with its field marked stale: the first step evaluates it
    (to the bit the field an every-step run evaluates from the same state), where the kept
    field of a format-3 file, which has none, would be zero. Reference: that run."""
    import json

    first = _kept(3)
    first.advance(7)
    path = checkpoint.save(first, tmp_path / "ck.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "state__fcache"}
    meta = json.loads(bytes(arrays["meta"]).decode())
    meta["format"] = 3
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    arrays["state__flags"] = arrays["state__flags"][:10]
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    resumed = checkpoint.restore(old, scene=None)
    every = _kept(1)
    every.load_state(resumed.save_state())
    resumed.advance(1)
    every.advance(1)
    assert np.abs(_field(resumed)).max() > 0
    assert np.array_equal(_field(resumed), _field(every))
