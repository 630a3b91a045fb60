"""VTK frames for ParaView: particles and the contact network (force chains) per frame.

``vtk/particles_NNNNN.vtu`` (position, radius, velocity, angular velocity, material, charge
where present, coordination) and ``vtk/contacts_NNNNN.vtu`` (one line per contact between the
two centres, with the normal force |e_n| and tangential force e_s in N), indexed by
``particles.pvd`` and ``contacts.pvd`` with the simulated times (:mod:`taichi_dem.vtk`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import vtk
from . import carry
from .base import Operation, OutputError, Run, Trigger


class VTKFrames(Operation):
    """Writes the particle and contact .vtu files and their .pvd indices every `period` steps."""

    files = ("vtk", "particles.pvd", "contacts.pvd")

    def __init__(self, period: int) -> None:
        self.trigger = Trigger(period=period, at_start=True, at_end=True)
        self.count = 0

    def attach(self, run: Run) -> None:
        d = run.out / "vtk"
        try:
            d.mkdir(exist_ok=True)
            self.pvd_p = self._index(run, "particles")
            self.pvd_c = self._index(run, "contacts")
        except OSError as exc:
            raise OutputError(f"writing {d}: {exc.strerror or exc}") from None

    def _index(self, run: Run, kind: str) -> vtk.PvdIndex:
        """The .pvd index of one kind of file; on a resumed run with the frames a run never
        stopped would have written before the checkpoint, renumbered to this run's period
        (:mod:`.carry`), and the later files removed. A damaged index is rebuilt from the
        files (a warning says so)."""
        path = run.out / f"{kind}.pvd"
        if not run.resumed:
            return vtk.PvdIndex(path)
        try:
            pvd = vtk.PvdIndex(path, resume=True)
        except ValueError as exc:
            run.warn(f"{path} could not be read ({exc}); rebuilt from the files in vtk/")
            pvd = vtk.PvdIndex(path)
        step, dt = run.sim.step_count, run.sim.scene.simulation.dt
        p_new = self.trigger.period
        p_old = carry.old_period(run, lambda s: s.output.frames, p_new)
        d = run.out / "vtk"
        found = {int(f.stem.split("_")[1]): f for f in d.glob(f"{kind}_*.vtu")}
        kept = carry.renumber(
            found, carry.index_map(run, p_old, p_new), lambda j: d / f"{kind}_{j:05d}.vtu"
        )
        pvd.entries = [(j * p_new * dt, f"vtk/{kept[j].name}") for j in sorted(kept)]
        pvd.truncate(step * dt)
        lack = carry.missing(set(kept), carry.first_index(step, p_new))
        if lack and kind == "particles":
            run.warn(
                f"vtk/ lacks {len(lack)} frames before step {step} (first missing: "
                f"{kind}_{lack[0]:05d}.vtu): the earlier run did not write them"
            )
        return pvd

    def act(self, run: Run) -> None:
        sim = run.sim
        st = sim.state()
        k = self.trigger.period and sim.step_count // self.trigger.period
        arrays: dict[str, Any] = {
            "radius": st["radius"],
            "velocity": np.stack([st["vx"], st["vy"]], 1),
            "omega": st["omega"],
            "material": st["material"].astype(np.int32),
            "coordination": st["contacts"].astype(np.int32),
        }
        if np.any(sim.model.charge != 0):
            arrays["charge"] = sim.model.charge
        c = sim.contacts()
        pts = np.stack([st["x"], st["y"]], 1)
        fp = run.out / "vtk" / f"particles_{k:05d}.vtu"
        fc = run.out / "vtk" / f"contacts_{k:05d}.vtu"
        try:
            vtk.write_particles_vtu(fp, st["x"], st["y"], arrays)
            vtk.write_contacts_vtu(
                fc,
                pts,
                c["i"],
                c["j"],
                {"normal_force": np.abs(c["en"]), "tangential_force": c["es"]},
            )
            self.pvd_p.add(sim.time, fp)
            self.pvd_c.add(sim.time, fc)
        except OSError as exc:
            raise OutputError(f"writing {fp}: {exc.strerror or exc}") from None
        self.count += 1

    def report(self, run: Run) -> dict[str, Any]:
        return {"vtk_frames": self.count}
