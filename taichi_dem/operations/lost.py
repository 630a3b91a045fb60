"""Lost particles: those whose centre leaves the region where the scene's physics holds.

- beyond a side of the domain the scene gives (``domain.xmin`` / ``xmax`` unless periodic,
  ``ymin``, ``ymax``): outside the simulated box (binning clamps it into the edge cells, the
  frames crop it);
- outside the development gap ``0 <= y <= forces.electrostatic.gap`` of an enabled field
  (the field of Eqs. 32-38 is clamped there, the electrode images assume the gap);
- behind a half-plane wall (its centre on the far side: it went through, and the wall's
  contact pushes it the wrong way).

Checked from the positions at every time-series sample, as LAMMPS checks for lost atoms at
its thermo output. A particle counts once, from the first sample that finds it; the summary
lists the count by reason (``lost_particles``) and a warning names the first. With
``simulation.guard`` the run stops at that sample, as LAMMPS stops on lost atoms (its default
``thermo_modify lost error``): :class:`LostParticlesError`, exit code 3.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..walls import HALFPLANE
from .base import Operation, Run, Trigger

REASONS = ("outside_domain", "outside_gap", "behind_wall")


class LostParticlesError(RuntimeError):
    """The guard stopped the run: particles left the region the physics holds in."""


class LostParticles(Operation):
    """Counts particles outside the domain, the gap or behind a wall every `period` steps."""

    def __init__(self, period: int) -> None:
        self.trigger = Trigger(period=period, at_start=True, at_end=True)
        self.first: dict[str, tuple[int, int, str]] = {}  # reason -> (step, particle, where)
        self.counts: dict[str, int] = {}
        self.lost: np.ndarray | None = None

    def _where(self, sim: Any, x: np.ndarray, y: np.ndarray) -> dict[str, tuple[Any, Any]]:
        """Per reason: (mask of the particles it finds, a function naming one of them)."""
        s = sim.scene
        d = s.domain
        out: dict[str, tuple[Any, Any]] = {}
        sides = [("xmin", x, -1), ("xmax", x, 1), ("ymin", y, -1), ("ymax", y, 1)]
        if d.periodic_x:
            sides = sides[2:]
        mask = np.zeros(x.size, bool)
        names: list[tuple[np.ndarray, str]] = []
        for key, v, sign in sides:
            edge = getattr(d, key)
            if edge is None:
                continue
            beyond = (v - edge) * sign > 0
            mask |= beyond
            names.append((beyond, f"{'below' if sign < 0 else 'above'} domain.{key} = {edge:g} m"))
        if names:
            out["outside_domain"] = (mask, lambda q: next(t for m, t in names if m[q]))
        es = s.forces.electrostatic
        if es is not None and es.enabled:
            h = es.gap
            gap = (y < -1e-9 * h) | (y > h * (1 + 1e-9))
            out["outside_gap"] = (
                gap,
                lambda q: f"outside the gap 0 <= y <= forces.electrostatic.gap = {h:g} m",
            )
        w = sim.walls
        hp = [k for k in range(w.n) if w.kind[k] == HALFPLANE]
        if hp:
            # signed distance to each half-plane, (p - point) . normal (the half-planes only:
            # a scene of many segments would make the full (n, walls) table large)
            g = np.stack([(x - w.a[k, 0]) * w.b[k, 0] + (y - w.a[k, 1]) * w.b[k, 1] for k in hp], 1)
            behind = (g < 0).any(axis=1)

            def wall(q: int) -> str:
                return f"behind the wall {w.labels[hp[int(np.argmax(g[q] < 0))]]}"

            out["behind_wall"] = (behind, wall)
        return out

    def act(self, run: Run) -> None:
        sim = run.sim
        k = sim.kinematics()
        x, y = k[:, 0], k[:, 1]
        if self.lost is None:
            self.lost = np.zeros(sim.n, bool)
        new_any = None
        for reason, (mask, name) in self._where(sim, x, y).items():
            new = mask & ~self.lost
            if not new.any():
                continue
            q = int(np.argmax(new))
            if reason not in self.first:
                self.first[reason] = (sim.step_count, q, name(q))
            self.counts[reason] = self.counts.get(reason, 0) + int(new.sum())
            self.lost |= new
            new_any = new_any or (reason, q, name(q), (float(x[q]), float(y[q])))
        if new_any is not None and sim.scene.simulation.guard:
            reason, q, where, (px, py) = new_any
            n = int(self.lost.sum())
            raise LostParticlesError(
                f"lost particles: {n} of {sim.n} left the region the physics holds in by "
                f"step {sim.step_count} (t = {sim.time:.6g} s); particle {q} at ({px:.4g}, "
                f"{py:.4g}) is {where}; close the domain with walls, enlarge it, or set "
                "simulation.guard: false to count them and go on"
            )

    def report(self, run: Run) -> dict[str, Any]:
        counts = self.counts
        total = int(self.lost.sum()) if self.lost is not None else 0
        if total and not run.sim.scene.simulation.guard:
            reason = min(self.first, key=lambda r: self.first[r][0])
            step, q, where = self.first[reason]
            run.warn(
                f"{total} of {run.sim.n} particles left the region the physics holds in "
                f"(first: particle {q} at step {step}, {where}); they are counted in "
                "summary.json lost_particles"
            )
        out: dict[str, Any] = {"count": total}
        out.update({r: int(counts.get(r, 0)) for r in REASONS})
        if self.first:
            reason = min(self.first, key=lambda r: self.first[r][0])
            out["first_step"], out["first_particle"], out["first_where"] = self.first[reason]
        return {"lost_particles": out}
