"""The Python API: load a scene, advance it, read its state as numpy arrays.

>>> from taichi_dem import Simulation
>>> sim = Simulation("configs/packing.yaml", overrides=["simulation.end_time=0.01"])
>>> sim.advance(1000)
>>> state = sim.state()          # dict of numpy arrays: x, y, vx, vy, omega, radius, ...

A simulation is a :class:`~taichi_dem.model.Model` (static data), a
:class:`~taichi_dem.state.State` (what steps change) and the compiled
:class:`~taichi_dem.engine.Engine` of its :class:`~taichi_dem.model.Structure`, shared by every
simulation of that structure in the process.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import flags as P
from . import integrate, partition, tables
from .checks import check_friction, check_particles
from .config import SceneConfig, SceneError, load_scene, scene_warnings
from .config.scene import PARALLEL_FROM, PARALLEL_FROM_STAGED
from .contact_counts import COUNT_ARRAYS
from .engine import Engine, engine_for
from .generate import ParticleArrays, build_particles_and_rng
from .integrate import BLOWUP_WALL
from .kernels import bundle_args
from .model import Model, Structure, components, mass_and_inertia
from .runtime import current_arch, current_precision, generation, init_taichi, threads_or_cores
from .stability import stability_limit
from .state import Capacity, Scratch, State
from .toner import resolve_depth
from .walls import WallSet

__all__ = ["BlowUpError", "CapacityError", "Simulation", "StabilityLimit", "mass_and_inertia"]

#: a fused launch is sized to take about this long (s): Ctrl-C and checkpoints act within it
LAUNCH_SECONDS = 0.25
#: the guard's restore point is refreshed at most this often (s of wall time)
SNAPSHOT_SECONDS = 1.0


class BlowUpError(RuntimeError):
    """The blow-up guard stopped the run (NaN/inf, a particle moving more than its radius in
    one step, or a particle centre passing through a wall)."""

    def __init__(self, message: str, step: int, particle: int, values: dict[str, float]):
        super().__init__(message)
        self.step = step
        self.particle = particle
        self.values = values


class CapacityError(RuntimeError):
    """A contact table would have to grow beyond contact.max_capacity."""


@dataclass
class StabilityLimit:
    """The dt limit of the stiffest contact mode of a scene (binary contact, s)."""

    dt_limit: float
    mode: str  # which contact and mode sets it


def scene_box(
    scene: SceneConfig, p: ParticleArrays, walls: WallSet
) -> tuple[float, float, float, float]:
    """(xlo, xhi, ylo, yhi) of the binning and drawing box, m: the domain where given, else
    the extent of particles and walls."""
    d = scene.domain
    pts = walls.extent_points()
    xs = np.concatenate([p.x - p.radius, p.x + p.radius, pts[:, 0]])
    ys = np.concatenate([p.y - p.radius, p.y + p.radius, pts[:, 1]])
    if scene.vessel is not None:
        xs = np.concatenate([xs, [scene.vessel.xmin, scene.vessel.xmax]])
    return (
        d.xmin if d.xmin is not None else float(xs.min()),
        d.xmax if d.xmax is not None else float(xs.max()),
        d.ymin if d.ymin is not None else float(ys.min()),
        d.ymax if d.ymax is not None else float(ys.max()),
    )


def precision_warnings(scene: SceneConfig, lattice_m: float, r_min: float) -> list[str]:
    """Why float32 positions may not resolve the scene. float32 keeps positions relative to
    lattice points lattice_m apart (see :mod:`taichi_dem.partition`), so the spacing of
    float32 numbers at twice the lattice spacing (the largest relative coordinate) is what
    overlaps and slow moves are resolved to; it must stay below 1e-3 of the smallest radius
    (a size ratio of about 3000)."""
    if scene.simulation.precision != "float32":
        return []
    spacing = float(np.spacing(np.float32(2.0 * lattice_m)))
    if spacing <= 1e-3 * r_min:
        return []
    return [
        f"float32 positions are resolved to {spacing:.3g} m (relative to lattice points "
        f"{lattice_m:g} m apart, set by the largest radius), more than 1e-3 of the smallest "
        f"radius ({r_min:g} m): overlaps and slow moves of the small particles are not "
        "resolved; use simulation.precision: float64"
    ]


def per_step_stage(scene: SceneConfig) -> bool:
    """Whether a force of the scene has a per-step stage of its own loops (the space
    charge enabled), which keeps the parallel layout on a kernel launch per step."""
    sc = scene.forces.space_charge
    return sc is not None and bool(sc.enabled)


def auto_layout(arch: str, n: int, threads: int | None, per_step_stage: bool = False) -> str:
    """The layout of ``simulation.mode: auto``: GPUs need the parallel layout; on CPUs it pays
    only with several threads and enough particles (PARALLEL_FROM), and on one thread the
    fused layout is faster at every size. per_step_stage: the scene has a force with a
    per-step stage of its own loops (the space charge), which keeps the parallel layout on
    a kernel launch per step: its rule is PARALLEL_FROM_STAGED."""
    if arch != "cpu":
        return "parallel"
    start = PARALLEL_FROM_STAGED if per_step_stage else PARALLEL_FROM
    return "parallel" if threads_or_cores(threads) >= 2 and n >= start else "fused"


class Simulation:
    """A scene loaded into Taichi arrays, ready to step.

    scene: a :class:`SceneConfig`, a YAML path or a dict; overrides: ``key.path=value``
    strings; arch: Taichi backend ('cpu', 'gpu', 'cuda', 'vulkan'); threads: CPU threads;
    particles: ready-made :class:`ParticleArrays` replacing the scene's particle groups (for
    scripts that build large sets with numpy).
    """

    def __init__(
        self,
        scene: SceneConfig | str | Path | dict[str, Any],
        overrides: list[str] | None = None,
        arch: str = "cpu",
        threads: int | None = None,
        particles: ParticleArrays | None = None,
    ) -> None:
        t0 = time.perf_counter()
        if not isinstance(scene, SceneConfig):
            scene = load_scene(scene, overrides)
        elif overrides:
            raise ValueError("overrides apply when loading; pass a path or dict")
        self.scene = scene
        sim = scene.simulation
        #: state of the random generator after drawing the particles (None: given particles)
        self.rng_state: dict | None = None
        if particles is None:
            from .resources import check as check_memory

            check_memory(scene)
            particles, self.rng_state = build_particles_and_rng(scene)
        self.particles = particles
        resolve_depth(scene, particles)  # forces.space_charge.supply_mass_per_area -> depth
        self.walls = WallSet.from_scene(scene, list(scene.materials))
        check_particles(scene, self.particles, self.walls)
        check_friction(scene, self.particles, self.walls)
        n = self.particles.n
        if sim.mode == "auto":
            self.mode = auto_layout(arch, n, threads, per_step_stage(scene))
        else:
            self.mode = sim.mode
        self.box = scene_box(scene, self.particles, self.walls)
        rmax = float(self.particles.radius.max())
        skin = scene.contact.skin * rmax
        grid = partition.grid_layout(self.box, 2.0 * rmax + skin, scene.domain.periodic_x, n)
        if arch == "cpu" and self.mode == "parallel":
            grid = partition.strips(grid)
        colours = partition.colours(grid) if self.mode == "parallel" else 4  # fused: no colours
        self.structure = Structure.of(
            scene, self.mode, self.walls.n, self.particles.material, colours
        )
        comps = components(self.structure)
        comps.contact.check(scene)
        self.model = Model.build(comps, scene, self.particles, self.walls, grid, skin)
        dt_lim, what = stability_limit(self.model)
        self.limit = StabilityLimit(dt_lim, what)
        if sim.dt > dt_lim and not sim.allow_unstable_dt:
            raise SceneError(
                "simulation.dt",
                f"got {sim.dt:g} s; the contact stability limit is {dt_lim:.4g} s ({what}); "
                f"use dt <= {dt_lim:.4g} or set simulation.allow_unstable_dt: true",
            )
        self.warnings = scene_warnings(scene) + precision_warnings(
            scene, self.model.lattice, float(self.particles.radius.min())
        )
        self.arch = init_taichi(arch, sim.precision, threads)
        self._generation = generation()
        self.threads = threads
        c = scene.contact
        cap = Capacity(c.capacity, min(4, c.max_capacity))
        self.model.set_capacity(cap.pairs, cap.walls)
        self.model.upload()
        self._st = State.allocate(self.model, cap)
        integrate.init(self._st)
        self.scratch = Scratch.allocate(self.model, cap, self.mode == "parallel")
        t1 = time.perf_counter()
        self.engine: Engine = engine_for(self.structure)
        self._args = self.engine.args(self.model, self.st, self.scratch)
        self.growths = 0
        self._snap: State | None = None
        self._snap_time = 0.0
        self._launch_steps = max(1, int(2e6 / max(n, 1)))
        self.setup_seconds = t1 - t0

    # ------------------------------------------------------------------ properties

    @property
    def st(self) -> State:
        """The device state; refused once Taichi was re-initialised (its arrays are gone)."""
        if self._generation != generation():
            raise RuntimeError(
                f"this Simulation ({self.arch}, {self.scene.simulation.precision}) can no longer "
                f"be used: a later Simulation re-initialised Taichi for another arch, "
                f"precision or thread count ({current_arch()}, {current_precision()}), which "
                "released its arrays; keep one arch and precision per process, or save_state() "
                "before and load_state() into a new Simulation after"
            )
        return self._st

    @property
    def time(self) -> float:
        """Simulated time in s."""
        return self.st.step * self.scene.simulation.dt

    @property
    def step_count(self) -> int:
        """Steps completed."""
        return self.st.step

    @property
    def n(self) -> int:
        return self.particles.n

    @property
    def rebuilds(self) -> int:
        """Neighbour-table builds so far."""
        return self.st.rebuilds

    @property
    def capacity(self) -> int:
        """Pair slots per particle in the contact table."""
        return self.st.capacity.pairs

    @property
    def field_params(self) -> Any:
        from .forces import field_params

        return field_params(self.scene)

    @property
    def waveform(self) -> Any:
        from .forces import waveform

        return waveform(self.scene)

    # ------------------------------------------------------------------ stepping

    def advance(self, nsteps: int, should_stop: Callable[[], bool] | None = None) -> None:
        """Advance nsteps steps (any number: launches are sized to a fraction of a second),
        growing the contact tables on overflow. should_stop: checked between launches; when
        it returns True, return early (the state is that of a whole step, step_count tells
        which).

        Raises :class:`BlowUpError` when the guard fires (the whole state, contact history
        included, is then that of the step before the failing one) and
        :class:`CapacityError` when a table cannot grow.
        """
        left = int(nsteps)
        guard = self.structure.guard or self.structure.has_walls  # both can stop a run
        while left > 0:
            if should_stop is not None and should_stop():
                return
            chunk = min(left, self._launch_steps, 1 << 30)
            now = time.perf_counter()
            if guard and (self._snap is None or now - self._snap_time > SNAPSHOT_SECONDS):
                # the restore point of the guard: a blow-up replays from here to the step
                # before the failing one (deterministic), so a snapshot per launch is not needed
                self._snap = self.st.snapshot(self._snap)
                self._snap_time = now
            start = self.st.step
            t0 = time.perf_counter()
            done = self.engine.run(self._args, chunk, start)
            elapsed = time.perf_counter() - t0
            self.st.step += done
            left -= done
            flags = self.st.flags_host()
            if flags[P.F_REBUILDS]:
                self.st.rebuilds += int(flags[P.F_REBUILDS])
                self.st.flags_set(P.F_REBUILDS, 0)
            if flags[P.F_BLOWUP]:
                self._blowup(flags, start)
            if flags[P.F_OVERFLOW]:
                self._grow(flags)
            elif done == chunk and self.mode == "fused":
                rate = done / max(elapsed, 1e-6)
                self._launch_steps = int(min(max(rate * LAUNCH_SECONDS, 1), 1 << 30))

    def _blowup(self, flags: np.ndarray, start: int) -> None:
        i = int(flags[P.F_BLOWUP_PARTICLE])
        step = start + int(flags[P.F_BLOWUP_STEP])
        kind = int(flags[P.F_BLOWUP])
        wall = int(flags[P.F_BLOWUP_WALL])
        vals = self.st.fvals.to_numpy()[:6].astype(float)
        names = ["x", "y", "vx", "vy", "omega", "step_length"]
        values = {k: float(v) for k, v in zip(names, vals)}
        # restore the full state before the failing step: the last snapshot, replayed
        assert self._snap is not None
        self.st.restore(self._snap)
        self.engine.restored(self._args)
        base = self.st.step
        while self.st.step < step:
            self.st.step += self.engine.run(
                self._args, min(step - self.st.step, 1 << 30), self.st.step
            )
        assert self.st.step == step and base <= step
        self.st.rebuilds += int(self.st.flags_host()[P.F_REBUILDS])
        self.st.flags_set(P.F_REBUILDS, 0)
        dt = self.scene.simulation.dt
        where = (
            f"passed through the wall {self.walls.labels[wall]}"
            if kind == BLOWUP_WALL
            else f"moved {values['step_length']:.4g} m in one step"
        )
        raise BlowUpError(
            f"blow-up guard: step {step} (t = {step * dt:.6g} s), particle {i} (radius "
            f"{self.particles.radius[i]:g} m): x={values['x']:.4g} y={values['y']:.4g} "
            f"vx={values['vx']:.4g} vy={values['vy']:.4g} omega={values['omega']:.4g}, "
            f"{where}; reduce simulation.dt (limit {self.limit.dt_limit:.4g} s)",
            step,
            i,
            values,
        )

    def _grow(self, flags: np.ndarray) -> None:
        """Grow the table that overflowed and refill it from the previous lists."""
        kind = int(flags[P.F_OVERFLOW])
        needed = int(flags[P.F_OVERFLOW_COUNT])
        particle = int(flags[P.F_OVERFLOW_PARTICLE])
        old = self.st.capacity
        attr = {1: "pairs", 2: "walls"}[kind]
        current = getattr(old, attr)
        new = max(2 * current, needed + needed // 4 + 1)
        limit = self.scene.contact.max_capacity
        if new > limit:
            new = limit
        if needed > limit:
            what = {1: "neighbours", 2: "walls within reach"}[kind]
            raise CapacityError(
                f"particle {particle} has {needed} {what} but the contact table may hold at "
                f"most contact.max_capacity = {limit}; raise it"
            )
        cap = Capacity(**{**old.__dict__, attr: new})
        data = self.st.to_host()
        n = self.n
        if kind == 1:
            for k in ("nb", "nbh"):
                data[k] = tables.grown(data[k], n, old.pairs, new)
        elif kind == 2:
            for k in ("wl", "wlh"):
                data[k] = tables.grown(data[k], n, old.walls, new)
        fl = data["flags"]
        fl[P.F_OVERFLOW] = 0
        fl[P.F_OVERFLOW_COUNT] = 0
        fl[P.F_REBUILD] = 2
        self.model.set_capacity(cap.pairs, cap.walls)
        state = State.allocate(self.model, cap)
        state.from_host(data)
        state.step, state.rebuilds = self.st.step, self.st.rebuilds
        self._st = state
        self.scratch = Scratch.allocate(self.model, cap, self.mode == "parallel")
        self._args = self.engine.args(self.model, self.st, self.scratch)
        self._snap = None
        self.growths += 1

    # ------------------------------------------------------------------ state as data

    def save_state(self) -> dict[str, Any]:
        """The whole state as host data (exact copies in the run's precision): every State
        array (positions, velocities, contact tables with flags and history, wall history,
        first contacts, control flags), the table capacities, step, rebuild and growth counts.
        :meth:`load_state` restores it exactly (restart, repeated runs)."""
        return {
            "arrays": self.st.to_host(),
            "capacity": dict(vars(self.st.capacity)),
            "step": self.st.step,
            "rebuilds": self.st.rebuilds,
            "growths": self.growths,
        }

    def load_state(self, data: dict[str, Any]) -> None:
        """Restore a state saved by :meth:`save_state` (of a simulation of the same scene)."""
        cap = Capacity(**data["capacity"])
        if cap != self.st.capacity:
            self.model.set_capacity(cap.pairs, cap.walls)
            self._st = State.allocate(self.model, cap)
            self.scratch = Scratch.allocate(self.model, cap, self.mode == "parallel")
            self._args = self.engine.args(self.model, self.st, self.scratch)
            self._snap = None
        self.st.from_host(data["arrays"])
        self.engine.restored(self._args)
        self.st.step = int(data["step"])
        self.st.rebuilds = int(data["rebuilds"])
        self.growths = int(data["growths"])

    def force_rebuild(self) -> None:
        """Re-bin and rebuild the contact tables at the next step (history is carried over)."""
        self.st.flags_set(P.F_REBUILD, 1)

    # ------------------------------------------------------------------ reading

    def _diagnose(self) -> tuple[np.ndarray, np.ndarray, float]:
        import taichi as ti

        if not hasattr(self, "_diag"):
            self._diag = (
                ti.ndarray(ti.i32, self.n),
                ti.ndarray(ti.i32, 3),
                ti.ndarray(self.model.comps.real, self.n),
            )
        coord, counts, worst = self._diag
        pool = {**self.st.arrays, **self.model.dev}
        self.engine.diagnostics_kernel(*bundle_args(pool, COUNT_ARRAYS), coord, counts, worst)
        return coord.to_numpy(), counts.to_numpy(), float(worst.to_numpy().max(initial=0.0))

    def kinematics(self) -> np.ndarray:
        """(n, 5) float64 array of x, y (m), vx, vy (m/s), omega (rad/s)."""
        return self.st.kinematics(self.model)

    def state(self) -> dict[str, np.ndarray]:
        """Current state as float64 numpy arrays (SI units) plus per-particle contact counts."""
        coord, _, _ = self._diagnose()
        k = self.kinematics()
        return {
            "x": k[:, 0],
            "y": k[:, 1],
            "vx": k[:, 2],
            "vy": k[:, 3],
            "omega": k[:, 4],
            "radius": self.particles.radius.copy(),
            "material": self.particles.material.copy(),
            "contacts": coord,
        }

    def diagnostics(self) -> dict[str, float]:
        """Number of contacts (pairs + walls) and the largest overlap / smaller radius."""
        _, counts, worst = self._diagnose()
        return {
            "contacts": int(counts[0] + counts[1]),
            "max_overlap_ratio": worst,
            "pair_contacts": int(counts[0]),
            "wall_contacts": int(counts[1]),
        }

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy in J (spheres, Eq. 23-25 masses)."""
        k = self.kinematics()
        m, j = self.model.mass, self.model.inertia
        return float(
            0.5 * (m * (k[:, 2] ** 2 + k[:, 3] ** 2)).sum() + 0.5 * (j * k[:, 4] ** 2).sum()
        )

    def _table(self, which: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(particle i, partner, slot vectors) of the active slots of the pair or wall table."""
        s = self.st
        cap = s.capacity.pairs if which == "nb" else s.capacity.walls
        cnt = getattr(s, which + "c").to_numpy()[: self.n]
        part = tables.current_layer(getattr(s, which).to_numpy(), self.n, cap)
        hist = tables.current_layer(getattr(s, which + "h").to_numpy(), self.n, cap)
        mask = (np.arange(cap)[None, :] < cnt[:, None]) & (hist[..., 0] != 0)
        return np.nonzero(mask)[0], part[mask], hist[mask].astype(np.float64)

    def _history(self, name: str, hist: np.ndarray) -> np.ndarray:
        slots = self.model.comps.layout.slots
        if name not in slots:
            return np.zeros(hist.shape[0])
        return hist[:, slots[name]]

    def _mu(self, kind: int, i: np.ndarray, b: np.ndarray) -> np.ndarray:
        cols = self.model.comps.layout.columns
        if "mu" not in cols:
            return np.zeros(i.size)
        return self.model.table[kind, self.particles.material[i], b, cols["mu"]]

    def contacts(self) -> dict[str, Any]:
        """Active pair contacts: i, j, e_n, e_s (N) and their friction coefficient mu; every
        history slot of the contact law by name under 'history'."""
        ii, j, hist = self._table("nb")
        return {
            "i": ii,
            "j": j,
            "en": self._history("e_n", hist),
            "es": self._history("e_s", hist),
            "mu": self._mu(0, ii, self.particles.material[j]),
            "history": {k: hist[:, v] for k, v in self.model.comps.layout.slots.items()},
        }

    def wall_contacts(self) -> dict[str, np.ndarray]:
        """Active wall contacts: particle i, wall k, e_n, e_s (N) and mu."""
        ii, kk, hist = self._table("wl")
        return {
            "i": ii,
            "wall": kk,
            "en": self._history("e_n", hist),
            "es": self._history("e_s", hist),
            "mu": self._mu(1, ii, self.walls.material[kk]) if self.walls.n else np.zeros(0),
        }

    def first_wall_contact(self) -> tuple[np.ndarray, np.ndarray]:
        """(time s, x m) of each particle's first contact with each wall; -1 where none (or
        where the wall is not recorded: beyond 16 walls only named walls are)."""
        nw = self.walls.n
        t = np.full((self.n, nw), -1.0)
        x = np.full((self.n, nw), -1.0)
        rec = self.st.first.to_numpy().astype(np.float64)
        for k in range(nw):
            tr = int(self.walls.track[k])
            if tr >= 0:
                t[:, k] = rec[:, tr, 0]
                x[:, k] = np.where(rec[:, tr, 0] >= 0, rec[:, tr, 1], -1.0)
        return t, x

    def set_state(self, **arrays: np.ndarray) -> None:
        """Overwrite x, y, vx, vy or omega (numpy arrays of length n) before stepping."""
        cols = {"x": 0, "y": 1, "vx": 2, "vy": 3, "omega": 4}
        k = self.kinematics()
        for name, a in arrays.items():
            if name not in cols:
                raise KeyError(f"set_state: unknown array {name!r}; valid: x, y, vx, vy, omega")
            k[:, cols[name]] = a
        self.st.set_kinematics(self.model, k)
        self.force_rebuild()
