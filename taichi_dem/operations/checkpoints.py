"""Periodic checkpoints (checkpoints/checkpoint_<step>.npz), the restart points of --resume.

Written every ``output.checkpoint_every`` steps, and at the first trigger after every
``output.checkpoint_interval`` seconds of wall time (so a run killed by SIGKILL or a power cut
loses at most that much), when a run stops early (interrupt, failure) and at the end of a
completed run (so that ``--resume`` with a longer run length extends it). Each file is
complete or absent (:func:`taichi_dem.checkpoint.atomic_write`); the two newest are kept.
"""

from __future__ import annotations

import time
from typing import Any

from .. import checkpoint
from .base import Operation, OutputError, Run, Trigger

KEEP = 2


class Checkpoints(Operation):
    """Checkpoints every `every` steps (0: none by count) or `interval` s of wall time."""

    files = ("checkpoints",)

    def __init__(self, every: int, interval: float, check_period: int) -> None:
        # acts at every check_period steps and decides by step count or wall time
        self.every = every
        self.interval = interval
        period = every if every else check_period
        self.trigger = Trigger(period=period if (every or interval > 0) else 0)
        self.written = 0
        self.last: Any = None

    def attach(self, run: Run) -> None:
        self.dir = run.out / "checkpoints"
        try:
            self.dir.mkdir(exist_ok=True)
        except OSError as exc:
            raise OutputError(f"writing {self.dir}: {exc.strerror or exc}") from None
        self.t_last = time.monotonic()

    def act(self, run: Run) -> None:
        step = run.sim.step_count
        by_count = self.every and step % self.every == 0
        by_time = self.interval > 0 and time.monotonic() - self.t_last >= self.interval
        if by_count or by_time:
            self.write(run)

    def write(self, run: Run) -> None:
        sim = run.sim
        path = self.dir / f"checkpoint_{sim.step_count:012d}.npz"
        try:
            checkpoint.save(sim, path)
        except OSError as exc:
            raise OutputError(f"writing {path}: {exc.strerror or exc}") from None
        self.t_last = time.monotonic()
        self.written += 1
        self.last = path
        found = sorted(self.dir.glob("checkpoint_*.npz"))
        for old in found[:-KEEP]:
            old.unlink()

    def finish(self, run: Run) -> None:
        # every run ends with a restart point (a completed one can be extended), unless
        # writing is what failed (then the space goes to the summary and the last-good state;
        # the periodic checkpoints remain)
        failed_writing = run.status.startswith("failed writing output")
        step = run.sim.step_count
        done = self.last is not None and self.last.name == f"checkpoint_{step:012d}.npz"
        if step > 0 and not failed_writing and not done:
            try:
                self.write(run)
            except OutputError as exc:
                run.warn(str(exc))

    def report(self, run: Run) -> dict[str, Any]:
        return {
            "checkpoints_written": self.written,
            "last_checkpoint": str(self.last.relative_to(run.out)) if self.last else None,
        }
