"""Analyzers: bed metrics of packing scenes, the development result of toner scenes."""

from __future__ import annotations

import csv
import io
import math
from typing import Any

from .. import toner
from ..checkpoint import atomic_write
from .base import Operation, OutputError, Run, Trigger


def bed_metrics(sim: Any) -> dict[str, Any]:
    """Mean coordination; with a vessel, the height of the bed of touching particles, its
    area packing fraction and their mean coordination (SI units)."""
    st = sim.state()
    out: dict[str, Any] = {"mean_coordination": float(st["contacts"].mean())}
    v = sim.scene.vessel
    inbed = st["contacts"] > 0
    if v is None or not inbed.any():
        return out
    top = float((st["y"] + st["radius"])[inbed].max() - v.floor)
    area = float((math.pi * st["radius"][inbed] ** 2).sum())
    out["bed_height_m"] = top
    out["packing_fraction"] = area / ((v.xmax - v.xmin) * top)
    out["mean_coordination_bed"] = float(st["contacts"][inbed].mean())
    return out


class PackingMetrics(Operation):
    """Bed height, area packing fraction and mean coordination at the end of the run."""

    trigger = Trigger(at_end=True)

    def report(self, run: Run) -> dict[str, Any]:
        return bed_metrics(run.sim)


class Development(Operation):
    """The development result (summary.json 'development') and fates.csv, one row per toner:
    id, radius (m), charge (C), first landing on the OPC (s, m), fate."""

    trigger = Trigger(at_end=True)
    files = ("fates.csv",)

    def report(self, run: Run) -> dict[str, Any]:
        sim = run.sim
        f = toner.fates(sim)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["id", "radius_m", "charge_C", "landing_time_s", "landing_x_m", "fate"])
        for i in range(sim.n):
            landed = f.landing_time[i] >= 0
            w.writerow(
                [
                    i,
                    f"{f.radius[i]:.6g}",
                    f"{f.charge[i]:.6g}",
                    f"{f.landing_time[i]:.9g}" if landed else "",
                    f"{f.landing_x[i]:.9g}" if landed else "",
                    f.fate[i],
                ]
            )
        path = run.out / "fates.csv"
        try:
            atomic_write(path, lambda fh: fh.write(buf.getvalue().encode()))
        except OSError as exc:
            raise OutputError(f"writing {path}: {exc.strerror or exc}") from None
        return {"development": toner.development_summary(sim, f)}


def _field_plots_worker(
    params: Any, v_low: float, waveform: Any, out: str, errors: Any, own_process: bool
) -> None:
    """Plot process (or thread): potential.png and waveform.png (matplotlib, no Taichi), each
    written to a temporary name and renamed; an error goes to the parent as one line."""
    import os
    import signal
    from pathlib import Path

    if own_process:
        try:
            os.setpgrp()  # out of the terminal's process group: Ctrl-C goes to the main one
        except OSError:
            pass
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        from ..toner_plots import plot_potential, plot_waveform

        folder = Path(out)
        for name, plot in (
            ("potential.png", lambda p: plot_potential(params, v_low, p)),
            ("waveform.png", lambda p: plot_waveform(waveform, p)),
        ):
            tmp = folder / f".{name}.tmp.png"
            try:
                plot(tmp)
                os.replace(tmp, folder / name)
            finally:
                if tmp.exists():
                    tmp.unlink()
    except OSError as exc:
        errors.put(f"writing plots in {out}: {exc.strerror or exc}")
    except Exception as exc:  # reported to the main process, which stops the run
        errors.put(f"writing plots in {out}: {type(exc).__name__}: {exc}")


class FieldPlots(Operation):
    """potential.png (Fig. 10) and waveform.png (Fig. 8) of a toner scene, drawn at the start
    in a separate process (matplotlib and the field grid take ~1-2 s) while the run steps."""

    trigger = Trigger(at_start=True)
    files = ("potential.png", "waveform.png")

    def __init__(self) -> None:
        self._proc: Any = None
        self._errors: Any = None

    def act(self, run: Run) -> None:
        if run.resumed and (run.out / "waveform.png").exists():
            return
        import multiprocessing as mp
        import queue
        import threading

        from ..render_worker import can_spawn

        sim = run.sim
        es = sim.scene.forces.electrostatic
        spawn = can_spawn()
        self._errors = mp.get_context("spawn").Queue() if spawn else queue.Queue()
        args = (sim.field_params, es.v_low, sim.waveform, str(run.out), self._errors, spawn)
        proc: Any
        if spawn:
            proc = mp.get_context("spawn").Process(target=_field_plots_worker, args=args)
        else:  # a daemonic process (a sweep's dask worker): a thread instead
            proc = threading.Thread(target=_field_plots_worker, args=args)
        proc.daemon = True
        proc.start()
        self._proc = proc

    def _error(self) -> str | None:
        import queue

        try:
            return str(self._errors.get_nowait())
        except queue.Empty:
            return None

    def _collect(self) -> str | None:
        """Join the finished plot process; its error, if it had one."""
        code = getattr(self._proc, "exitcode", 0)
        self._proc = None
        msg = self._error()
        if msg is None and code not in (0, None):
            msg = f"the plot process stopped with exit code {code} (potential.png, waveform.png)"
        return msg

    def check(self, run: Run) -> None:
        if self._proc is not None and not self._proc.is_alive():
            self._proc.join()
            msg = self._collect()
            if msg:
                raise OutputError(msg)

    def finish(self, run: Run) -> None:
        if self._proc is None:
            return
        self._proc.join(timeout=300)
        if self._proc.is_alive() and hasattr(self._proc, "terminate"):
            self._proc.terminate()
            self._proc.join()
        msg = self._collect()
        if msg and run.status in ("completed", "running"):
            raise OutputError(msg)
