"""Restart with contact history: checkpoints, --resume, and the guard's full-state restore."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import FLOOR, scene

from taichi_dem import BlowUpError, Simulation, checkpoint, load_scene
from taichi_dem.cli import main
from taichi_dem.runtime import init_taichi

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "configs" / "packing.yaml"


def _bed(precision: str, mode: str) -> Simulation:
    """A bidisperse hexagonal bed whose small particles drop into their hollows: contacts
    with history from the first step and table rebuilds as it settles."""
    from taichi_dem.beds import bed_particles, bed_scene

    p, width = bed_particles(300, seed=5, small_fraction=0.4)
    s = bed_scene(width, precision)
    s["simulation"]["mode"] = mode
    s["contact"] = {"skin": 0.02}  # rebuild after 0.1 mm of motion: several per run
    return Simulation(s, particles=p)


@pytest.mark.parametrize("precision", ["float64", pytest.param("float32", marks=pytest.mark.slow)])
@pytest.mark.parametrize("mode", ["fused", pytest.param("parallel", marks=pytest.mark.slow)])
def test_checkpoint_resume_is_bit_identical(tmp_path, precision, mode):
    """A run of 2N steps and a run of N steps, checkpoint, a new Simulation from the
    checkpoint, N steps give bit-identical positions, velocities, contacts and contact
    history (e_n, e_s) on a settling bed (N = 4,000 steps, table rebuilds in both halves), in
    float32 and float64, fused and parallel.

    Reference: the uninterrupted run (the engine is deterministic in both layouts)."""
    init_taichi("cpu", precision)
    straight = _bed(precision, mode)
    straight.advance(8_000)
    first = _bed(precision, mode)
    first.advance(4_000)
    path = checkpoint.save(first, tmp_path / "ck.npz")
    rebuilds_half = first.rebuilds
    resumed = checkpoint.restore(path, scene=None)
    assert resumed.step_count == 4_000
    resumed.advance(4_000)
    ka, kb = straight.kinematics(), resumed.kinematics()
    a, b = straight.contacts(), resumed.contacts()
    rebuilds = (straight.rebuilds, resumed.rebuilds)
    init_taichi("cpu", "float64")  # the session's runtime (invalidates the arrays above)
    assert rebuilds[0] == rebuilds[1] > rebuilds_half >= 2
    assert np.array_equal(ka, kb)
    assert a["i"].size > 100
    for k in ("i", "j", "en", "es"):
        assert np.array_equal(a[k], b[k])


@pytest.mark.parametrize("fmt", [4, 5, 6])
@pytest.mark.slow
def test_older_checkpoint_formats_resume_bit_identically(tmp_path, fmt):
    """Checkpoints of formats 4-6 still resume bit-identically in a parallel run. All three
    order their contact tables by particle (slot (layer n + i) cap + k), which reading
    reorders by slot; 4 and 5 keep the force sums in their own array ``acc`` next to a
    five-component ``kin``, which reading joins; 4 also has 12 control flags (before
    F_STEP_STATUS), padded on reading (the parallel steps report through the new slot). The
    file is this version's checkpoint rewritten in the older format (tables reordered, kin
    split for 4-5, the 13th flag dropped for 4, meta format).

    Reference: the uninterrupted run of 2N steps (N = 1,000)."""
    init_taichi("cpu", "float64")
    straight = _bed("float64", "parallel")
    straight.advance(2_000)
    first = _bed("float64", "parallel")
    first.advance(1_000)
    path = checkpoint.save(first, tmp_path / "ck.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(bytes(arrays["meta"]).decode())
    meta["format"] = fmt
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    assert len(arrays["state__flags"]) == 13 and arrays["state__kin"].shape[1] == 8
    if fmt == 4:
        arrays["state__flags"] = arrays["state__flags"][:12]
    if fmt <= 5:
        arrays["state__acc"] = arrays["state__kin"][:, 5:].copy()
        arrays["state__kin"] = arrays["state__kin"][:, :5].copy()
    n = len(arrays["state__kin"])
    for k, c in (("nb", "pairs"), ("nbh", "pairs"), ("wl", "walls"), ("wlh", "walls")):
        flat = arrays[f"state__{k}"]
        cap = meta["capacity"][c]
        by_slot = flat.reshape((2, cap, n) + flat.shape[1:])
        arrays[f"state__{k}"] = np.swapaxes(by_slot, 1, 2).reshape(flat.shape).copy()
    old = tmp_path / f"ck{fmt}.npz"
    np.savez(old, **arrays)
    resumed = checkpoint.restore(old, scene=None)
    resumed.advance(1_000)
    assert np.array_equal(straight.kinematics(), resumed.kinematics())
    a, b = straight.contacts(), resumed.contacts()
    for k in ("i", "j", "en", "es"):
        assert np.array_equal(a[k], b[k])


@pytest.mark.slow
def test_cli_resume_continues_a_run_to_the_same_final_state(tmp_path):
    """The CLI path: a run writing a checkpoint every 20,000 steps completes 60,000 steps;
    a copy of its folder cut back to the checkpoint at 40,000 (later files removed, as after
    a crash) is continued with --resume and writes a state_final.npz equal to the bit, and a
    timeseries.csv with the same rows.

    Reference: the uninterrupted run's outputs."""
    over = [
        "--set",
        "simulation.end_time=null",
        "--set",
        "simulation.steps=60000",
        "--set",
        "output.checkpoint_every=20000",
        "--set",
        "output.frames=3",
        "--set",
        "output.video=false",
        "--set",
        "output.fps=null",
        "--set",
        "output.timeseries_samples=30",
    ]
    a = tmp_path / "a"
    assert main([str(PACKING), *over, "--out", str(a), "--quiet"]) == 0
    cut = tmp_path / "cut"
    shutil.copytree(a, cut)
    for f in ("state_final.npz", "summary.json"):
        (cut / f).unlink()
    ck = sorted((cut / "checkpoints").glob("*.npz"))
    assert [int(p.stem.split("_")[1]) for p in ck] == [40000, 60000]
    ck[-1].unlink()
    assert main([str(PACKING), *over, "--resume", str(cut), "--quiet"]) == 0
    sa, sb = np.load(a / "state_final.npz"), np.load(cut / "state_final.npz")
    for k in ("x", "y", "vx", "vy", "omega", "contacts", "step"):
        assert np.array_equal(sa[k], sb[k]), k
    assert (a / "timeseries.csv").read_text() == (cut / "timeseries.csv").read_text()
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["resumed_from_step"] == 40000
    assert len(list((cut / "frames").glob("*.png"))) == 4


def test_resume_refuses_another_scene(tmp_path):
    """--resume with a scene that differs from the checkpoint's in a physics key (here a
    friction coefficient) is refused, naming the key; the run length may differ (issue 26)."""
    sim = Simulation(PACKING, overrides=["simulation.end_time=0.01", "friction.particle/wall=0.2"])
    sim.advance(10)
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    checkpoint.save(sim, out / "checkpoints" / "checkpoint_000000000010.npz")
    with pytest.raises(
        Exception, match="differs from the one of checkpoint .* at friction.particle/wall;"
    ):
        checkpoint.restore(checkpoint.latest(out), scene=str(PACKING))
    longer = load_scene(PACKING, ["simulation.end_time=0.02", "friction.particle/wall=0.2"])
    assert checkpoint.restore(checkpoint.latest(out), scene=longer).step_count == 10


@pytest.mark.slow
def test_blowup_restores_the_full_state_of_the_step_before(tmp_path):
    """A stack of three spheres on a floor (pair and wall contacts with tangential history)
    at an unstable dt blows up at some step s; after the BlowUpError the whole state (every
    State array: positions, velocities, both table layers with active flags and history,
    flags) equals that of a fresh run advanced s steps, to the bit.

    Reference: the deterministic rerun to the step before the failing one."""
    r = 0.005
    items = [
        {"x": -r * 1.05, "y": r, "radius": r},
        {"x": r * 1.05, "y": r, "radius": r},
        {"x": 0.0, "y": r + 2 * r * np.sqrt(1 - 1.05**2 / 4) + 1e-5, "radius": r},
    ]
    s = scene(
        items,
        2e-6,
        1,
        walls=[FLOOR],
        forces={"gravity": [0.0, -9.81]},
        contact={"normal": "linear", "linear_stiffness": 1e6, "damping": "none"},
    )
    lim = Simulation(s).limit.dt_limit
    s["simulation"].update({"dt": 2.2 * lim, "allow_unstable_dt": True})
    sim = Simulation(s)
    with pytest.raises(BlowUpError) as info:
        sim.advance(100_000)
    step = info.value.step
    assert step > 10
    fresh = Simulation(s)
    fresh.advance(step)
    a, b = sim.save_state(), fresh.save_state()
    assert a["step"] == b["step"] == step
    assert np.any(a["arrays"]["nbh"] != 0)
    for k, v in a["arrays"].items():
        assert np.array_equal(v, b["arrays"][k]), k
