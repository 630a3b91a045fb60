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

import math
from pathlib import Path
from typing import Any

from .. import development_limits, toner
from .base import CsvSeries, Operation, OutputError, Run, Trigger

HEADER = [
    "time_s", "step", "developed_count", "developed_mass_kg", "developed_kg_m2",
    "fog_count", "fog_mass_kg", "fog_kg_m2", "in_flight", "on_roll", "lost",
    "top_field_V_m", "drive_V_m", "layer_cancels", "roll_above", "roll_detachable", "limit",
]  # fmt: skip
#: the limit column's codes (taichi_dem.development_limits: over the image areas, the most
#: frequent)
LIMIT_CODES = {"time": 0, "supply": 1, "space charge": 2}
#: kg/m^2 to mg/cm^2
MG_CM2 = 100.0


class DevelopmentSeries(Operation):
    """Counts and masses (per area) of developed toner and fog every `period` steps."""

    files = ("development.csv", "development.png", "development_areas.csv",
             "development_areas.png")  # fmt: skip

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
        lims = development_limits.area_limits(sim, f)
        self.limits = lims
        names = [lim.limit for lim in lims]
        top = max(set(names), key=names.count) if names else "time"
        row = [
            f"{sim.time:.9g}", str(sim.step_count),
            str(f.count("developed")), f"{dev:.9g}", per_area(dev, True),
            str(f.count("fog")), f"{fog:.9g}", per_area(fog, False),
            str(f.count("in_flight")), str(f.count("on_roll")), str(f.count("lost")),
            f"{_mean(lim.total_V_m for lim in lims):.6g}",
            f"{_mean(lim.drive_V_m for lim in lims):.6g}",
            f"{_mean(lim.layer_cancels for lim in lims):.6g}",
            str(sum(lim.on_roll for lim in lims)), str(sum(lim.roll_detachable for lim in lims)),
            str(LIMIT_CODES[top]),
        ]  # fmt: skip
        self.rows.append(row)
        self._series.write(run, row)

    def finish(self, run: Run) -> None:
        self._series.close()

    def report(self, run: Run) -> dict[str, Any]:
        sim = run.sim
        w = sim.waveform
        limits: dict[str, Any] = {
            "mean_bias_V": w.mean_V,
            "limit_mean_bias_kg_m2": toner.limit_mass_per_area(sim, w.mean_V),
            "limit_v_high_kg_m2": toner.limit_mass_per_area(sim, w.v_high_V),
            **toner.areal_densities(sim),
        }
        lims = getattr(self, "limits", None) or development_limits.area_limits(sim)
        limits["areas"] = development_limits.summary(lims)
        limits["probe_heights"] = "a test toner of the mean radius resting on the layer"
        limits["at_roll_voltage_V"] = sim.scene.forces.electrostatic.v_high
        if self.rows:
            try:
                plot_development(self.rows, limits, sim, run.out / "development.png")
                if len(lims) > 1:
                    write_areas(lims, sim, run.out)
            except OSError as exc:
                raise OutputError(f"writing in {run.out}: {exc}") from None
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
    dc = w.v_high_V == w.v_low_V or w.duty in (0.0, 1.0)
    k = 0
    while not dc and k * period < t[-1]:  # shade the v_high parts of the roll voltage
        lo = k * period if w.high_first else k * period + switch
        hi = k * period + switch if w.high_first else (k + 1) * period
        ax.axvspan(lo, min(hi, t[-1]), color="0.92", lw=0)
        k += 1
    if per_area:
        dev = [float(r[col["developed_kg_m2"]]) * MG_CM2 for r in rows]
        fog = [float(r[col["fog_kg_m2"]]) * MG_CM2 for r in rows]
        ax.plot(t, dev, color="C0", lw=1.5, label="developed (image areas)")
        ax.plot(t, fog, color="C3", lw=1.2, ls="--", label="fog (non-image OPC)")
        marks = [
            ("limit_v_high_kg_m2", "-.", f"limit of a uniform layer at v_high {w.v_high_V:g} V")
        ]
        if dc:
            bias = w.mean_V
            marks = [
                ("limit_mean_bias_kg_m2", "-.", f"limit of a uniform layer at {bias:g} V (DC)")
            ]
        else:
            mean = f"limit of a uniform layer at the mean bias {w.mean_V:g} V"
            marks.insert(0, ("limit_mean_bias_kg_m2", ":", mean))
        for key, style, what in marks:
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
    ax.set_xlabel(r"t [$\mu$s]" + ("  (DC roll)" if dc else "  (shaded: roll at v_high)"))
    sc = sim.scene.forces.space_charge
    state = "space charge off"
    if sc is not None and sc.enabled:
        state = f"space charge on ({sc.charges})"
    title = f"{sim.scene.name}: development against time ({sim.n} toner, {state})"
    sup = limits.get("supply_kg_m2")
    if sup is not None:
        title += (f"\nsupply {sup * MG_CM2:.3g} mg/cm$^2$ ({limits['supply_toner_per_mm2']:.3g} "
                  f"toner/mm$^2$), each disc a row of toner {limits['depth_m'] * 1e6:.3g} "
                  r"$\mu$m apart along z")  # fmt: skip
    ax.set_title(title, fontsize=8)
    ax.legend(loc="best", fontsize=7)
    fig.savefig(path, dpi=150, bbox_inches="tight")


def _mean(values: Any) -> float:
    v = [x for x in values if x == x]
    return sum(v) / len(v) if v else float("nan")


def write_areas(lims: list[Any], sim: Any, out: Path) -> None:
    """development_areas.csv and .png: the developed mass per area of each image area of the
    latent image against its width, with its limit (taichi_dem.development_limits) and the
    counting error of the mass per area, M/A / sqrt(n) for n developed toner."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..latent_image import INCH_M

    li = sim.scene.forces.electrostatic.latent_image
    dpi = float(li.dpi) if li is not None and li.dpi is not None else 600.0
    px = INCH_M / dpi
    solid = None
    if li is not None and li.kind == "lines" and li.solid_width:
        solid = len(lims) - 1  # lines_layout puts the solid area last

    def name(lim: Any) -> str:
        if lim.area == solid:
            return "solid"
        return f"{lim.width_m / px:.3g} px" if li is not None and li.kind == "lines" else ""

    def count_error(lim: Any) -> float | None:
        if lim.developed_kg_m2 is None or lim.developed == 0:
            return None
        return lim.developed_kg_m2 * MG_CM2 / math.sqrt(lim.developed)

    lines = ["area,start_m,end_m,width_m,width_px,developed,developed_mg_cm2,"
             "count_error_mg_cm2,layer_top_m,drive_V_m,total_V_m,layer_cancels,on_roll,"
             "roll_detachable,limit"]  # fmt: skip
    for lim in lims:
        mg = "" if lim.developed_kg_m2 is None else f"{lim.developed_kg_m2 * MG_CM2:.6g}"
        err = count_error(lim)
        lines.append(
            f"{lim.area},{lim.start_m:.9g},{lim.end_m:.9g},{lim.width_m:.9g},"
            f"{lim.width_m / px:.4g},{lim.developed},{mg},"
            f"{'' if err is None else f'{err:.3g}'},{lim.layer_top_m:.6g},"
            f"{lim.drive_V_m:.6g},{lim.total_V_m:.6g},{lim.layer_cancels:.6g},{lim.on_roll},"
            f"{lim.roll_detachable},{lim.limit}"
        )
    (out / "development_areas.csv").write_text("\n".join(lines) + "\n")
    if any(lim.developed_kg_m2 is None for lim in lims):
        return
    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    w = [lim.width_m * 1e6 for lim in lims]
    m = [lim.developed_kg_m2 * MG_CM2 for lim in lims]
    e = [count_error(lim) or 0.0 for lim in lims]
    ax.errorbar(w, m, yerr=e, fmt="o-", color="C0", capsize=3, lw=1.2,
                label=r"developed (error bars: counting, $M/A/\sqrt{n}$)")  # fmt: skip
    sup = toner.areal_densities(sim).get("supply_kg_m2")
    if sup is not None:
        ax.axhline(sup * MG_CM2, color="0.4", ls="--", lw=1.0,
                   label=f"supply on the roll, {sup * MG_CM2:.3g} mg/cm$^2$")  # fmt: skip
    crowded = False
    for i, (lim, wx, my, ey) in enumerate(zip(lims, w, m, e)):
        text = f"{name(lim)}\n{lim.developed} toner\n{lim.limit}".lstrip("\n")
        if i > 0 and wx / w[i - 1] < 1.6:  # too close to the previous point: to the right
            crowded = True
            ax.annotate(text, (wx, my), fontsize=7, ha="left", va="center",
                        textcoords="offset points", xytext=(8, 0))  # fmt: skip
        else:
            ax.annotate(text, (wx, my + ey), fontsize=7, ha="center", va="bottom",
                        textcoords="offset points", xytext=(0, 3))  # fmt: skip
    ax.set_xscale("log")
    ax.set_xticks(w)
    ax.set_xticklabels([f"{wx:.0f}" for wx in w], fontsize=8)
    ax.minorticks_off()
    ax.set_xlim(min(w) / 1.3, max(w) * (2.0 if crowded else 1.3))
    ax.set_xlabel(rf"width of the image area [$\mu$m] (1 px = {px * 1e6:.2f} $\mu$m at "
                  rf"{dpi:g} dpi)")  # fmt: skip
    ax.set_ylabel(r"developed mass per area [mg/cm$^2$]")
    top = max([a + b for a, b in zip(m, e)] + [sup * MG_CM2 if sup is not None else 0.0])
    ax.set_ylim(0.0, 1.3 * top if top > 0 else 1.0)
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(f"{sim.scene.name}: developed mass per area against width, t = "
                 rf"{sim.time * 1e6:.0f} $\mu$s" "\n(label: developed toner and what limits "
                 "development there)", fontsize=9)  # fmt: skip
    fig.savefig(out / "development_areas.png", dpi=150, bbox_inches="tight")
