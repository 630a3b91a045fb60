"""Running a scene to its outputs: the output folder, the run loop, signals and faults.

The output folder (:mod:`taichi_dem.output_folder`): its lock is taken before anything in it
is cleaned or written and held for the whole run, so two commands never write into one folder.

The loop advances the simulation to the next trigger step of any operation
(:mod:`taichi_dem.operations`), lets the due ones act, and checks for faults and signals
between kernel launches (each a fraction of a second): SIGINT, SIGTERM and SIGHUP (the terminal
or ssh session closed) stop the run within
about a second with the state of a true step; a failed write stops it at once. Whatever
happens, every operation is finished (videos finalised, a last-good state and a checkpoint
written) and ``summary.json`` records the status; a second signal during that is reported and
does not interrupt it.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

from .checkpoint import atomic_write
from .operations import Operation, OutputError, Run, operations_for
from .output_folder import (
    OWNED,
    OWNED_DIRS,
    FolderError,
    FolderLock,
    SpaceReserve,
    prepare_folder,
    reserve_bytes,
)
from .progress import Progress

__all__ = [
    "EXIT",
    "OWNED",
    "OWNED_DIRS",
    "FolderError",
    "FolderLock",
    "Interrupted",
    "prepare_folder",
    "run_scene",
]

#: exit codes of the command line (documented in the README and --help)
EXIT = {
    "completed": 0,
    "internal error": 1,
    "bad input": 2,
    "numerical failure": 3,
    "capacity": 4,
    "output failure": 5,
    "SIGHUP": 129,
    "SIGINT": 130,
    "SIGTERM": 143,
}

#: the signals that stop a run cleanly (exit code 128 + the signal's number)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(RuntimeError):
    """The run was stopped by a signal (SIGINT, SIGTERM or SIGHUP)."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


class Signals:
    """SIGINT/SIGTERM/SIGHUP handlers that ask the run loop to stop instead of raising."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.received: int | None = None
        self.finishing = False
        self._old: dict[int, Any] = {}

    def _handler(self, signum: int, _frame: Any) -> None:
        if self.received is None:
            self.received = signum
            return
        if self.finishing:
            print(
                f"{signal.Signals(signum).name}: still writing the outputs of the interrupted "
                "run (video, state, summary); they finish in a moment",
                file=sys.stderr,
            )

    def __enter__(self) -> Signals:
        for s in STOP_SIGNALS:
            try:
                self._old[s] = signal.signal(s, self._handler)
            except ValueError:  # not the main thread: leave the defaults
                pass
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)

    def stop(self) -> bool:
        return self.received is not None


def run_scene(
    sim: Any,
    out_dir: str | Path | None = None,
    quiet: bool = False,
    gui: bool = False,
    overwrite: bool = False,
    resume: bool = False,
    startup_s: float = 0.0,
    lock: FolderLock | None = None,
    origin: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the scene to its end writing every output; returns the summary dict.

    lock: the output folder's lock, held and the folder prepared by the caller (the command
    line takes it before it reads a checkpoint); None: taken here before the folder is
    cleaned (overwrite) or written. origin: of a resumed run, the checkpoint's scene and step
    (:func:`taichi_dem.checkpoint.restore_run`; its outputs are continued at the new run
    length and output settings). Raises BlowUpError / CapacityError (the run stopped),
    OutputError (a write failed), Interrupted (a signal) or FolderError (unusable or busy
    folder) after finishing the outputs.
    """
    s = sim.scene
    out = Path(out_dir or s.output.dir or Path("renders") / s.name)
    if lock is not None and lock.folder.resolve() != out.resolve():
        raise ValueError(f"run_scene: the lock held is of {lock.folder}, not of {out}")
    with FolderLock(out) if lock is None else contextlib.nullcontext(lock):
        if lock is None:
            prepare_folder(out, overwrite, resume)
        with Signals(quiet) as signals:
            return _run(sim, out, quiet, gui, resume, startup_s, signals, origin)


def _run(
    sim: Any,
    out: Path,
    quiet: bool,
    gui: bool,
    resume: bool,
    startup_s: float,
    signals: Signals,
    origin: dict[str, Any] | None,
) -> dict[str, Any]:
    s = sim.scene
    total = s.simulation.n_steps
    run = Run(sim, out, total, quiet=quiet, resumed=resume, origin=origin)
    for w in getattr(sim, "warnings", []):
        run.warn(w)
    ops = operations_for(sim, total, gui)
    run.summary.update(
        {
            "scene": s.name,
            "particles": sim.n,
            "dt_s": s.simulation.dt,
            "dt_limit_s": sim.limit.dt_limit,
            "dt_limit_mode": sim.limit.mode,
            "precision": s.simulation.precision,
            "arch": sim.arch,
            "mode": sim.mode,
            "resumed_from_step": sim.step_count if resume else None,
        }
    )
    progress = Progress(total, s.simulation.dt, quiet)
    t_start = time.perf_counter()
    times = {"compile": 0.0, "stepping": 0.0}  # seconds, kept when the run stops
    failure: BaseException | None = None
    try:
        reserve = SpaceReserve(out, reserve_bytes(sim.n))
    except OSError as exc:
        raise OutputError(
            f"{out}: no space for the run's final state and summary "
            f"({reserve_bytes(sim.n):,} bytes): {exc.strerror or exc}"
        ) from None
    try:
        _step_through(run, ops, total, resume, signals, progress, times)
        run.status = "completed"
    except BaseException as exc:
        failure = exc
        run.status = _status(exc)
    finally:
        signals.finishing = True
        progress.close()
        failure = _finish_outputs(run, ops, reserve, failure)
        run.summary.update(_run_figures(run, startup_s, times, time.perf_counter() - t_start))
        if run.warnings:
            run.summary["warnings"] = run.warnings
            run.summary["warning"] = run.warnings[0]
        problem = _write_summary(run)
        if problem and isinstance(failure, OutputError):
            failure = OutputError(f"{failure}; {problem} either")  # one line for both
        elif problem:
            print(f"error: {problem}", file=sys.stderr)
    if run.warnings and not quiet:
        for w in run.warnings:
            print(f"warning: {w}", file=sys.stderr)
    if failure is not None:
        raise failure
    return run.summary


def _step_through(
    run: Run,
    ops: list[Operation],
    total: int,
    resume: bool,
    signals: Signals,
    progress: Progress,
    times: dict[str, float],
) -> None:
    """Attach the operations, act at the start, step to step total acting on their
    triggers, act at the end. The first step is timed apart (it compiles the kernels):
    times["compile"] and times["stepping"] grow as it goes, so they hold when it raises."""
    sim = run.sim
    for op in ops:
        run.timed(op.attach, run)
    for op in ops:
        # a resumed run starts at its checkpoint's step: act there only if it is due
        if op.trigger.at_start and (not resume or op.trigger.fires(sim.step_count)):
            run.timed(op.act, run)
    if sim.step_count < total:
        t0 = time.perf_counter()
        sim.advance(1)
        times["compile"] = time.perf_counter() - t0
        _act(run, ops, sim.step_count)
    while sim.step_count < total:
        if signals.stop():
            raise Interrupted(signals.received or signal.SIGINT)
        nxt = [op.trigger.next_after(sim.step_count) for op in ops]
        target = min([total, *[n for n in nxt if n is not None]])
        t0 = time.perf_counter()
        sim.advance(target - sim.step_count, should_stop=signals.stop)
        times["stepping"] += time.perf_counter() - t0
        _act(run, ops, sim.step_count)
        for op in ops:
            op.check(run)
        progress.update(sim.step_count)
    for op in ops:
        if op.trigger.at_end and not op.trigger.fires(sim.step_count):
            run.timed(op.act, run)
    progress.update(sim.step_count, force=True)


def _finish_outputs(
    run: Run, ops: list[Operation], reserve: SpaceReserve, failure: BaseException | None
) -> BaseException | None:
    """Finish every operation whatever failed, the last files (state, summary) after the
    space reserve is released (they fit), then collect their reports. Returns the run's
    failure: its own, else the first error of finishing."""
    order: list[Operation | None] = [o for o in ops if not o.finish_last]
    order += [None, *[o for o in ops if o.finish_last]]
    for fin in order:
        if fin is None:
            reserve.release()
            continue
        try:
            run.timed(fin.finish, run)
        except BaseException as exc:  # keep finishing the others
            run.warn(f"finishing outputs: {exc}")
            if failure is None:
                failure, run.status = exc, _status(exc)
    for op in ops:
        try:
            run.summary.update(run.timed(op.report, run))
        except BaseException as exc:
            run.warn(f"summary: {exc}")
    return failure


def _run_figures(
    run: Run, startup_s: float, times: dict[str, float], total_s: float
) -> dict[str, Any]:
    """The summary's figures of a run however it ended: status, steps, the wall time split
    (startup, setup, compile, stepping, output; total_s: seconds since the run started),
    speed, energy and the tables' counts."""
    sim = run.sim
    compile_s, step_s = times["compile"], times["stepping"]
    return {
        "status": run.status,
        "steps": sim.step_count,
        "simulated_time_s": sim.time,
        "wall_time_s": {
            "startup": startup_s,
            "setup": sim.setup_seconds,
            "compile": compile_s,
            "stepping": step_s,
            "output": run.output_seconds,
            "run": total_s - compile_s,
            "total": startup_s + sim.setup_seconds + total_s,
        },
        "particle_steps_per_s": sim.n * max(sim.step_count - 1, 1) / max(step_s, 1e-9),
        "final_kinetic_energy_J": sim.kinetic_energy(),
        "neighbour_rebuilds": sim.rebuilds,
        "table_growths": sim.growths,
        "table_capacity": sim.capacity,
    }


def _act(run: Run, ops: list[Operation], step: int) -> None:
    for op in ops:
        if op.trigger.fires(step):
            run.timed(op.act, run)


def _status(exc: BaseException) -> str:
    from .operations import LostParticlesError
    from .simulation import BlowUpError, CapacityError

    if isinstance(exc, Interrupted):
        return f"interrupted: {exc}"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted: SIGINT"
    if isinstance(exc, BlowUpError | CapacityError | LostParticlesError):
        return f"stopped: {exc}"
    if isinstance(exc, OutputError):
        return f"failed writing output: {exc}"
    return f"failed: {type(exc).__name__}: {exc}"


def _write_summary(run: Run) -> str | None:
    """Write summary.json (atomic); the problem, if it could not be written."""
    text = json.dumps(run.summary, indent=2, default=float).encode()
    try:
        atomic_write(run.out / "summary.json", lambda fh: fh.write(text))
    except OSError as exc:
        return f"summary.json could not be written ({exc.strerror})"
    return None
