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
    #: of a resumed run: {"scene": the checkpoint's raw scene, "step": its step, "path": file}
    origin: dict[str, Any] | None = None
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
    #: finished after the others and after the space reserve is released (the last files)
    finish_last: bool = False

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
    """A CSV time series in the output folder, one row per sample (column 1: the step) every
    `period` steps, flushed as written (a failed run keeps its rows).

    On a resumed run the rows a run never stopped would hold before the checkpoint's step are
    kept (steps below it at multiples of the period, which may differ from the earlier run's:
    :mod:`.carry`) and the rest dropped; damaged rows (a partial last row of a killed run,
    garbage) are dropped and named in a warning, and so are the samples before the checkpoint
    that the file lacks."""

    def __init__(self, name: str, header: list[str], period: int = 1) -> None:
        self.name, self.header, self.period = name, header, max(1, period)
        self._file: Any = None
        self._csv: Any = None

    def _kept_rows(self, run: Run, path: Path) -> list[list[str]]:
        step = run.sim.step_count
        if not path.exists():
            if step > 0:
                run.warn(f"{path} was missing: the samples before step {step} are not in it")
            return []
        rows: list[list[str]] = []
        bad: list[str] = []
        with path.open(newline="", encoding="utf-8", errors="replace") as fh:
            reader = csv.reader(fh)
            try:
                for r in reader:
                    if reader.line_num == 1 or not r:
                        continue
                    try:
                        s = int(r[1])
                        for cell in r:
                            if cell:
                                float(cell)
                    except (ValueError, IndexError):
                        s = -1
                    if len(r) != len(self.header) or s < 0:
                        bad.append(f"line {reader.line_num}: {','.join(r)[:40]!r}")
                    elif s < step and s % self.period == 0:
                        rows.append(r)
            except csv.Error as exc:
                bad.append(f"line {reader.line_num}: {exc} (the rest of the file)")
        if bad:
            run.warn(
                f"{path}: {len(bad)} damaged row(s) dropped ({bad[0]}"
                f"{', ...' if len(bad) > 1 else ''}); samples from step {step} on are written "
                "again"
            )
        have = {int(r[1]) for r in rows}
        lack = [k for k in range(0, step, self.period) if k not in have]
        if lack:
            run.warn(
                f"{path} lacks {len(lack)} of the {-(-step // self.period)} samples before step "
                f"{step} (every {self.period} steps; first missing: step {lack[0]}): the earlier "
                "run did not write them"
            )
        return rows

    def open(self, run: Run) -> list[list[str]]:
        """Start the file; returns the rows kept from a resumed run."""
        path = run.out / self.name
        rows = self._kept_rows(run, path) if run.resumed else []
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
