"""Analyzers: bed metrics of packing scenes, the development result of toner scenes."""

from __future__ import annotations

import csv
import io
import math
from typing import Any

from .. import toner, workers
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
    jobs: Any, errors: Any, own_process: bool, params: Any, v_low: float, waveform: Any, out: str
) -> None:
    """Plot worker (:func:`taichi_dem.workers.start`; matplotlib, no Taichi): potential.png
    and waveform.png, each written to a temporary name and renamed; an error goes back to
    the run as one line."""
    import os
    from pathlib import Path

    if own_process:
        workers.detach()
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
    beside the stepping loop (matplotlib and the field grid take ~1-2 s)."""

    trigger = Trigger(at_start=True)
    files = ("potential.png", "waveform.png")

    def __init__(self) -> None:
        self._worker: workers.Worker | None = None

    def act(self, run: Run) -> None:
        if run.resumed and (run.out / "waveform.png").exists():
            return
        sim = run.sim
        args = (sim.field_params, sim.scene.forces.electrostatic.v_low, sim.waveform, str(run.out))
        self._worker = workers.start(_field_plots_worker, args)

    def _collect(self, timeout_s: float) -> str | None:
        """Stop the plot worker; its error, if it had one."""
        assert self._worker is not None
        code = self._worker.stop(timeout_s)
        msg = self._worker.error()
        self._worker = None
        if msg is None and code != 0:
            msg = f"the plot process stopped with exit code {code} (potential.png, waveform.png)"
        return msg

    def check(self, run: Run) -> None:
        if self._worker is not None and not self._worker.alive():
            msg = self._collect(0.0)
            if msg:
                raise OutputError(msg)

    def finish(self, run: Run) -> None:
        if self._worker is None:
            return
        msg = self._collect(300.0)
        if msg and run.status in ("completed", "running"):
            raise OutputError(msg)
