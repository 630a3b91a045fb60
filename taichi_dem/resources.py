"""Memory estimate of a scene, made before anything is allocated or generated.

The particle count comes from the scene's groups (pour/layer counts, list items, csv rows),
the bytes per particle from the arrays a run allocates (device state and its guard snapshot,
model, neighbour tables at their initial capacity, scratch, host copies), so a scene too big
for the machine is refused in a moment with the estimate instead of swapping for minutes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .arrays import N_KIN, N_PROP, N_QMAT


class ResourceError(RuntimeError):
    """The scene needs more memory than the machine has available."""


@dataclass
class MemoryEstimate:
    """Bytes a run of the scene needs (device arrays, host copies) and what is available."""

    particles: int
    bytes_total: int
    bytes_per_particle: float
    available: int | None

    def text(self) -> str:
        avail = f"{self.available / 2**30:.1f} GiB" if self.available else "unknown"
        return (
            f"{self.particles:,} particles need about {self.bytes_total / 2**30:.2f} GiB "
            f"({self.bytes_per_particle:.0f} B per particle; available {avail})"
        )


def particle_count(scene: Any) -> int:
    """Particles the scene will make (csv files: their data rows)."""
    n = 0
    for g in scene.particles:
        if g.kind in ("pour", "layer"):
            n += int(g.count or 0)
        elif g.kind == "list":
            n += len(g.items or [])
        else:
            f = Path(g.file)
            if not f.is_absolute():
                f = Path(scene.base_dir) / f
            try:
                with f.open("rb") as fh:
                    n += max(sum(1 for line in fh if line.strip()) - 1, 0)
            except OSError:
                pass  # reported when the particles are read
    return n


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where unknown)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def estimate(scene: Any, n_slots: int = 3) -> MemoryEstimate:
    """Memory of a run of scene (n_slots: contact history width incl. the active flag)."""
    n = particle_count(scene)
    r = 4 if scene.simulation.precision == "float32" else 8
    cap = scene.contact.capacity
    wcap = 4
    walls = len(scene.all_walls())
    state = (N_KIN + 2) * r + 2 * r * max(min(walls, 16), 1)  # kin, xref, first
    state += 2 * 4 + 2 * cap * (4 + n_slots * r)  # pair table, two layers
    state += (2 * 4 + 2 * wcap * (4 + n_slots * r)) if walls else 0
    guard = state if scene.simulation.guard else 0  # the snapshot the guard restores from
    model = (N_PROP + N_QMAT) * r  # prop, qmat
    scratch = 3 * 4  # pcell: cell of each particle, sorted order, strips' index order
    host = 9 * 8 + 5 * 8 + 2 * 5 * 8  # particle arrays, model arrays, reading copies
    per = state + guard + model + scratch + host
    cells = 3 * 4 * max(4_000_000, 4 * n)
    total = int(n * per + min(cells, 3 * 4 * 4_000_000 + 12 * 4 * n))
    return MemoryEstimate(n, total, per, available_memory())


def check(scene: Any, **kw: Any) -> MemoryEstimate:
    """The estimate; ResourceError when it exceeds 90 % of the available memory."""
    est = estimate(scene, **kw)
    if est.available is not None and est.bytes_total > 0.9 * est.available:
        raise ResourceError(
            f"the scene is too large for this machine: {est.text()}; reduce the particle "
            "count or run on a machine with more memory"
        )
    return est
