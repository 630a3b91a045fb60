"""The neighbour table: binning against brute force, history across re-binning, overflow,
and the Coulomb bound in a loaded bed."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scene

from taichi_dem import CapacityError, Simulation
from taichi_dem.flags import F_REBUILD, V_SKIN_LEFT
from taichi_dem.tables import current_layer

R = 0.005


def _pairs_brute(x: np.ndarray, r: np.ndarray, skin: float, period: float | None) -> set:
    """All pairs (i < j) with centre distance < r_i + r_j + skin, by an O(N^2) search."""
    d = x[:, None, :] - x[None, :, :]
    if period is not None:
        d[..., 0] -= period * np.round(d[..., 0] / period)
    dist = np.linalg.norm(d, axis=2)
    cut = r[:, None] + r[None, :] + skin
    i, j = np.nonzero(np.triu(dist < cut, 1))
    return set(zip(i.tolist(), j.tolist()))


def _pairs_table(sim: Simulation) -> set:
    cnt = sim.st.nbc.to_numpy()[: sim.n]
    jj = current_layer(sim.st.nb.to_numpy(), sim.n, sim.capacity)
    return {(i, int(jj[i, k])) for i in range(sim.n) for k in range(cnt[i])}


@pytest.mark.parametrize("periodic", [False, True])
def test_binning_matches_brute_force(periodic):
    """The grid-binned neighbour table lists exactly the pairs that an O(N^2) search finds
    within r_i + r_j + skin, for random polydisperse discs with radii spanning 10:1, at the
    start and after the bed has moved and been re-binned many times.

    Reference: brute-force pair search on the positions of the last table build (x_ref).
    """
    s = scene([], 1e-6, 1, forces={"gravity": [0.0, -9.81]})
    s["particles"] = [
        {
            "kind": "pour",
            "count": 300,
            "material": "glass",
            "radius_distribution": {
                "distribution": "lognormal",
                "median": 0.003,
                "sigma": 0.8,
                "min": 0.001,
                "max": 0.01,
            },
            "region": [-0.1, 0.0, 0.1, 0.25],
        }
    ]
    s["walls"] = [{"kind": "halfplane", "point": [0, 0], "normal": [0, 1], "material": "wall"}]
    if periodic:
        s["domain"] = {"xmin": -0.1, "xmax": 0.1, "periodic_x": True}
    else:
        s["vessel"] = {"xmin": -0.1, "xmax": 0.1, "material": "wall"}
        s["walls"] = []
    sim = Simulation(s)
    r = sim.particles.radius
    assert r.max() / r.min() == pytest.approx(10.0, rel=0.05)
    period = 0.2 if periodic else None
    for _ in range(3):
        sim.advance(40000 if _ else 1)
        xref = sim.st.xref.to_numpy()
        want = _pairs_brute(xref, r, sim.model.skin, period)
        assert _pairs_table(sim) == want
    assert sim.rebuilds > 3
    # every actually overlapping pair is in the table
    st = sim.state()
    x = np.stack([st["x"], st["y"]], 1)
    touching = _pairs_brute(x, r, 0.0, period)
    assert touching and touching <= _pairs_table(sim)


@pytest.mark.parametrize("periodic", [False, True])
def test_skipped_skin_checks_rebuild_at_the_same_steps(periodic):
    """The fused step skips the per-particle skin check while max |v| dt summed since the
    table build is under a quarter of half the skin. After every single step of a fast gas
    of spheres (rebuilds every few dozen steps), a table build is requested exactly when some
    particle has moved more than half the skin from its position at the last build, and the
    run passes through both regimes (skipped and checked steps).

    Reference: the rebuild criterion |x_i - x_ref,i| > skin / 2 evaluated on the host from
    the state's positions and reference positions (minimum image when periodic).
    """
    rng = np.random.default_rng(3)
    items = [
        {"x": -0.04 + 0.02 * (k % 5), "y": 0.006 + 0.012 * (k // 5), "radius": R,
         "vx": float(v[0]), "vy": float(v[1])}
        for k, v in enumerate(rng.uniform(-0.6, 0.6, (20, 2)))
    ]  # fmt: skip
    floor = [{"kind": "halfplane", "point": [0, 0], "normal": [0, 1], "material": "wall"}]
    s = scene(items, 5e-6, 1, walls=floor, forces={"gravity": [0.0, -9.81]})
    if periodic:
        s["domain"] = {"xmin": -0.05, "xmax": 0.05, "periodic_x": True}
    else:
        s["vessel"] = {"xmin": -0.05, "xmax": 0.05, "material": "wall"}
        s["walls"] = []
    s["simulation"]["mode"] = "fused"
    sim = Simulation(s)
    half = 0.5 * sim.model.skin
    skipped = checked = 0
    for _ in range(1500):
        sim.advance(1)
        x, xref = sim.st.kin.to_numpy()[:, :2], sim.st.xref.to_numpy()
        dr = x - xref
        if periodic:
            dr[:, 0] -= 0.1 * np.round(dr[:, 0] / 0.1)
        due = bool(((dr * dr).sum(1) > half * half).any())
        assert bool(sim.st.flags_host()[F_REBUILD]) == due
        left = sim.st.fvals.to_numpy()[V_SKIN_LEFT]
        skipped += left > 0.0
        checked += left <= 0.0
    assert sim.rebuilds > 5 and skipped > 100 and checked > 100


def _stack_scene(**extra) -> dict:
    """Three spheres in a pyramid on a floor with friction: the upper one wedges the lower
    two apart, so every contact carries a tangential force at rest."""
    items = [
        {"x": -R * 1.05, "y": R, "radius": R},
        {"x": R * 1.05, "y": R, "radius": R},
        {"x": 0.0, "y": R + 2 * R * np.sqrt(1 - 1.05**2 / 4) + 1e-5, "radius": R},
    ]
    floor = [{"kind": "halfplane", "point": [0, 0], "normal": [0, 1], "material": "wall"}]
    return scene(items, 2e-6, 1, walls=floor, forces={"gravity": [0.0, -9.81]}, **extra)


def test_history_survives_rebinning():
    """A resting stack keeps its tangential elastic forces (Eq. 16 history) across a forced
    re-sort of the grid: two identical runs, one re-binned every 50 steps, give the same e_s
    at every contact to round-off.

    Reference: the run without forced re-binning (same physics, table built once).
    """
    a = Simulation(_stack_scene())
    b = Simulation(_stack_scene())
    a.advance(40000)
    b.advance(40000)
    for _ in range(20):
        a.advance(50)
        b.force_rebuild()
        b.advance(50)
    assert b.rebuilds >= a.rebuilds + 20
    ca, cb = a.contacts(), b.contacts()
    key_a = {(int(i), int(j)): es for i, j, es in zip(ca["i"], ca["j"], ca["es"])}
    key_b = {(int(i), int(j)): es for i, j, es in zip(cb["i"], cb["j"], cb["es"])}
    assert set(key_a) == set(key_b) == {(0, 2), (1, 2)}
    for k in key_a:
        assert abs(key_a[k]) > 1e-4  # a real tangential force, N
        assert key_b[k] == pytest.approx(key_a[k], rel=1e-9)
    wa, wb = a.wall_contacts(), b.wall_contacts()
    np.testing.assert_allclose(wb["es"], wa["es"], rtol=1e-9)


def _cluster(n_side: int = 5) -> list[dict]:
    """A dense hexagonal cluster of touching discs, squeezed by inward velocities."""
    items = []
    c = R * (n_side - 1)
    for row in range(n_side):
        for col in range(n_side):
            x, y = 2 * R * col + R * (row % 2), R * np.sqrt(3) * row
            items.append({"x": x, "y": y, "vx": -10 * (x - c), "vy": -10 * (y - c), "radius": R})
    return items


def test_table_overflow_grows_and_redoes_step():
    """With one neighbour slot per particle, a dense cluster overflows the table; the host
    grows it and redoes the step, so the run equals one with ample capacity, to round-off.

    Reference: the same run with capacity 16 (never overflows).
    """
    tiny = Simulation(scene(_cluster(), 2e-6, 1, contact={"capacity": 1}))
    ample = Simulation(scene(_cluster(), 2e-6, 1, contact={"capacity": 16}))
    tiny.advance(400)
    ample.advance(400)
    assert tiny.growths >= 1 and tiny.capacity >= 3
    assert ample.growths == 0
    for k in ("x", "y", "vx", "vy", "omega"):
        np.testing.assert_allclose(tiny.state()[k], ample.state()[k], rtol=1e-9, atol=1e-15)
    assert tiny.diagnostics()["contacts"] == ample.diagnostics()["contacts"] > 0


def test_table_overflow_beyond_max_capacity_stops_clearly():
    """When the table would need more slots than contact.max_capacity the run stops with an
    error naming the particle, the count and the key to raise."""
    sim = Simulation(scene(_cluster(), 2e-6, 1, contact={"capacity": 1, "max_capacity": 2}))
    with pytest.raises(CapacityError, match="contact.max_capacity = 2"):
        sim.advance(10)


def test_coulomb_bound_in_loaded_bed():
    """|e_s| <= mu e_n at every contact (pairs and walls) of a bed poured under gravity, at
    every sampled time (Eq. 19), and some contacts are at the bound (sliding happened).

    Reference: the Coulomb slider condition of Eq. 19 with the pair's mu (Table 1 values).
    """
    s = scene([], 2.5e-6, 1, forces={"gravity": [0.0, -9.81]})
    s["particles"] = [
        {
            "kind": "pour",
            "count": 60,
            "radii": [R, 2 * R],
            "fractions": [0.5, 0.5],
            "material": "glass",
            "region": [-0.05, 0.0, 0.05, 0.4],
        }
    ]
    s["vessel"] = {"xmin": -0.05, "xmax": 0.05, "material": "wall"}
    sim = Simulation(s)
    at_bound = 0
    for _ in range(12):
        sim.advance(10000)
        for c in (sim.contacts(), sim.wall_contacts()):
            ratio = np.abs(c["es"]) / (c["mu"] * c["en"])
            assert np.all(ratio <= 1.0 + 1e-12)
            at_bound += int(np.sum(ratio > 1 - 1e-9))
    assert at_bound > 0
    assert sim.diagnostics()["contacts"] > 60


def _run_path(sim: Simulation, path: str, steps: int) -> None:
    """Advance a parallel-layout simulation through one of its CPU paths: 'workers' (one
    persistent worker per thread, many steps per launch), 'graph' (a kernel per step through
    the compute graph) or 'direct' (a kernel per step, launched as on GPUs)."""
    eng = sim.engine
    eng.workers, eng.use_graph = path == "workers", path == "graph"
    try:
        sim.advance(steps)
    finally:
        eng.workers = eng.structure.layout == "parallel" and not eng.comps.integrator.has_prepare
        eng.use_graph = eng._graph is not None


def _blocks(sim: Simulation) -> int:
    """The index blocks of the workers' last launch (cpu_workers.S_NBLOCKS of the sched array)."""
    from taichi_dem.cpu_workers import S_NBLOCKS

    return int(sim.scratch.arrays["sched"][S_NBLOCKS])


def _same(a: tuple, b: tuple) -> None:
    """Kinematics and pair and wall contacts (indices, normal and tangential force) equal to
    the bit."""
    assert np.array_equal(a[0], b[0])
    for x, y in zip(a[1:3], b[1:3]):
        for k in ("i", "en", "es"):
            assert np.array_equal(x[k], y[k])


@pytest.mark.slow
def test_parallel_layout_is_deterministic_and_matches_fused():
    """The parallel layout is deterministic and follows the fused one to round-off. On CPUs
    its workers run the pair pass over index blocks in two colours (all blocks of a colour
    at once, claimed by any worker); a rerun gives the same trajectories, contacts and
    contact history to the bit. The kernel per step (the GPUs' path: tiles in four colours)
    is deterministic too. Each sums a particle's pair forces in another order than the
    fused layout, which both follow to round-off (1e-9 relative after 3,000 steps of a
    settling bidisperse bed with pair and wall contacts and rebuilds).

    Reference: a rerun (bitwise), the fused layout (round-off)."""
    from taichi_dem.beds import bed_particles, bed_scene

    runs = []
    for mode, path in (("fused", ""), ("parallel", "workers"), ("parallel", "workers"),
                       ("parallel", "graph"), ("parallel", "graph")):  # fmt: skip
        p, width = bed_particles(120, seed=4, small_fraction=0.3)
        s = bed_scene(width, "float64")
        s["simulation"]["mode"] = mode
        s["contact"] = {"skin": 0.02}
        sim = Simulation(s, particles=p)
        assert sim.mode == mode
        if mode == "parallel":
            assert sim.engine.workers  # the CPU default
            _run_path(sim, path, 3000)
            if path == "workers":
                assert _blocks(sim) >= 4  # blocks in every colour, two or more each
        else:
            sim.advance(3000)
        runs.append((sim.kinematics(), sim.contacts(), sim.wall_contacts(), sim.rebuilds))
    (kf, cf, wf, rf), *par = runs
    assert rf >= 2 and all(r[3] == rf for r in par)
    _same(par[0], par[1])
    _same(par[2], par[3])
    assert cf["i"].size > 100 and wf["i"].size > 5
    for kp, cp, _, _ in (par[0], par[2]):
        np.testing.assert_allclose(kp[:, :2], kf[:, :2], rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(cp["i"], cf["i"])
        np.testing.assert_allclose(cp["en"], cf["en"], rtol=1e-6)


def test_parallel_workers_with_partners_far_in_index_use_tiles():
    """Particles numbered in random order (a listed partner can be any index): the reach of
    the table is nearly N, too few index blocks (cpu_workers.MIN_BLOCKS), so the workers run the
    pair pass over the tiles in colours, as the kernel per step does: the same state to the
    bit as that path, and the fused layout's to round-off (1e-9 relative after 1,500 steps
    with rebuilds).

    Reference: the kernel-per-step path (bitwise), the fused layout (round-off)."""
    from taichi_dem.beds import bed_particles, bed_scene
    from taichi_dem.cpu_workers import MIN_BLOCKS
    from taichi_dem.generate import ParticleArrays

    runs = []
    for mode, path in (("fused", ""), ("parallel", "workers"), ("parallel", "graph")):
        p, width = bed_particles(200, seed=5, small_fraction=0.3)
        order = np.random.default_rng(0).permutation(p.n)
        p = ParticleArrays(*(getattr(p, f)[order] for f in p.__dataclass_fields__))
        s = bed_scene(width, "float64")
        s["simulation"]["mode"] = mode
        s["contact"] = {"skin": 0.02}
        sim = Simulation(s, particles=p)
        if mode == "parallel":
            _run_path(sim, path, 1500)
            if path == "workers":
                assert _blocks(sim) < MIN_BLOCKS
        else:
            sim.advance(1500)
        runs.append((sim.kinematics(), sim.contacts(), sim.wall_contacts(), sim.rebuilds))
    (kf, cf, _, rf), a, b = runs
    assert rf >= 1 and a[3] == b[3] == rf
    _same(a, b)
    assert cf["i"].size > 150
    np.testing.assert_allclose(a[0][:, :2], kf[:, :2], rtol=1e-9, atol=1e-12)


def test_parallel_workers_grow_tables_and_stop_at_faults_like_the_step_kernels():
    """A table overflow inside a workers' launch stops it at the step before, the host grows
    the table and the run goes on, as with the kernel per step: the same growths, steps and
    table (the same pairs in the same slots), and kinematics equal to round-off (the two
    sum a particle's pair forces in other orders; 1e-9 relative after 400 steps); a rerun
    of the workers equals it to the bit.

    Reference: the kernel-per-step path (tables bitwise, kinematics to round-off), a rerun
    (bitwise)."""
    out = []
    for path in ("workers", "workers", "graph"):
        sim = Simulation(scene(_cluster(), 2e-6, 1, contact={"capacity": 1},
                               simulation={"mode": "parallel"}))  # fmt: skip
        _run_path(sim, path, 400)
        assert sim.growths >= 1
        out.append((sim.save_state(), sim.growths))
    (a, ga), (a2, _), (b, gb) = out
    assert ga == gb and a["step"] == b["step"] == 400
    for k in a["arrays"]:
        assert np.array_equal(a["arrays"][k], a2["arrays"][k]), k
    for k in ("nb", "nbc"):
        assert np.array_equal(a["arrays"][k], b["arrays"][k]), k
    np.testing.assert_allclose(a["arrays"]["kin"][:, :2], b["arrays"]["kin"][:, :2],
                               rtol=1e-9, atol=1e-12)  # fmt: skip


@pytest.mark.slow
def test_parallel_strips_are_deterministic_and_match_fused():
    """A bed tall enough for the kernel per step's full-width strips (two colours, at least
    8 strips each, partition.strips) runs deterministically and follows the fused layout to
    round-off, in each CPU path: the kernel per step through the compute graph and launched
    directly as on GPUs give the same state (the strips of a colour run on all threads: a
    strip that wrote a partner of another strip of its colour would show as paths that
    differ); the workers (index blocks, many per colour on 12,000 particles, claimed by all
    threads) give the same state on a rerun.

    Reference: the other paths and a rerun (bitwise), the fused layout (round-off, 1e-9
    relative after 400 steps with rebuilds)."""
    from taichi_dem.beds import bed_particles, bed_scene

    runs = []
    for mode, path in (("fused", ""), ("parallel", "graph"), ("parallel", "direct"),
                       ("parallel", "workers"), ("parallel", "workers")):  # fmt: skip
        p, width = bed_particles(12_000, seed=2, small_fraction=0.3)
        s = bed_scene(width, "float64")
        s["simulation"]["mode"] = mode
        sim = Simulation(s, particles=p)
        grid = sim.model.grid
        assert (grid.tile_x == grid.nx) == (mode == "parallel")
        assert sim.structure.colours == (2 if mode == "parallel" else 4)
        if mode == "parallel":
            _run_path(sim, path, 400)
            if path == "workers":
                assert _blocks(sim) >= 30
        else:
            sim.advance(400)
        runs.append((sim.kinematics(), sim.contacts(), sim.rebuilds))
    (kf, cf, rf), *par = runs
    assert rf >= 1 and all(r[2] == rf for r in par)
    for (ka, ca, _), (kb, cb, _) in ((par[0], par[1]), (par[2], par[3])):
        assert np.array_equal(ka, kb)
        for k in ("i", "en", "es"):
            assert np.array_equal(ca[k], cb[k])
    assert cf["i"].size > 5000
    for kp, cp, _ in (par[0], par[2]):
        np.testing.assert_allclose(kp[:, :2], kf[:, :2], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(cp["en"], cf["en"], rtol=1e-6)
