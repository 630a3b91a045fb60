"""sweep.csv: one row per finished run, rewritten atomically (temp file + rename) after each.

Columns: ``run_id``, the swept keys, ``status`` (completed / failed), ``wall_time_s`` (set-up
and run, in the worker), ``worker`` (host:pid), the chosen summary figures, ``error`` (the
one-line error of a failed run) and ``warning`` (of a completed one). Rows of an earlier table
whose run is no longer in the sweep file are kept, after the sweep's own rows, so that no
result is lost.

The table is merged from the runs on disk, never rewritten from one process's memory: each
finished run leaves ``runs/<id>/run.json`` (its values and result), and a run counts as
completed only while its ``summary.json`` says so. An earlier sweep.csv only adds what the
runs' folders do not hold (rows of runs made before run.json existed); a damaged one (not
CSV, garbled) is set aside as ``sweep.csv.damaged`` and the table rebuilt from the runs, with
one line saying so. A file that is not a sweep table at all, with no runs beside it, is
refused.
"""

from __future__ import annotations

import csv
import json
import math
import os
from typing import Any

from ..config import SceneError
from .spec import Run, Sweep, format_value

__all__ = ["ResultTable", "cell", "figure_of"]

COMPLETED, FAILED = "completed", "failed"


def cell(value: Any) -> str:
    """A CSV cell: floats in full precision, None as empty, strings as they are, other values
    as JSON."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return format_value(value)


def figure_of(summary: dict[str, Any], path: str) -> tuple[Any, str | None]:
    """The value at the dotted path of a summary and None, or None and why it has none."""
    node: Any = summary
    done: list[str] = []
    for part in path.split("."):
        here = ".".join(done) or "the summary"
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict):
            return None, f"{here} has no {part!r} (it has: {', '.join(map(str, node))})"
        else:
            return None, f"{here} is {json.dumps(node, default=str)[:40]}, not a mapping"
        done.append(part)
    if isinstance(node, dict):
        return None, f"{path} is a mapping; name one of its keys: {', '.join(map(str, node))}"
    if isinstance(node, list):
        return None, f"{path} is a list of {len(node)}; name one entry, e.g. {path}.0"
    return node, None


RECORD = "run.json"


def _summary(folder: Any) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


class ResultTable:
    """The rows of sweep.csv by run id, merged from the runs on disk and an earlier table
    (module docstring). notes: lines for the user about what was found."""

    def __init__(self, sweep: Sweep) -> None:
        self.sweep = sweep
        self.path = sweep.out / "sweep.csv"
        self.runs_dir = sweep.out / "runs"
        self.columns = ["run_id", *sweep.keys, "status", "wall_time_s", "worker", *sweep.outputs]
        self.columns += ["error", "warning"]
        self.rows: dict[str, dict[str, str]] = {}
        self.others: list[dict[str, str]] = []  # rows of runs not in this sweep file
        self.notes: list[str] = []
        self._ids = {r.run_id for r in sweep.runs}
        self._read()
        self._merge_disk()

    def _read(self) -> None:
        if not self.path.exists():
            return
        try:
            with self.path.open(newline="", encoding="utf-8") as f:
                reader = csv.DictReader(f)
                fields = set(reader.fieldnames or ())
                rows = list(reader)
            bad = not {"run_id", "status"} <= fields or any(
                None in r or not r.get("run_id") for r in rows
            )
            why = "no run_id and status columns, or rows that do not fit them"
        except (UnicodeDecodeError, csv.Error) as exc:
            bad, rows, why = True, [], f"{type(exc).__name__}: {exc}"
        if bad:
            if not self.runs_dir.is_dir():
                raise SceneError(
                    "out",
                    f"{self.path} is not a sweep table ({why}); move it away or choose "
                    "another out folder",
                )
            aside = self.path.with_name(self.path.name + ".damaged")
            os.replace(self.path, aside)
            self.notes.append(
                f"{self.path} could not be read ({why}); set aside as {aside.name}, the "
                f"table is rebuilt from the runs in {self.runs_dir}"
            )
            return
        for row in rows:
            self._put(row)

    def _put(self, row: dict[str, str]) -> None:
        """Keep a row: among the sweep's rows, or the others (replacing an earlier one)."""
        if row["run_id"] in self._ids:
            self.rows[row["run_id"]] = row
            return
        self.others = [r for r in self.others if r["run_id"] != row["run_id"]] + [row]
        for k in row:
            if k not in self.columns:
                self.columns.insert(len(self.columns) - 2, k)

    def _merge_disk(self) -> None:
        """Take every run's record (run.json) and summary from the runs' folders; a row said
        completed whose folder has no completed summary is dropped (the run is run again)."""
        if self.runs_dir.is_dir():
            for folder in sorted(p for p in self.runs_dir.iterdir() if p.is_dir()):
                try:
                    rec = json.loads((folder / RECORD).read_text())
                except (OSError, ValueError):
                    rec = None
                summary = _summary(folder)
                done = summary is not None and summary.get("status") == COMPLETED
                if isinstance(rec, dict) and rec.get("run_id") == folder.name:
                    row = {"run_id": folder.name, "status": str(rec.get("status", FAILED))}
                    row.update({k: cell(v) for k, v in (rec.get("values") or {}).items()})
                    for k in ("wall_time_s", "worker", "error", "warning"):
                        row[k] = str(rec.get(k) or "")
                    if done:
                        row["status"] = COMPLETED
                    for o in self.sweep.outputs:
                        row[o] = cell(figure_of(summary, o)[0]) if summary else ""
                    self._put(row)
                elif done and folder.name in self._ids:  # a run made before run.json
                    row = self.rows.get(folder.name) or {"run_id": folder.name}
                    if row.get("status") != COMPLETED:
                        run = next(r for r in self.sweep.runs if r.run_id == folder.name)
                        row.update({k: cell(v) for k, v in run.values.items()})
                        row["status"] = COMPLETED
                        self.rows[folder.name] = row
        for rid, row in list(self.rows.items()):
            if row.get("status") == COMPLETED and not self._completed_on_disk(rid):
                del self.rows[rid]
                note = (
                    f"run {rid} was listed as completed but {self.runs_dir / rid} holds no "
                    "completed summary.json: it is run again"
                )
                if note not in self.notes:
                    self.notes.append(note)

    def _completed_on_disk(self, rid: str) -> bool:
        summary = _summary(self.runs_dir / rid)
        return summary is not None and summary.get("status") == COMPLETED

    def status(self, run: Run) -> str | None:
        """completed, failed, or None (not run yet)."""
        row = self.rows.get(run.run_id)
        return row["status"] if row else None

    def refresh_figures(self, run: Run) -> None:
        """Refill a completed row's figures from its run's summary.json, where it is readable
        (so that figures added to ``outputs`` after the run appear without rerunning it)."""
        path = self.sweep.out / "runs" / run.run_id / "summary.json"
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError):
            return
        row = self.rows[run.run_id]
        for o in self.sweep.outputs:
            row[o] = cell(figure_of(summary, o)[0])

    def record(self, run: Run, result: dict[str, Any]) -> None:
        """Store a finished run's result (see :func:`taichi_dem.sweep.task.run_task`) in its
        folder (runs/<id>/run.json, the table's source) and in the table."""
        row = {"run_id": run.run_id, "status": result["status"]}
        row.update({k: cell(v) for k, v in run.values.items()})
        wall = result.get("wall_time_s")
        row["wall_time_s"] = f"{wall:.3f}" if wall is not None and math.isfinite(wall) else ""
        row["worker"] = result.get("worker") or ""
        figures = result.get("figures", {})
        row.update({o: cell(figures.get(o)) for o in self.sweep.outputs})
        row["error"] = result.get("error") or ""
        row["warning"] = result.get("warning") or ""
        self.rows[run.run_id] = row
        rec = {
            "run_id": run.run_id,
            "sweep": self.sweep.name,
            "values": run.values,
            "status": row["status"],
            "wall_time_s": row["wall_time_s"],
            "worker": row["worker"],
            "error": row["error"],
            "warning": row["warning"],
        }
        folder = self.runs_dir / run.run_id
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{RECORD}.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(rec, indent=1, default=str))
        os.replace(tmp, folder / RECORD)

    def value(self, run: Run, output: str) -> float | None:
        """A figure of a completed run as a float (None where empty or not a number)."""
        row = self.rows.get(run.run_id)
        if row is None or row["status"] != COMPLETED:
            return None
        try:
            return float(row.get(output) or "nan")
        except ValueError:
            return None

    def write(self) -> None:
        """Write sweep.csv atomically, merged again from the runs on disk: the sweep's rows in
        sweep order, then the others."""
        self._merge_disk()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        rows = [self.rows[r.run_id] for r in self.sweep.runs if r.run_id in self.rows]
        with tmp.open("w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=self.columns, restval="", extrasaction="ignore")
            w.writeheader()
            w.writerows(rows + self.others)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
