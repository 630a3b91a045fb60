"""Checkpoints: the whole state of a simulation in one file, and restart from it.

A checkpoint (``.npz``) holds every State array exactly as the kernels left it (positions,
velocities, contact tables with active flags and history, wall history, first contacts,
control flags), the table capacities, the step and rebuild counts, the particles of the
Model (so a restart does not depend on regenerating them), the state of the random generator
that made them, and the resolved scene (JSON). Restarting from it and stepping N more steps
gives the same result to the bit as never having stopped.

Files are written to a temporary name in the same folder, flushed and renamed, so a
checkpoint on disk is always complete: a run killed while writing keeps its previous one.
A file damaged on disk later (truncated, emptied, bits changed: the zip CRC of every array is
checked) is named with what is wrong (:class:`CheckpointError`); :func:`resume_point` then
falls back to the newest intact checkpoint. Nothing is ever unpickled.

A resumed run may change the run length (``simulation.end_time``, ``simulation.steps``,
``forces.electrostatic.periods``) and the outputs (``output.*``): :data:`RESUMABLE`; any other
difference from the checkpoint's scene is refused, naming the key.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import zipfile
import zlib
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
#: scene keys a resumed run may change (key paths, or prefixes ending in '.')
RESUMABLE = ("simulation.end_time", "simulation.steps", "forces.electrostatic.periods", "output.")
#: suffix a damaged checkpoint is renamed to when a resume falls back past it
DAMAGED = ".damaged"


class CheckpointError(SceneError):
    """A checkpoint file cannot be read: one line naming it and what is wrong."""

    def __init__(self, path: Path, why: str, text: str | None = None) -> None:
        self.file = Path(path)
        self.why = why
        super().__init__("--resume", text or f"{str(path)!r} is not a readable checkpoint: {why}")


def _why(path: Path, exc: BaseException) -> str:
    """What is wrong with a checkpoint file, in words (from the error reading it raised)."""
    try:
        size = path.stat().st_size
    except OSError:
        size = -1
    text = str(exc)
    if size == 0:
        return "the file is empty (0 bytes)"
    if isinstance(exc, zipfile.BadZipFile) and "CRC" in text:
        return f"damaged on disk ({text.replace('Bad CRC-32', 'CRC-32 mismatch')})"
    if isinstance(exc, zipfile.BadZipFile | EOFError):
        return f"truncated or not a checkpoint ({size} bytes: {text or type(exc).__name__})"
    if isinstance(exc, ValueError) and "pickle" in text:
        try:
            with path.open("rb") as fh:
                zipped = fh.read(4) == b"PK\x03\x04"
        except OSError:
            zipped = False
        if not zipped:
            return (
                f"not a checkpoint: neither a zip archive nor an .npy array ({size} bytes; "
                "never loaded as a pickle)"
            )
        return (
            "it holds pickled Python objects, which a checkpoint never does (not a taichi_dem "
            "checkpoint; never loaded)"
        )
    if isinstance(exc, KeyError):
        return f"incomplete: it has no {text} entry (not a taichi_dem checkpoint)"
    if isinstance(exc, zlib.error):
        return f"damaged on disk (compressed data: {text})"
    if isinstance(exc, UnicodeDecodeError | json.JSONDecodeError):
        return "damaged: its meta entry is not valid JSON"
    if isinstance(exc, OSError):
        return exc.strerror or text
    return f"damaged ({type(exc).__name__}: {text})"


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
    """(meta, state arrays, particles) of a checkpoint file; CheckpointError if it cannot be
    read (every array is read in full, so the zip CRC of each is checked)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            state = {k[len("state__") :]: z[k] for k in z.files if k.startswith("state__")}
            parts = {k[len("particles__") :]: z[k] for k in z.files if k.startswith("particles__")}
        if not isinstance(meta, dict):
            raise KeyError("'meta' mapping")
        missing = [f.name for f in dataclasses.fields(ParticleArrays) if f.name not in parts]
        if missing:
            raise KeyError(f"'particles__{missing[0]}'")
    except Exception as exc:  # anything a damaged file raises: named, never unpickled
        raise CheckpointError(path, _why(path, exc)) from None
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


def candidates(folder: str | Path) -> list[Path]:
    """The checkpoints in folder/checkpoints, highest step first."""
    d = Path(folder) / "checkpoints"
    if not d.is_dir():
        return []
    found = [(int(m.group(1)), f) for f in d.iterdir() if (m := PATTERN.match(f.name))]
    return [f for _, f in sorted(found, reverse=True)]


def latest(folder: str | Path) -> Path | None:
    """The checkpoint of the highest step in folder/checkpoints (None when there is none)."""
    found = candidates(folder)
    return found[0] if found else None


Contents = tuple[dict[str, Any], dict[str, np.ndarray], ParticleArrays]


def resume_point(folder: str | Path) -> tuple[Path, Contents, list[CheckpointError]]:
    """The newest checkpoint of folder that can be read, what it holds (:func:`read`), and
    the errors of the newer ones that cannot. Raises CheckpointError naming every file when
    none can be read, SceneError when there is none."""
    errors: list[CheckpointError] = []
    for path in candidates(folder):
        try:
            contents = read(path)
        except CheckpointError as exc:
            errors.append(exc)
            continue
        return path, contents, errors
    if not errors:
        raise SceneError("--resume", f"{str(folder)!r}: no checkpoint in {folder}/checkpoints")
    listing = "; ".join(f"{e.file.name}: {e.why}" for e in errors)
    raise CheckpointError(
        Path(folder) / "checkpoints",
        listing,
        f"{str(folder)!r}: none of its {len(errors)} checkpoints can be read ({listing}); "
        "rerun the scene",
    )


def set_aside(errors: list[CheckpointError]) -> list[Path]:
    """Rename damaged checkpoints to <name>.damaged (kept, but no longer restart points, so a
    resumed run never keeps one instead of an intact checkpoint); the new paths."""
    moved = []
    for e in errors:
        target = e.file.with_name(e.file.name + DAMAGED)
        try:
            os.replace(e.file, target)
            moved.append(target)
        except OSError:
            pass
    return moved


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


def resumable(key: str) -> bool:
    """Whether a resumed run may change this scene key (:data:`RESUMABLE`)."""
    return any(key == k or (k.endswith(".") and key.startswith(k)) for k in RESUMABLE)


def _length_key(scene: Any) -> str:
    """The key that sets the run length of a scene."""
    es = scene.forces.electrostatic
    if es is not None and es.periods is not None:
        return "forces.electrostatic.periods"
    return "simulation.steps" if scene.simulation.steps is not None else "simulation.end_time"


def restore(
    path: str | Path,
    scene: Any = None,
    arch: str = "cpu",
    threads: int | None = None,
) -> Any:
    """A Simulation continuing from a checkpoint. scene: the scene the caller expects (a
    SceneConfig, path or dict): it may differ from the checkpoint's in the run length and the
    outputs (:data:`RESUMABLE`), and the Simulation runs it; any other difference is refused,
    naming the keys, and so is a run length ending before the checkpoint's step. None: the
    checkpoint's own scene (the Simulation may then be advanced past its end)."""
    return restore_run(path, scene, arch, threads)[0]


def restore_run(
    path: str | Path,
    scene: Any = None,
    arch: str = "cpu",
    threads: int | None = None,
    contents: Contents | None = None,
) -> tuple[Any, dict[str, Any]]:
    """:func:`restore`, and where the run came from: ``{"scene": the checkpoint's raw scene,
    "step": its step, "path": the file}`` (a resumed run maps its earlier outputs with it).
    contents: the file's :func:`read`, where the caller has it."""
    from .simulation import Simulation

    meta, state, particles = contents if contents is not None else read(path)
    stored = meta["scene"]
    run_scene = load_scene(stored)
    if scene is not None:
        given = scene if not isinstance(scene, (str, Path, dict)) else load_scene(scene)
        diff = [k for k in scene_differences(scene_source(given), stored) if not resumable(k)]
        if diff:
            shown = ", ".join(diff[:5]) + (" ..." if len(diff) > 5 else "")
            raise SceneError(
                "--resume",
                f"the scene differs from the one of checkpoint {str(path)!r} at {shown}; "
                "resume with the same scene and overrides (only the run length and output.* "
                "may change) or start a new run",
            )
        run_scene = given
    step = int(meta["step"])
    end = run_scene.simulation.n_steps
    if scene is not None and end < step:
        dt = run_scene.simulation.dt
        raise SceneError(
            _length_key(run_scene),
            f"the run ends at step {end} (t = {end * dt:.6g} s), before checkpoint "
            f"{str(path)!r} at step {step} (t = {step * dt:.6g} s); valid: a run length of at "
            f"least {step} steps",
        )
    sim = Simulation(run_scene, arch=arch, threads=threads, particles=particles)
    try:
        load_into(sim, meta, state)
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        raise CheckpointError(
            Path(path), f"its arrays do not fit its own scene ({type(exc).__name__}: {exc})"
        ) from None
    sim.rng_state = meta["rng_state"]
    return sim, {"scene": stored, "step": step, "path": Path(path)}
