"""Command line: ``python -m taichi_dem.sweep SWEEP.yaml [--scheduler ADDRESS] [--workers N]``."""

from __future__ import annotations

import argparse
import sys

from ..config import SceneError
from ..runtime import ARCHS
from .spec import NO_FRAMES, Sweep, check_scenes, load_sweep

INSTALL = (
    "taichi_dem.sweep needs dask.distributed, which is not installed: "
    'pip install -e ".[sweep]" (or pip install "dask[distributed]>=2024.1")'
)


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"got {text!r}; valid: a whole number, 1 or more")
    return n


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m taichi_dem.sweep",
        description="Run a sweep of a taichi_dem scene on dask.distributed; write sweep.csv.",
    )
    p.add_argument("sweep", nargs="?", help="sweep YAML file (e.g. configs/sweeps/toner_bias.yaml)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="add an override to the sweep's set (every run; part of the run ids), repeatable",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="address of a running dask scheduler (tcp://host:8786); default: a local cluster",
    )
    p.add_argument(
        "--workers", type=_count, help="worker processes of the local cluster (default: cores)"
    )
    p.add_argument("--arch", default="cpu", choices=list(ARCHS), help="Taichi backend (cpu)")
    p.add_argument("--out", help="output folder (default: the sweep file's out)")
    p.add_argument("--rerun-failed", action="store_true", help="rerun runs that failed before")
    p.add_argument(
        "--no-frames",
        action="store_true",
        help="no PNG frames or video in the runs (" + ", ".join(NO_FRAMES) + ")",
    )
    p.add_argument(
        "--check", action="store_true", help="check the sweep and every run's scene, list the runs"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def frame_overrides(sweep: Sweep) -> tuple[str, ...]:
    """The --no-frames overrides of keys the sweep file does not give itself."""
    given = [item.split("=", 1)[0].strip() for item in sweep.fixed] + list(sweep.keys)
    return tuple(o for o in NO_FRAMES if o.split("=", 1)[0] not in given)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.check:
        try:
            import distributed  # noqa: F401
        except ImportError:
            print(INSTALL, file=sys.stderr)
            return 2
    if not args.sweep:
        build_parser().print_usage(sys.stderr)
        print("error: give a sweep file, e.g. configs/sweeps/toner_bias.yaml", file=sys.stderr)
        return 2
    if args.workers is not None and args.scheduler is not None:
        print(
            "error: --workers sizes the local cluster; with --scheduler, start workers with "
            "`dask worker ADDRESS --nthreads 1`",
            file=sys.stderr,
        )
        return 2
    try:
        sweep = load_sweep(args.sweep, args.out, args.overrides)
        extra = frame_overrides(sweep) if args.no_frames else ()
        scenes = check_scenes(sweep, extra)
    except SceneError as exc:
        print(f"sweep error: {args.sweep}: {exc}", file=sys.stderr)
        return 2
    if args.check:
        print(f"{sweep.name}: {len(sweep.runs)} runs of {sweep.base}, out {sweep.out}")
        for run in sweep.runs:
            print(f"{run.run_id} {run.label()}")
        return 0
    from ..output_folder import FolderError, FolderLock
    from .execute import ClusterError, run_sweep

    try:
        # one sweep per folder: its table and its runs' folders are this sweep's alone
        with FolderLock(sweep.out, what="sweep", key="out"):
            return run_sweep(
                sweep,
                scenes,
                scheduler=args.scheduler,
                workers=args.workers,
                arch=args.arch,
                extra=extra,
                rerun_failed=args.rerun_failed,
                quiet=args.quiet,
            )
    except FolderError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ClusterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SceneError as exc:  # an unreadable earlier sweep.csv
        print(f"sweep error: {args.sweep}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"interrupted: {sweep.out / 'sweep.csv'} holds the runs finished so far; run the "
            "same command again to go on",
            file=sys.stderr,
        )
        return 130
