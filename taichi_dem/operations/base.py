"""Operations of a run on triggers (writers and analyzers), and the run they act on.

A run is a simulation plus a list of :class:`Operation`s (HOOMD-blue's ``Simulation`` and
``operations``): each has a :class:`Trigger` (every N steps, at the start, at the end) and
acts on the :class:`Run` when it fires; at the end of the run each is finished, whatever the
run's fate, and contributes to ``summary.json``. A new output is a new operation module, not a
branch in the run loop (:mod:`taichi_dem.runner`).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class OutputError(RuntimeError):
    """Writing an output failed (disk full, permissions): the run stops at the first failure."""


@dataclass
class Trigger:
    """When an operation acts: every `period` steps (0: never periodically), at the start of
    the run (or of a resumed run), at its end."""

    period: int = 0
    at_start: bool = False
    at_end: bool = False

    def next_after(self, step: int) -> int | None:
        """The first periodic step strictly after step (None: no periodic action)."""
        if self.period <= 0:
            return None
        return (step // self.period + 1) * self.period

    def fires(self, step: int) -> bool:
        return self.period > 0 and step % self.period == 0


@dataclass
class Run:
    """What operations act on: the simulation, the output folder, the run's bookkeeping."""

    sim: Any
    out: Path
    total_steps: int
    quiet: bool = False
    resumed: bool = False
    status: str = "running"
    summary: dict[str, Any] = field(default_factory=dict)
    output_seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)

    def timed(self, fn: Any, *args: Any) -> Any:
        """Call fn(*args), adding its duration to the run's output time."""
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.output_seconds += time.perf_counter() - t0

    def warn(self, text: str) -> None:
        self.warnings.append(text)


class Operation:
    """Base class: subclasses set a trigger and override the hooks they need."""

    trigger: Trigger = Trigger()
    #: names (or glob patterns) of what this operation writes in the output folder
    files: tuple[str, ...] = ()

    def attach(self, run: Run) -> None:
        """Prepare (open files; on a resumed run, drop what lies beyond its step)."""

    def act(self, run: Run) -> None:
        """Act at a trigger step."""

    def check(self, run: Run) -> None:
        """Raise OutputError if background work of this operation failed."""

    def finish(self, run: Run) -> None:
        """Close everything (always called, also after a failure or an interrupt)."""

    def report(self, run: Run) -> dict[str, Any]:
        """Entries for summary.json."""
        return {}


class CsvSeries:
    """A CSV time series in the output folder, one row per sample, flushed as written (a
    failed run keeps its rows); on a resumed run the rows of earlier steps (column 1 is the
    step) are kept and those beyond the checkpoint dropped."""

    def __init__(self, name: str, header: list[str]) -> None:
        self.name, self.header = name, header
        self._file: Any = None
        self._csv: Any = None

    def open(self, run: Run) -> list[list[str]]:
        """Start the file; returns the rows kept from a resumed run."""
        path = run.out / self.name
        rows: list[list[str]] = []
        if run.resumed and path.exists():
            with path.open(newline="") as fh:
                rows = [r for r in list(csv.reader(fh))[1:] if r and int(r[1]) < run.sim.step_count]
        try:
            self._file = path.open("w", newline="")
            self._csv = csv.writer(self._file)
            self._csv.writerow(self.header)
            self._csv.writerows(rows)
            self._file.flush()
        except OSError as exc:
            raise OutputError(f"writing {path}: {exc.strerror or exc}") from None
        return rows

    def write(self, run: Run, row: list[Any]) -> None:
        try:
            self._csv.writerow(row)
            self._file.flush()
        except OSError as exc:
            raise OutputError(f"writing {run.out / self.name}: {exc.strerror}") from None

    def close(self) -> None:
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass
