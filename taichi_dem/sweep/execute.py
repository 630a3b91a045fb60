"""Running a sweep on dask.distributed: one task per run, results gathered as runs finish.

A local cluster of one single-threaded worker process per core by default, or an existing
cluster by its scheduler address. Taichi is initialised once per worker (:class:`TaichiInit`),
and a worker compiles the kernels of a scene structure once for all its runs.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin

from ..config import SceneConfig
from .plot import plot_sweep
from .spec import Run, Sweep
from .table import COMPLETED, FAILED, ResultTable
from .task import init_worker, one_line, run_task

__all__ = ["ClusterError", "TaichiInit", "run_sweep"]


class ClusterError(RuntimeError):
    """The cluster cannot be reached or its workers cannot be set up."""


class TaichiInit(WorkerPlugin):
    """Initialise the Taichi runtime of a worker process once, single-threaded."""

    name = "taichi-dem-init"

    def __init__(self, arch: str, precision: str) -> None:
        self.arch, self.precision = arch, precision

    def setup(self, worker: Any) -> None:
        init_worker(self.arch, self.precision)


@contextmanager
def _client(scheduler: str | None, workers: int, say: Any) -> Iterator[Client]:
    """A client of the cluster at scheduler, else of a new local cluster of workers processes."""
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            n = len(client.scheduler_info().get("workers", {}))
            say(f"scheduler {scheduler}: {n} workers" + ("" if n else "; runs wait for one"))
            yield client
        return
    env = {"ENABLE_TAICHI_HEADER_PRINT": "false"}
    with (
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: never clash with another cluster
            silence_logs=logging.ERROR,
            env=env,
        ) as cluster,
        Client(cluster) as client,
    ):
        say(f"local cluster: {workers} worker processes of one thread")
        yield client


def _short(text: str | None) -> str:
    """A CSV cell for a progress line: numbers to 4 significant digits."""
    try:
        return f"{float(text):.4g}" if text else "-"
    except ValueError:
        return text or "-"


def _progress(sweep: Sweep, table: ResultTable, run: Run, done: int, total: int) -> str:
    """'[k/n] id values status figure seconds'."""
    row = table.rows[run.run_id]
    y = sweep.plot.y if sweep.plot is not None and sweep.plot.y else sweep.outputs[0]
    tail = f"{y}={_short(row.get(y))}" if row["status"] == COMPLETED else row["error"]
    return (
        f"[{done}/{total}] {run.run_id} {run.label()} {row['status']} {tail} "
        f"{row['wall_time_s'] or '-'} s"
    )


def run_sweep(
    sweep: Sweep,
    scenes: list[SceneConfig],
    scheduler: str | None = None,
    workers: int | None = None,
    arch: str = "cpu",
    extra: tuple[str, ...] = (),
    rerun_failed: bool = False,
    quiet: bool = False,
) -> int:
    """Run the sweep's runs not completed before; write sweep.csv and sweep.png.

    extra: overrides added to every run (not part of the run ids). Returns 0 when every run
    of the sweep completed, 1 when some failed.
    """

    def say(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)

    table = ResultTable(sweep)
    for line in table.notes:
        say(f"note: {line}")
    done_before = [r for r in sweep.runs if table.status(r) == COMPLETED]
    failed_before = [r for r in sweep.runs if table.status(r) == FAILED]
    todo = [
        r
        for r in sweep.runs
        if table.status(r) is None or (table.status(r) == FAILED and rerun_failed)
    ]
    for r in done_before:
        table.refresh_figures(r)
    note = f"{sweep.name}: {len(sweep.runs)} runs, {len(todo)} to run"
    if done_before:
        note += f", skipping {len(done_before)} completed before"
    if failed_before and not rerun_failed:
        note += f", skipping {len(failed_before)} failed before (--rerun-failed reruns them)"
    say(f"{note}; results in {sweep.out}")
    if len(table.others):
        say(f"{table.path}: keeping {len(table.others)} rows of runs not in this sweep file")
    warned: set[str] = set()
    if todo:
        n_local = max(1, min(workers or os.cpu_count() or 1, len(todo)))
        with _client(scheduler, n_local, say) as client:
            try:
                client.register_plugin(TaichiInit(arch, scenes[0].simulation.precision))
            except Exception as exc:  # e.g. workers that cannot import taichi_dem.sweep
                raise ClusterError(
                    f"cannot set up Taichi on the workers: {one_line(exc)}"
                ) from None
            futures = {}
            for run in todo:
                job = {
                    "base": str(sweep.base),
                    "overrides": sweep.overrides(run, extra),
                    "run_dir": str(sweep.out / "runs" / run.run_id),
                    "arch": arch,
                    "outputs": list(sweep.outputs),
                }
                futures[client.submit(run_task, job, pure=False)] = run
            t0 = time.perf_counter()
            for k, fut in enumerate(as_completed(futures), 1):
                run = futures[fut]
                try:
                    result = fut.result()
                except Exception as exc:  # the task itself was lost (worker died, ...)
                    result = {"status": FAILED, "error": one_line(exc), "wall_time_s": math.nan}
                table.record(run, result)
                table.write()
                say(_progress(sweep, table, run, k, len(todo)))
                for path, why in result.get("missing", {}).items():
                    if path not in warned:
                        warned.add(path)
                        say(f"warning: outputs: {why}")
            say(f"{len(todo)} runs in {time.perf_counter() - t0:.1f} s")
    table.write()
    png = plot_sweep(sweep, table, sweep.out / "sweep.png") if sweep.plot is not None else None
    if sweep.plot is not None and png is None:
        say(f"wrote {table.path} (no completed run to plot)")
    else:
        say(f"wrote {table.path}" + (f" and {png}" if png else ""))
    n_ok = sum(table.status(r) == COMPLETED for r in sweep.runs)
    if n_ok < len(sweep.runs):
        say(f"{len(sweep.runs) - n_ok} of {len(sweep.runs)} runs failed (see {table.path})")
        return 1
    return 0
