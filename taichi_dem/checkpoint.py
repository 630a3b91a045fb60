"""Checkpoints: the whole state of a simulation in one file, and restart from it.

A checkpoint (``.npz``) holds every State array exactly as the kernels left it (positions,
velocities, contact tables with active flags and history, wall history, first contacts,
control flags), the table capacities, the step and rebuild counts, the particles of the
Model (so a restart does not depend on regenerating them), the state of the random generator
that made them, and the resolved scene (JSON). Restarting from it and stepping N more steps
gives the same result to the bit as never having stopped.

Files are written to a temporary name in the same folder, flushed and renamed, so a
checkpoint on disk is always complete: a run killed while writing keeps its previous one.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from . import flags as P
from . import tables
from .config import SceneError, load_scene, scene_source
from .generate import ParticleArrays

FORMAT = 7  # 3: float32 positions in local frames (org + kin); 4: + fcache, 12 flags; 5: 13;
#: 6: the force sums in kin (8 components) instead of a separate acc; 7: slot-major tables
#: formats read: 2-7. On reading, 2 gets org 0 (absolute positions), 2-3 a stale field cache,
#: 2-4 their flags padded, 2-5 kin and acc joined, 2-6 their tables reordered
READABLE = (2, 3, 4, 5, 6, 7)
PATTERN = re.compile(r"checkpoint_(\d+)\.npz$")


def atomic_write(path: Path, write: Any) -> None:
    """Call write(file object) on a temporary file next to path, fsync, then rename to path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def save(sim: Any, path: str | Path) -> Path:
    """Write a checkpoint of sim to path (atomic); returns the path."""
    path = Path(path)
    data = sim.save_state()
    meta = {
        "format": FORMAT,
        "scene": scene_source(sim.scene),
        "structure": repr(sim.structure),
        "capacity": data["capacity"],
        "step": data["step"],
        "rebuilds": data["rebuilds"],
        "growths": data["growths"],
        "time_s": sim.time,
        "rng_state": sim.rng_state,
    }
    arrays = {f"state__{k}": v for k, v in data["arrays"].items()}
    p = sim.particles
    for f in dataclasses.fields(ParticleArrays):
        arrays[f"particles__{f.name}"] = getattr(p, f.name)
    arrays["meta"] = np.frombuffer(json.dumps(meta, default=float).encode(), dtype=np.uint8)

    def write(fh: Any) -> None:
        np.savez(fh, **arrays)

    atomic_write(path, write)
    return path


def read(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray], ParticleArrays]:
    """(meta, state arrays, particles) of a checkpoint file; SceneError if unreadable."""
    path = Path(path)
    try:
        with np.load(path) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            state = {k[len("state__") :]: z[k] for k in z.files if k.startswith("state__")}
            parts = {k[len("particles__") :]: z[k] for k in z.files if k.startswith("particles__")}
    except (OSError, ValueError, KeyError) as exc:
        raise SceneError("--resume", f"{str(path)!r} is not a readable checkpoint: {exc}") from None
    if meta.get("format") not in READABLE:
        raise SceneError(
            "--resume",
            f"{str(path)!r}: checkpoint format {meta.get('format')}; this version reads "
            f"formats {', '.join(map(str, READABLE))} (rerun the scene to write one)",
        )
    if "acc" in state and "kin" in state:
        # formats 2-5: kin (x, y, vx, vy, omega) and acc (fx, fy, torque) as two arrays
        state["kin"] = np.concatenate([state["kin"], state.pop("acc")], axis=1)
    if meta["format"] < 7 and "nb" in state:
        # formats 2-6: particle-major tables, slot (layer n + i) cap + k
        cap = meta["capacity"]
        n = len(state["nbc"]) // 2
        for k, c in (("nb", "pairs"), ("nbh", "pairs"), ("wl", "walls"), ("wlh", "walls")):
            if k in state:
                state[k] = tables.slot_major(state[k], n, int(cap[c]))
    if "org" not in state and "kin" in state:
        # format 2: positions absolute, i.e. every particle in the frame at lattice point 0
        state["org"] = np.zeros((len(state["kin"]), 2), dtype=np.int32)
    if "flags" in state and len(state["flags"]) < P.N_FLAGS:
        # formats 2-3: 10 flags, 4: 12 (no F_STEP_STATUS, which the host reads only after a
        # step wrote it); the new slots start at 0
        flags = np.zeros(P.N_FLAGS, np.int32)
        flags[: len(state["flags"])] = state["flags"]
        if meta["format"] < 4:
            flags[P.F_FIELD_STALE] = 1  # no field cache: the next step evaluates the fields
        state["flags"] = flags
    particles = ParticleArrays(
        **{f.name: parts[f.name] for f in dataclasses.fields(ParticleArrays)}
    )
    return meta, state, particles


def load_into(sim: Any, meta: dict[str, Any], state: dict[str, np.ndarray]) -> None:
    """Put a checkpoint's State (from :func:`read`) into a Simulation of its scene."""
    if "fcache" not in state:  # before format 4: read() marked the field stale
        state = {**state, "fcache": np.zeros_like(sim.st.fcache.to_numpy())}
    sim.load_state(
        {
            "arrays": state,
            "capacity": meta["capacity"],
            "step": meta["step"],
            "rebuilds": meta["rebuilds"],
            "growths": meta["growths"],
        }
    )


def latest(folder: str | Path) -> Path | None:
    """The checkpoint of the highest step in folder/checkpoints (None when there is none)."""
    d = Path(folder) / "checkpoints"
    if not d.is_dir():
        return None
    found = [(int(m.group(1)), f) for f in d.iterdir() if (m := PATTERN.match(f.name))]
    return max(found)[1] if found else None


def scene_differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Key paths where two raw scene mappings differ (base_dir ignored)."""
    out: list[str] = []
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k == "base_dir" and not prefix:
                continue
            out += scene_differences(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            out += scene_differences(x, y, f"{prefix}{i}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def restore(
    path: str | Path,
    scene: Any = None,
    arch: str = "cpu",
    threads: int | None = None,
) -> Any:
    """A Simulation continuing from a checkpoint. scene: the scene the caller expects (a
    SceneConfig, path or dict); refused, naming the differing keys, when it is not the
    checkpoint's. None: the checkpoint's own scene."""
    from .simulation import Simulation

    meta, state, particles = read(path)
    stored = meta["scene"]
    if scene is not None:
        given = scene if not isinstance(scene, (str, Path, dict)) else load_scene(scene)
        diff = scene_differences(scene_source(given), stored)
        if diff:
            shown = ", ".join(diff[:5]) + (" ..." if len(diff) > 5 else "")
            raise SceneError(
                "--resume",
                f"the scene differs from the one of checkpoint {str(path)!r} at {shown}; "
                "resume with the same scene and overrides (or start a new run)",
            )
    sim = Simulation(load_scene(stored), arch=arch, threads=threads, particles=particles)
    load_into(sim, meta, state)
    sim.rng_state = meta["rng_state"]
    return sim
