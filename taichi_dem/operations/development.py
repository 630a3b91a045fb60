"""development.csv and development.png: developed toner on the image areas and fog against time.

Every sample the fate of each toner (:func:`taichi_dem.toner.fates`) is counted: developed
(on the OPC inside an image area), fog (on the OPC outside), in flight, on the roll, lost;
with ``forces.space_charge.depth`` D also as mass per area, sum m / (length of x * D) in
kg/m^2 (each disc stands for a row of toner along z spaced D). The plot draws the developed
mass per area on the image areas and the fog against time with the space-charge limit of a
uniform layer, M/A = sqrt(2 eps0 dV rho_layer / (Q/M)) (:func:`taichi_dem.toner.
limit_mass_per_area`), at the mean bias of the roll voltage over the 0 V image and at its
high level; without a depth it draws counts. A resumed run keeps the rows up to its step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import toner
from .base import CsvSeries, Operation, OutputError, Run, Trigger

HEADER = [
    "time_s", "step", "developed_count", "developed_mass_kg", "developed_kg_m2",
    "fog_count", "fog_mass_kg", "fog_kg_m2", "in_flight", "on_roll", "lost",
]  # fmt: skip
#: kg/m^2 to mg/cm^2
MG_CM2 = 100.0


class DevelopmentSeries(Operation):
    """Counts and masses (per area) of developed toner and fog every `period` steps."""

    files = ("development.csv", "development.png")

    def __init__(self, period: int) -> None:
        self.trigger = Trigger(period=period, at_start=True, at_end=True)
        self.rows: list[list[str]] = []
        self._series = CsvSeries("development.csv", HEADER, period)

    def attach(self, run: Run) -> None:
        self.rows = self._series.open(run)
        self.areas = toner.areas(run.sim)

    def act(self, run: Run) -> None:
        sim = run.sim
        f = toner.fates(sim)
        a = self.areas

        def per_area(mass: float, image: bool) -> str:
            v = a.per_area(mass, image)
            return "" if v is None else f"{v:.9g}"

        dev, fog = f.mass_of("developed"), f.mass_of("fog")
        row = [
            f"{sim.time:.9g}", str(sim.step_count),
            str(f.count("developed")), f"{dev:.9g}", per_area(dev, True),
            str(f.count("fog")), f"{fog:.9g}", per_area(fog, False),
            str(f.count("in_flight")), str(f.count("on_roll")), str(f.count("lost")),
        ]  # fmt: skip
        self.rows.append(row)
        self._series.write(run, row)

    def finish(self, run: Run) -> None:
        self._series.close()

    def report(self, run: Run) -> dict[str, Any]:
        sim = run.sim
        w = sim.waveform
        limits = {
            "mean_bias_V": w.mean_V,
            "limit_mean_bias_kg_m2": toner.limit_mass_per_area(sim, w.mean_V),
            "limit_v_high_kg_m2": toner.limit_mass_per_area(sim, w.v_high_V),
        }
        if self.rows:
            try:
                plot_development(self.rows, limits, sim, run.out / "development.png")
            except OSError as exc:
                raise OutputError(f"writing {run.out / 'development.png'}: {exc}") from None
        return {"development_limits": limits}


def plot_development(rows: list[list[str]], limits: dict[str, Any], sim: Any, path: Path) -> None:
    """development.png from the rows of development.csv (see the module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    col = {k: i for i, k in enumerate(HEADER)}
    t = [float(r[col["time_s"]]) * 1e6 for r in rows]
    per_area = all(r[col["developed_kg_m2"]] != "" for r in rows)
    fig = Figure(figsize=(7.0, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    w = sim.waveform
    period = w.period_s * 1e6
    switch = (w.duty if w.high_first else 1.0 - w.duty) * period
    k = 0
    while k * period < t[-1]:  # shade the v_high parts of the roll voltage
        lo = k * period if w.high_first else k * period + switch
        hi = k * period + switch if w.high_first else (k + 1) * period
        ax.axvspan(lo, min(hi, t[-1]), color="0.92", lw=0)
        k += 1
    if per_area:
        dev = [float(r[col["developed_kg_m2"]]) * MG_CM2 for r in rows]
        fog = [float(r[col["fog_kg_m2"]]) * MG_CM2 for r in rows]
        ax.plot(t, dev, color="C0", lw=1.5, label="developed (image areas)")
        ax.plot(t, fog, color="C3", lw=1.2, ls="--", label="fog (non-image OPC)")
        for key, style, what in (
            ("limit_mean_bias_kg_m2", ":", f"limit at the mean bias {w.mean_V:g} V"),
            ("limit_v_high_kg_m2", "-.", f"limit at v_high {w.v_high_V:g} V"),
        ):
            v = limits.get(key)
            if v is not None:
                ax.axhline(v * MG_CM2, color="k", ls=style, lw=1.0, label=what)
        ax.set_ylabel(r"mass per area [mg/cm$^2$]")
        ax.set_ylim(bottom=0.0)
    else:
        ax.plot(t, [int(r[col["developed_count"]]) for r in rows], label="developed (count)")
        ax.plot(t, [int(r[col["fog_count"]]) for r in rows], ls="--", label="fog (count)")
        ax.set_ylabel("toner (no forces.space_charge.depth: no mass per area)")
    ax.set_xlim(0.0, t[-1])
    ax.set_xlabel(r"t [$\mu$s]  (shaded: roll at v_high)")
    sc = sim.scene.forces.space_charge
    state = "space charge off" if sc is None or not sc.enabled else "space charge on"
    ax.set_title(f"{sim.scene.name}: development against time ({sim.n} toner, {state})",
                 fontsize=9)  # fmt: skip
    ax.legend(loc="best", fontsize=7)
    fig.savefig(path, dpi=150, bbox_inches="tight")
