"""Settled dense bidisperse beds for the benchmarks: settled with the engine, cached outside git.

    PYTHONPATH=$PWD python benchmarks/make_beds.py 1000 10000 100000 1000000
    PYTHONPATH=$PWD python benchmarks/make_beds.py 1000 --precision float32 --cache /tmp/beds

A bed is the hexagonal stack of :func:`taichi_dem.beds.bed_particles` (Table 1 materials,
radii 10 and 5 mm, 30 % small, a vessel about twice as wide as the stack is tall) released
under gravity with friction, history and rotation on (:func:`taichi_dem.beds.bed_scene`, fused
layout, one thread) and advanced until its kinetic energy (translation + rotation) is below
``KE_FRACTION`` of its potential energy ``sum m g y`` (y above the floor, J). The stack
collapses (a small particle in a site leaves a hole) and settles in 0.4-0.5 s of simulated time
at 1e3 and 1e4 particles.

Beds larger than ``TILE_BASE`` (1,000) particles are built from the settled ``TILE_BASE`` bed:
copies side by side, every other one mirrored (x -> width - x) so that neighbouring copies meet with
the same particles on both sides of the former wall, positions set at rest (the contacts start
again from the Hertz force of their overlap, tangential history from zero), then settled the
same way. A float32 bed is the float64 bed of the same size loaded into a float32 simulation
(every state array rounded, contact history kept) and settled again in float32.

Each bed is stored once in the cache folder (``$TDEM_BED_CACHE``, default
``~/.cache/taichi_dem/beds``), keyed by size, precision and ``BED_VERSION``: a checkpoint
(:mod:`taichi_dem.checkpoint`, restored exactly), a JSON file of how it was made (steps, wall
time, the KE/PE fraction reached, contacts per particle) and, for float64, the bed in the
``.npz`` format of ``benchmarks/lammps`` (same positions for the LAMMPS runner).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from taichi_dem import Simulation, checkpoint
from taichi_dem.beds import bed_particles, bed_scene
from taichi_dem.config import load_scene, scene_source
from taichi_dem.generate import ParticleArrays
from taichi_dem.runtime import init_taichi
from taichi_dem.simulation import BlowUpError

#: per precision: change when the way beds are made changes (old cache entries are then
#: ignored). float32 2: remade with local lattice frames (float32 beds of version 1, from
#: absolute float32 positions, did not settle: KE/PE 1.2e-5 and overlaps of 0.13 R at 1e4);
#: float64 2, float32 3: beds above 1,000 tiled from the settled 1,000 bed (was 100,000)
BED_VERSION = {"float64": 2, "float32": 3}
#: a bed is settled when KE < KE_FRACTION * sum m g y
KE_FRACTION = 1e-6
#: beds above this size are tiled from the settled bed of this size: every bed is then the
#: same tile (its contacts per particle the same at every size), and a bed of a million is
#: made in minutes
TILE_BASE = 1_000
#: the most particle-steps spent settling from the stack, and when re-settling (tiled, float32)
MAX_SETTLE_PARTICLE_STEPS = 3e11
MAX_RESETTLE_PARTICLE_STEPS = 3e9  # a tiled 1e6 bed: 3,000 steps (KE/PE ~2e-6 there)
#: the fewest steps of settling: the stack (0.1 s) and a re-settled bed (5 ms, a few transits
#: of a compression wave, ~1400 m/s, across a 4 m bed)
SETTLE_MIN_STEPS = 40_000
RESETTLE_MIN_STEPS = 2_000
#: a partial settling checkpoint is written this often (s), so an interrupted run resumes
PARTIAL_SECONDS = 300.0
GRAVITY = 9.81  # m/s^2, as bed_scene


def cache_dir() -> Path:
    """The bed cache folder: $TDEM_BED_CACHE, else ~/.cache/taichi_dem/beds."""
    env = os.environ.get("TDEM_BED_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "taichi_dem" / "beds"


@dataclass(frozen=True)
class BedFiles:
    """Where the bed of n particles in a precision is cached."""

    checkpoint: Path
    info: Path
    lammps: Path
    partial: Path

    @classmethod
    def of(cls, n: int, precision: str, cache: Path) -> BedFiles:
        stem = f"bed_v{BED_VERSION[precision]}_{n}_{precision}"
        return cls(
            cache / f"{stem}.npz",
            cache / f"{stem}.json",
            cache / f"bed_v{BED_VERSION['float64']}_{n}_lammps.npz",
            cache / f"{stem}.partial.npz",
        )


def upgrade(path: Path) -> None:
    """Rewrite a bed checkpoint of format 1 (the engine before the tile-colour layout) as
    format 2 in place: the same arrays, the capacity without its 'reverse' entry (the reverse
    lists are gone). Format 2 is read by taichi_dem.checkpoint (org = 0: absolute positions,
    as float64 keeps them). Checked on the 1e4 float64 bed: loaded, it has the same contacts
    and KE/PE, and 5,000 further steps keep KE/PE below 1e-6 (contacts +0.2 %)."""
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data["meta"]).decode())
    if meta.get("format") != 1:
        return
    meta["capacity"].pop("reverse", None)
    meta["format"] = 2
    data["meta"] = np.frombuffer(json.dumps(meta, default=float).encode(), dtype=np.uint8)
    checkpoint.atomic_write(path, lambda fh: np.savez(fh, **data))
    log(f"{path}: checkpoint format 1 rewritten as format 2")


def potential_energy(sim: Simulation) -> float:
    """sum m g y over the particles, J (y above the floor y = 0)."""
    y = sim.kinematics()[:, 1]
    return float((sim.model.mass * GRAVITY * y).sum())


def ke_fraction(sim: Simulation) -> float:
    """Kinetic energy (translation + rotation) over sum m g y."""
    return sim.kinetic_energy() / potential_energy(sim)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def settle(
    sim: Simulation,
    min_steps: int,
    max_particle_steps: float,
    partial: Path | None = None,
    label: str = "",
) -> dict[str, Any]:
    """Advance sim at least min_steps steps, then until KE < KE_FRACTION sum m g y at two
    checks in a row (checked every ~2e7 particle-steps), or max_particle_steps in all; returns
    steps, wall seconds, the fraction reached and its history."""
    n = sim.n
    chunk = max(20, int(2e7 / n))
    limit = sim.step_count + max(chunk, int(max_particle_steps / n))
    t0 = time.perf_counter()
    last_log = last_save = t0
    history: list[tuple[int, float]] = []
    start = sim.step_count
    below = 0  # checks in a row below the fraction
    frac = math.inf
    while (below < 2 or sim.step_count - start < min_steps) and sim.step_count < limit:
        sim.advance(min(chunk, limit - sim.step_count))
        frac = ke_fraction(sim)
        below = below + 1 if frac < KE_FRACTION else 0
        history.append((sim.step_count, frac))
        now = time.perf_counter()
        if now - last_log > 30.0:
            d = sim.diagnostics()
            log(
                f"  {label}: step {sim.step_count}, t = {sim.time:.3f} s, KE/PE = {frac:.2e}, "
                f"contacts/particle {d['contacts'] / n:.3f}, {now - t0:.0f} s"
            )
            last_log = now
        if partial is not None and now - last_save > PARTIAL_SECONDS:
            checkpoint.save(sim, partial)
            last_save = now
    return {
        "steps": sim.step_count - start,
        "seconds": time.perf_counter() - t0,
        "ke_over_pe": frac,
        "reached": below >= 2,
        "history": history[:: max(1, len(history) // 200)],
    }


def stack(n: int, precision: str) -> tuple[ParticleArrays, dict[str, Any], float]:
    """The unsettled hexagonal stack of n particles, its scene (fused layout) and width (m)."""
    p, width = bed_particles(n)
    scene = bed_scene(width, precision)
    scene["name"] = f"bed_{n}"
    scene["simulation"]["mode"] = "fused"
    return p, scene, width


def tiled(base: Simulation, copies: int) -> tuple[ParticleArrays, np.ndarray, dict, float]:
    """copies of base side by side, every other one mirrored: the initial particles (for the
    Model), the settled kinematics (n, 5) and the scene dict, and the width (m)."""
    width = float(base.scene.vessel.xmax - base.scene.vessel.xmin)
    p0 = base.particles
    k0 = base.kinematics()
    parts, kins = [], []
    for c in range(copies):
        mirror = c % 2 == 1
        x0 = width - p0.x if mirror else p0.x
        parts.append(replace(p0, x=c * width + x0))
        k = k0.copy()
        k[:, 0] = c * width + (width - k0[:, 0] if mirror else k0[:, 0])
        k[:, 2:] = 0.0  # at rest
        kins.append(k)
    p = ParticleArrays(
        *[np.concatenate([getattr(q, f.name) for q in parts]) for f in fields(ParticleArrays)]
    )
    total = copies * width
    scene = bed_scene(total, base.scene.simulation.precision)
    scene["name"] = f"bed_{p.n}"
    scene["simulation"]["mode"] = "fused"
    return p, np.concatenate(kins), scene, total


def as_precision(data: dict[str, Any], real: type) -> dict[str, Any]:
    """A saved state (Simulation.save_state) with its float arrays in another float type."""
    arrays = {k: (v.astype(real) if v.dtype.kind == "f" else v) for k, v in data["arrays"].items()}
    return {**data, "arrays": arrays}


def bed_summary(sim: Simulation) -> dict[str, Any]:
    """Contacts per particle ((pairs + walls) / N), overlap, KE fractions of a bed."""
    d = sim.diagnostics()
    ke = sim.kinetic_energy()
    r = sim.particles.radius
    e_mgr = float((sim.model.mass * GRAVITY * r).sum())
    return {
        "particles": sim.n,
        "contacts_per_particle": d["contacts"] / sim.n,
        "pair_contacts": d["pair_contacts"],
        "wall_contacts": d["wall_contacts"],
        "max_overlap_ratio": d["max_overlap_ratio"],
        "ke_over_pe": ke / potential_energy(sim),
        "ke_over_sum_mgr": ke / e_mgr,
        "height_m": float((sim.kinematics()[:, 1] + r).max()),
        "width_m": float(sim.scene.vessel.xmax - sim.scene.vessel.xmin),
    }


def lammps_bed(sim: Simulation, steps: int) -> dict[str, Any]:
    """The bed in the .npz format of benchmarks/lammps (README there), SI units."""
    s = sim.scene
    pm, wm = s.materials["particle"], s.materials["wall"]
    k = sim.kinematics()
    info = bed_summary(sim)
    return {
        "x": k[:, 0],
        "y": k[:, 1],
        "radius": sim.particles.radius.astype(np.float64),
        "width": info["width_m"],
        "E_particle": pm.youngs_modulus,
        "nu_particle": pm.poisson_ratio,
        "density_particle": pm.density,
        "E_wall": wm.youngs_modulus,
        "nu_wall": wm.poisson_ratio,
        "density_wall": wm.density,
        "mu_pp": s.friction["particle/particle"],
        "mu_pw": s.friction["particle/wall"],
        "dt": s.simulation.dt,
        "gravity": -GRAVITY,
        "engine_contacts_per_particle": info["contacts_per_particle"],
        "engine_ke_ratio": info["ke_over_sum_mgr"],
        "engine_ke_over_pe": info["ke_over_pe"],
        "settle_steps": steps,
    }


def _save(sim: Simulation, files: BedFiles, info: dict[str, Any]) -> dict[str, Any]:
    files.checkpoint.parent.mkdir(parents=True, exist_ok=True)
    checkpoint.save(sim, files.checkpoint)
    info = {
        **info,
        **bed_summary(sim),
        "version": BED_VERSION[sim.scene.simulation.precision],
        "ke_fraction": KE_FRACTION,
    }
    if sim.scene.simulation.precision == "float64":
        np.savez(files.lammps, **lammps_bed(sim, info["total_steps"]))
        info["lammps_bed"] = str(files.lammps)
    files.info.write_text(json.dumps(info, indent=1, default=float))
    if files.partial.exists():
        files.partial.unlink()
    log(
        f"bed {sim.n} {sim.scene.simulation.precision}: KE/PE {info['ke_over_pe']:.2e}, "
        f"contacts/particle {info['contacts_per_particle']:.3f}, {info['total_steps']} steps, "
        f"{info['settle_seconds']:.0f} s -> {files.checkpoint}"
    )
    return info


def make_bed(n: int, precision: str = "float64", cache: Path | None = None) -> dict[str, Any]:
    """The info of the cached bed of n particles, making it (and the beds it is made from)
    when missing. A bed that blew up is recorded as such ('status': 'blew up')."""
    cache = cache or cache_dir()
    files = BedFiles.of(n, precision, cache)
    if files.info.exists() and (files.checkpoint.exists() or "error" in _info(files)):
        return _info(files)
    if n < 2:
        raise ValueError(f"bed size {n}: need at least 2 particles")
    if n > TILE_BASE and n % TILE_BASE:
        raise ValueError(f"bed size {n}: above {TILE_BASE} it must be a multiple of {TILE_BASE}")
    parent: dict[str, Any] | None = None
    if precision == "float32":
        parent = make_bed(n, "float64", cache)
        if "error" in parent:
            return parent
    elif n > TILE_BASE:
        parent = make_bed(TILE_BASE, "float64", cache)
    init_taichi("cpu", precision, 1)
    t0 = time.perf_counter()
    label = f"bed {n} {precision}"
    resumed = 0  # steps done before this process (a resumed partial settling)
    try:
        if precision == "float32":
            src = load_bed(n, "float64", cache=cache, threads=1)
            data = src.save_state()
            scene = scene_source(src.scene)
            scene["simulation"]["precision"] = "float32"
            particles = src.particles
            kin = src.kinematics()
            del src
            init_taichi("cpu", "float32", 1)
            sim = Simulation(scene, particles=particles, threads=1)
            sim.load_state(as_precision(data, np.float32))
            # float32 keeps positions in local lattice frames: split the float64 positions
            sim.set_state(x=kin[:, 0], y=kin[:, 1], vx=kin[:, 2], vy=kin[:, 3], omega=kin[:, 4])
            how = (
                "float64 bed of the same size in float32 (positions split into lattice point + "
                "float32 offset, velocities and contact history rounded), settled in float32"
            )
            res = settle(sim, RESETTLE_MIN_STEPS, MAX_RESETTLE_PARTICLE_STEPS, label=label)
        elif n > TILE_BASE:
            base = load_bed(TILE_BASE, "float64", cache=cache, threads=1)
            copies = n // TILE_BASE
            p, kin, scene, _ = tiled(base, copies)
            del base
            sim = Simulation(scene, particles=p, threads=1)
            sim.set_state(x=kin[:, 0], y=kin[:, 1], vx=kin[:, 2], vy=kin[:, 3], omega=kin[:, 4])
            how = (
                f"{copies} copies of the settled {TILE_BASE} bed side by side (every other "
                "mirrored), set at rest, settled"
            )
            res = settle(sim, RESETTLE_MIN_STEPS, MAX_RESETTLE_PARTICLE_STEPS, label=label)
        else:
            if files.partial.exists():
                upgrade(files.partial)
                sim = checkpoint.restore(files.partial, threads=1)
                resumed = sim.step_count
                log(f"{label}: resuming from {files.partial} at step {resumed}")
            else:
                p, scene, _ = stack(n, precision)
                sim = Simulation(scene, particles=p, threads=1)
            how = "hexagonal stack of taichi_dem.beds.bed_particles released and settled"
            res = settle(sim, SETTLE_MIN_STEPS, MAX_SETTLE_PARTICLE_STEPS, files.partial, label)
    except BlowUpError as exc:
        info = {"error": f"blew up while settling: {exc}", "particles": n, "precision": precision}
        files.info.parent.mkdir(parents=True, exist_ok=True)
        files.info.write_text(json.dumps(info, indent=1))
        log(f"{label}: {info['error']}")
        return info
    parent_steps = parent["total_steps"] if parent else 0
    info = {
        "precision": precision,
        "how": how,
        "settle_steps": resumed + res["steps"],
        "total_steps": parent_steps + resumed + res["steps"],
        "resumed_from_step": resumed,
        # wall time of this process (a resumed settling's earlier part is not counted)
        "settle_seconds": time.perf_counter() - t0,
        "reached": res["reached"],
        "history": res["history"],
        "parent": str(BedFiles.of(parent["particles"], "float64", cache).checkpoint)
        if parent
        else None,
    }
    return _save(sim, files, info)


def cached_bed(n: int, precision: str, cache: Path | None = None, make: bool = True) -> dict:
    """The info of the cached bed (made when missing and make is true); a bed not in the
    cache and not made is an 'error' entry naming the command that makes it."""
    files = BedFiles.of(n, precision, cache or cache_dir())
    if make or files.info.exists():
        return make_bed(n, precision, cache)
    return {
        "particles": n,
        "precision": precision,
        "error": f"not cached (make_beds.py {n} --precision {precision})",
    }


def _info(files: BedFiles) -> dict[str, Any]:
    return json.loads(files.info.read_text())


def load_bed(
    n: int,
    precision: str,
    mode: str = "fused",
    threads: int | None = 1,
    cache: Path | None = None,
    arch: str = "cpu",
) -> Simulation:
    """A Simulation holding the cached settled bed (exactly as saved), in the given layout,
    on arch ('cpu', 'cuda', ...)."""
    files = BedFiles.of(n, precision, cache or cache_dir())
    if not files.checkpoint.exists():
        raise FileNotFoundError(
            f"{files.checkpoint}: no such bed; make it with benchmarks/make_beds.py {n} "
            f"--precision {precision}"
        )
    upgrade(files.checkpoint)
    meta, state, particles = checkpoint.read(files.checkpoint)
    scene = load_scene(meta["scene"], [f"simulation.mode={mode}"])
    init_taichi(arch, precision, threads)
    sim = Simulation(scene, particles=particles, arch=arch, threads=threads)
    checkpoint.load_into(sim, meta, state)
    return sim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sizes", type=int, nargs="+", help="bed sizes (particles)")
    ap.add_argument("--precision", nargs="+", default=["float64"], choices=["float64", "float32"])
    ap.add_argument("--cache", type=Path, default=None, help=f"cache folder ({cache_dir()})")
    a = ap.parse_args()
    for n in a.sizes:
        for prec in a.precision:
            info = make_bed(n, prec, a.cache)
            if "error" in info:
                print(f"{n} {prec}: {info['error']}")
            else:
                print(
                    f"{n} {prec}: KE/PE {info['ke_over_pe']:.2e} (target {KE_FRACTION:g}), "
                    f"contacts/particle {info['contacts_per_particle']:.3f}, "
                    f"{info['total_steps']} steps, made in {info['settle_seconds']:.0f} s"
                )


if __name__ == "__main__":
    main()
