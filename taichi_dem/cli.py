"""Command line: ``python -m taichi_dem SCENE.yaml [--set key=value ...] [--arch cpu|gpu] ...``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from .config import SceneError, load_scene, schema_json, schema_markdown
from .output_folder import FolderError


def _thread_count(text: str) -> int:
    """--threads value: a whole number >= 1 (Taichi crashes with SIGFPE on 0)."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        cores = os.cpu_count() or 1
        raise argparse.ArgumentTypeError(
            f"got {text!r}; valid: a whole number of CPU threads, 1 or more (this machine has "
            f"{cores} cores)"
        )
    return n


EXIT_CODES = """exit codes:
  0    completed
  1    internal error (a bug: rerun with --debug for the traceback and report it)
  2    bad input: scene file, --set value, command-line option, output folder
  3    numerical failure: the blow-up guard stopped the run (NaN/inf, a particle moving
       more than its radius in one step, or passing through a wall), or particles left
       the region the physics holds in (the domain, the development gap; the guard stops
       on them as LAMMPS stops on lost atoms)
  4    resources: a contact table would exceed contact.max_capacity, or the scene needs
       more memory than the machine has
  5    output failure: writing an output failed (disk full, permissions)
  129  interrupted by SIGHUP (the terminal or ssh session closed)
  130  interrupted by SIGINT (Ctrl-C)
  143  interrupted by SIGTERM (batch schedulers, timeout); after any of the three, the
       outputs, a checkpoint and state_last_good.npz are written and --resume continues
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m taichi_dem",
        description="Run a taichi_dem scene and write frames, video, state and summary.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", nargs="?", help="scene YAML file (e.g. configs/toner.yaml)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene value, e.g. --set simulation.dt=1e-6 (repeatable)",
    )
    p.add_argument(
        "--arch", default="cpu", help="Taichi backend: cpu (default), gpu, cuda, vulkan, metal"
    )
    p.add_argument(
        "--threads", type=_thread_count, default=None, help="CPU threads, 1 or more (default: all)"
    )
    p.add_argument("--out", default=None, help="output folder (default renders/<scene>)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="reuse a non-empty output folder, removing only what a run writes there",
    )
    p.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="continue the run in output folder DIR from its last checkpoint",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--gui", action="store_true", help="show the run live in a Taichi window")
    p.add_argument(
        "--check",
        action="store_true",
        help="validate the scene, print its stability limit and memory estimate, and exit",
    )
    p.add_argument(
        "--schema",
        nargs="?",
        const="markdown",
        choices=["markdown", "json"],
        metavar="{markdown,json}",
        help="print the scene key reference (markdown, the default) or the JSON Schema of "
        "scene files (json: for editors, docs/user-guide/scene.schema.json) and exit",
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    return p


def _fail(code: int, text: str) -> int:
    print(f"error: {text}", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    t0 = time.perf_counter()
    args = build_parser().parse_args(argv)
    try:
        return _main(args, t0)
    except BaseException as exc:  # one line per error unless --debug
        if args.debug:
            raise
        return _error_code(exc)


def _error_code(exc: BaseException) -> int:
    from .operations import LostParticlesError, OutputError
    from .resources import ResourceError
    from .runner import Interrupted

    sim_mod = sys.modules.get("taichi_dem.simulation")
    ck_mod = sys.modules.get("taichi_dem.checkpoint")
    if ck_mod is not None and isinstance(exc, ck_mod.CheckpointError):
        return _fail(2, str(exc))
    if isinstance(exc, SceneError):
        print(f"scene error: {exc}", file=sys.stderr)
        return 2
    if isinstance(exc, FolderError):
        return _fail(2, str(exc))
    if isinstance(exc, Interrupted):
        print(f"interrupted ({exc}): outputs written; --resume continues", file=sys.stderr)
        return 128 + int(exc.signum)
    if isinstance(exc, KeyboardInterrupt):
        print("interrupted (SIGINT)", file=sys.stderr)
        return 130
    if isinstance(exc, OutputError):
        return _fail(5, str(exc))
    if isinstance(exc, LostParticlesError):
        return _fail(3, str(exc))
    if isinstance(exc, ResourceError):
        return _fail(4, str(exc))
    if sim_mod is not None and isinstance(exc, sim_mod.CapacityError):
        return _fail(4, str(exc))
    if sim_mod is not None and isinstance(exc, sim_mod.BlowUpError):
        return _fail(3, str(exc))
    if isinstance(exc, ValueError):
        return _fail(2, str(exc))
    if isinstance(exc, MemoryError):
        return _fail(4, "out of memory; reduce the scene (particle count, image_width)")
    if isinstance(exc, OSError):
        where = f" ({exc.filename})" if exc.filename else ""
        return _fail(5 if exc.errno else 1, f"{exc.strerror or exc}{where}")
    return _fail(1, f"internal error: {type(exc).__name__}: {exc} (rerun with --debug)")


def _output_folder(args: argparse.Namespace, scene: Any) -> tuple[Path, str, str | None]:
    """The output folder, how it was given (for messages), and the scene name when it is the
    scene's default folder (no --out or --resume given)."""
    if args.resume:
        if args.out and os.path.abspath(args.out) != os.path.abspath(args.resume):
            raise FolderError(
                f"--out {args.out!r} differs from --resume {args.resume!r}; give one folder"
            )
        return Path(args.resume), "--resume", None
    if args.out:
        return Path(args.out), "--out", None
    if scene.output.dir:
        return Path(scene.output.dir), "output.dir", scene.name
    return Path("renders") / scene.name, "the default folder", scene.name


def _simulation(
    args: argparse.Namespace, scene: Any, resume: Path | None
) -> tuple[Any, dict[str, Any] | None]:
    """A new Simulation of the scene, or one continuing the run in the folder resume (from
    its newest intact checkpoint: damaged newer ones are named, and set aside when the
    folder's lock is held) and where it came from."""
    if resume is None:
        from .simulation import Simulation

        return Simulation(scene, arch=args.arch, threads=args.threads), None
    from . import checkpoint

    path, contents, damaged = checkpoint.resume_point(resume)
    if damaged:
        kept = "" if args.check else " (renamed *.npz.damaged)"
        print(
            "--resume: "
            + "; ".join(f"{e.file.name} cannot be read: {e.why}" for e in damaged)
            + f"; resuming from {path.name}, the newest intact checkpoint{kept}",
            file=sys.stderr,
        )
        if not args.check:
            checkpoint.set_aside(damaged)
    return checkpoint.restore_run(path, scene, args.arch, args.threads, contents)


def _describe(args: argparse.Namespace, scene: Any, sim: Any, est: Any) -> None:
    """The line saying what runs (always with --check)."""
    if args.quiet and not args.check:
        return
    start = f" from step {sim.step_count}" if args.resume else ""
    print(
        f"{scene.name}: {sim.n} particles, {scene.simulation.n_steps} steps of "
        f"{scene.simulation.dt:g} s{start} (limit {sim.limit.dt_limit:.3g} s, "
        f"{sim.limit.mode}), {scene.simulation.precision}, arch {sim.arch}, {sim.mode} "
        f"kernels; memory: {est.text()}",
        file=sys.stderr,
    )


def _check(args: argparse.Namespace, scene: Any, est: Any) -> int:
    """--check: the memory estimate and the stability limit first (from the scene alone,
    within seconds at any size), a pour that cannot be placed refused at once; then the
    particles placed and checked as a run would (progress every few seconds), on the host
    only: nothing is allocated on the device, nothing compiled."""
    from . import partition, preflight, resources
    from .checks import check_friction, check_particles
    from .config import scene_warnings
    from .generate import build_particles_and_rng
    from .model import lattice_spacing
    from .simulation import auto_layout, per_step_stage, precision_warnings, scene_box
    from .walls import WallSet

    t0 = time.perf_counter()
    pre = preflight.stability(scene)
    sim = scene.simulation
    mode = sim.mode
    if mode == "auto":
        mode = auto_layout(args.arch, pre.particles, args.threads, per_step_stage(scene))
    print(preflight.describe(scene, est, pre, args.arch, mode), file=sys.stderr, flush=True)
    resources.check(scene)  # too large for this machine: exit 4, after the line above
    if sim.dt > pre.dt_limit and not sim.allow_unstable_dt:
        raise SceneError(
            "simulation.dt",
            f"got {sim.dt:g} s; the contact stability limit is {pre.dt_limit:.4g} s "
            f"({pre.mode}); use dt <= {pre.dt_limit:.4g} or set simulation.allow_unstable_dt: "
            "true",
        )
    warnings = preflight.check_pours(scene) + scene_warnings(scene)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr, flush=True)
    last = [time.perf_counter()]

    def progress(path: str, placed: int, count: int) -> None:
        now = time.perf_counter()
        if now - last[0] >= 5.0:
            last[0] = now
            left = (count - placed) * (now - t_place) / placed
            print(
                f"placing {path}: {placed:,} of {count:,} (about {left:,.0f} s more; Ctrl-C stops)",
                file=sys.stderr,
                flush=True,
            )

    t_place = time.perf_counter()

    particles, _ = build_particles_and_rng(scene, progress)
    walls = WallSet.from_scene(scene, list(scene.materials))
    check_particles(scene, particles, walls)
    check_friction(scene, particles, walls)
    box = scene_box(scene, particles, walls)
    rmax = float(particles.radius.max())
    cell = 2.0 * rmax + scene.contact.skin * rmax
    grid = partition.grid_layout(box, cell, scene.domain.periodic_x, particles.n)
    for w in precision_warnings(scene, lattice_spacing(grid), float(particles.radius.min())):
        print(f"warning: {w}", file=sys.stderr)
    print(
        f"{scene.name}: {particles.n:,} particles placed and checked in "
        f"{time.perf_counter() - t0:.1f} s",
        file=sys.stderr,
    )
    return 0


def _main(args: argparse.Namespace, t0: float) -> int:
    if args.schema:
        print(schema_json() if args.schema == "json" else schema_markdown())
        return 0
    if not args.scene:
        build_parser().print_usage(sys.stderr)
        return _fail(2, "give a scene file, e.g. configs/toner.yaml")
    if args.resume and args.overwrite:
        return _fail(2, "--resume and --overwrite exclude each other; give one")
    from . import resources

    scene = load_scene(args.scene, args.overrides)
    if args.check and not args.resume:
        return _check(args, scene, resources.estimate(scene))
    est = resources.check(scene)
    if args.check:
        sim, _ = _simulation(args, scene, Path(args.resume))
        _describe(args, scene, sim, est)
        for w in sim.warnings:  # a run prints them (once) with its summary
            print(f"warning: {w}", file=sys.stderr)
        return 0
    from .output_folder import FolderLock, prepare_folder
    from .runner import run_scene

    out, key, default_for = _output_folder(args, scene)
    if args.resume and not out.is_dir():
        return _fail(
            2, f"--resume {args.resume!r}: no such folder; give the output folder of a run"
        )
    sim = origin = None
    if not args.resume:
        # a folder that would be refused is refused before the particles are built (and
        # the scene is refused before the folder is touched: nothing is made or cleaned)
        if out.is_dir():
            with FolderLock(out, key=key):
                prepare_folder(out, args.overwrite, False, default_for, key, dry=True)
        sim, origin = _simulation(args, scene, None)
    # the folder's lock first: nothing in it is read for a restart, cleaned or written before
    with FolderLock(out, key=key) as lock:
        note = prepare_folder(out, args.overwrite, bool(args.resume), default_for, key)
        if note:
            print(note, file=sys.stderr)
        if sim is None:
            sim, origin = _simulation(args, scene, out)
        _describe(args, scene, sim, est)
        summary = run_scene(
            sim,
            out,
            quiet=args.quiet,
            gui=args.gui,
            overwrite=args.overwrite,
            resume=bool(args.resume),
            startup_s=time.perf_counter() - t0 - sim.setup_seconds,
            lock=lock,
            origin=origin,
        )
    if not args.quiet:
        keep: dict[str, Any] = {
            k: summary[k]
            for k in ("steps", "simulated_time_s", "wall_time_s", "particle_steps_per_s")
            if k in summary
        }
        for k in ("bed_height_m", "packing_fraction", "mean_coordination"):
            if k in summary:
                keep[k] = summary[k]
        if "development" in summary:
            keep["development"] = {
                k: v for k, v in summary["development"].items() if k != "first_landing"
            }
        print(json.dumps(keep, indent=2, default=float))
    return 0
