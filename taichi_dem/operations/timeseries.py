"""timeseries.csv: time, step, kinetic energy, contacts, largest overlap / radius, per sample.

Rows are flushed as they are written (a failed run keeps them); a resumed run keeps the rows
before its checkpoint's step at its own sample period (:class:`.base.CsvSeries`). Also
watches the kinetic energy: growth far beyond what the scene's forces can supply (a run that
diverges without the blow-up guard) becomes a warning.
"""

from __future__ import annotations

from typing import Any

from .base import CsvSeries, Operation, Run, Trigger

HEADER = ["time_s", "step", "kinetic_energy_J", "contacts", "max_overlap_over_radius"]


def energy_scale(sim: Any) -> float:
    """An upper bound (J) of the kinetic energy the scene's forces can supply from sim's
    state: :func:`taichi_dem.energy_bound.energy_bound` (kinetic energy, gravity, the field,
    the elastic energy of the overlaps, adhesion, the toner's own field)."""
    from ..energy_bound import energy_bound

    return energy_bound(sim)


class TimeSeries(Operation):
    """Samples kinetic energy, contacts and the largest overlap every `period` steps."""

    files = ("timeseries.csv",)

    def __init__(self, period: int) -> None:
        self.trigger = Trigger(period=period, at_start=True, at_end=True)
        self.max_overlap = 0.0
        self.max_energy = 0.0
        self._series = CsvSeries("timeseries.csv", HEADER, period)

    def attach(self, run: Run) -> None:
        kept = self._series.open(run)
        # a resumed run's largest overlap and energy include the samples it keeps
        self.max_energy = max([float(r[2]) for r in kept], default=0.0)
        self.max_overlap = max([float(r[4]) for r in kept], default=0.0)
        self.scale = energy_scale(run.sim)

    def act(self, run: Run) -> None:
        sim = run.sim
        d = sim.diagnostics()
        ke = sim.kinetic_energy()
        self.max_overlap = max(self.max_overlap, d["max_overlap_ratio"])
        self.max_energy = max(self.max_energy, ke)
        self._series.write(
            run,
            [
                f"{sim.time:.9g}",
                sim.step_count,
                f"{ke:.9g}",
                d["contacts"],
                f"{d['max_overlap_ratio']:.6g}",
            ],
        )

    def finish(self, run: Run) -> None:
        self._series.close()

    def report(self, run: Run) -> dict[str, Any]:
        c = run.sim.scene.contact
        if self.max_overlap > c.max_overlap_ratio:
            run.warn(
                f"largest overlap / radius {self.max_overlap:.3g} exceeded "
                f"contact.max_overlap_ratio = {c.max_overlap_ratio}, the overlap the dt limit "
                "assumes; consider a smaller dt"
            )
        if self.max_energy > 10.0 * self.scale:
            guard = "" if run.sim.scene.simulation.guard else " (simulation.guard is off)"
            factor = self.max_energy / self.scale
            run.warn(
                f"the kinetic energy reached {self.max_energy:.3g} J, {factor:.3g} times what "
                f"the scene's forces can supply ({self.scale:.3g} J): the run diverged{guard}; "
                "reduce simulation.dt"
            )
        return {
            "max_overlap_over_radius": self.max_overlap,
            "max_kinetic_energy_J": self.max_energy,
        }
