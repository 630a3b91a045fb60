"""The Python API: load a scene, advance it, read its state as numpy arrays.

>>> from taichi_dem import Simulation
>>> sim = Simulation("configs/packing.yaml", overrides=["simulation.end_time=0.01"])
>>> sim.advance(1000)
>>> state = sim.state()          # dict of numpy arrays: x, y, vx, vy, omega, radius, ...
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import engine as eng
from .config import SceneConfig, SceneError, load_scene
from .generate import ParticleArrays, build_particles
from .materials import PairTables, pair_tables
from .runtime import init_taichi
from .stability import critical_omega_dt


class BlowUpError(RuntimeError):
    """The blow-up guard stopped the run (NaN/inf, or a particle moved more than its radius)."""

    def __init__(self, message: str, step: int, particle: int, values: dict[str, float]):
        super().__init__(message)
        self.step = step
        self.particle = particle
        self.values = values


class CapacityError(RuntimeError):
    """The contact table would have to grow beyond contact.max_capacity."""


@dataclass
class StabilityLimit:
    """The dt limit of the stiffest contact mode of a scene (binary contact, s)."""

    dt_limit: float
    mode: str  # which contact and mode sets it


def mass_and_inertia(radius: np.ndarray, density: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres moving in a plane: m = 4/3 pi r^3 rho (kg), J = 2/5 m r^2 (kg m^2)."""
    m = 4.0 / 3.0 * math.pi * radius**3 * density
    return m, 0.4 * m * radius**2


def stability_limit(scene: SceneConfig, p: ParticleArrays, tables: PairTables) -> StabilityLimit:
    """Largest stable dt for a binary contact of the scene's stiffest, lightest particles.

    For each contact mode (normal; tangential with rotation) omega^2 = K / m_eff and the
    symplectic-Euler limit is omega dt <= c(zeta) (see :mod:`taichi_dem.stability`). Hertz
    stiffness is taken at overlap = contact.max_overlap_ratio * R*. In a dense pack several
    contacts act on one particle and the limit is lower (by up to sqrt(3) for linear springs
    on a hexagonal lattice); Hertz beds carry overlaps far below the reference.
    """
    c = scene.contact
    names = tables.names
    dens = np.array([scene.materials[n].density for n in names])
    # representative particles: smallest and largest radius of each material in use
    reps = []
    for mi in np.unique(p.material):
        r = p.radius[p.material == mi]
        for rr in {float(r.min()), float(r.max())}:
            m, j = mass_and_inertia(np.array(rr), np.array(dens[mi]))
            reps.append((int(mi), rr, float(m), float(j)))
    partners = [(a, r, m, jj, False) for a, r, m, jj in reps] if p.n > 1 else []
    partners += [
        (names.index(w.material), math.inf, math.inf, math.inf, True) for w in scene.all_walls()
    ]
    best = StabilityLimit(math.inf, "")
    for a, ri, mi, ji in reps:
        for b, rj, mj, jj, is_wall in partners:
            r_star = ri if is_wall else ri * rj / (ri + rj)
            m_star = mi if is_wall else mi * mj / (mi + mj)
            if c.normal == "hertz":
                k = 2.0 * tables.e_star[a, b] * r_star * math.sqrt(c.max_overlap_ratio)
            else:
                assert c.linear_stiffness is not None
                k = c.linear_stiffness
            modes = [("normal", k, m_star, tables.zeta)]
            if c.tangential:
                ks = k * (tables.ks_ratio[a, a] if is_wall else tables.ks_ratio[a, b])
                inv = 1.0 / mi + (0.0 if is_wall else 1.0 / mj)
                if c.rotation:
                    inv += ri * ri / ji + (0.0 if is_wall else rj * rj / jj)
                m_eff = 1.0 / inv
                modes.append(("tangential", ks, m_eff, tables.zeta * math.sqrt(m_star / m_eff)))
            for name, kk, me, z in modes:
                dt = critical_omega_dt(round(z, 9)) / math.sqrt(kk / me)
                if dt < best.dt_limit:
                    what = "wall" if is_wall else f"r={rj:g} m {names[b]}"
                    best = StabilityLimit(
                        dt, f"{name} mode of r={ri:g} m {names[a]} against {what}"
                    )
    return best


def _close_pairs(
    pos: np.ndarray, r: np.ndarray, period: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All pairs within 2 r_max on a hashed grid (vectorised numpy): i, j, surface gap (m)."""
    cell = 2.0 * float(r.max())
    nxp = None
    if period is not None:
        nxp = max(1, int(period // cell))
        cell = max(cell, period / nxp)
    c = np.floor(pos / cell).astype(np.int64)
    if nxp is not None:
        c[:, 0] %= nxp
    big = np.int64(1 << 31)
    key = c[:, 0] * big + c[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    out_i, out_j = [], []
    n = len(r)
    for dx, dy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
        cx = c[:, 0] + dx
        if nxp is not None:
            if nxp < 3 and dx != 0:
                continue  # fewer than three columns: (0, 0) and the wrap below cover them
            cx %= nxp
        tk = cx * big + c[:, 1] + dy
        lo = np.searchsorted(ks, tk, "left")
        cnt = np.searchsorted(ks, tk, "right") - lo
        ii = np.repeat(np.arange(n), cnt)
        start = np.repeat(lo - (np.cumsum(cnt) - cnt), cnt)
        jj = order[start + np.arange(ii.size)]
        keep = ii < jj if (dx, dy) == (0, 0) else ii != jj
        out_i.append(ii[keep])
        out_j.append(jj[keep])
    i = np.concatenate(out_i)
    j = np.concatenate(out_j)
    if nxp is not None and nxp < 3:  # tiny periodic box: check every pair directly
        i, j = np.triu_indices(n, 1)
    d = pos[j] - pos[i]
    if period is not None:
        d[:, 0] -= period * np.round(d[:, 0] / period)
    gap = np.hypot(d[:, 0], d[:, 1]) - r[i] - r[j]
    return i, j, gap


def _check_particles(scene: SceneConfig, p: ParticleArrays) -> None:
    """Refuse overlapping particles and particles outside or overlapping the walls."""
    n = p.n
    pos = np.stack([p.x, p.y], axis=1)
    period = None
    if scene.domain.periodic_x:
        period = scene.domain.xmax - scene.domain.xmin  # type: ignore[operator]
    if n > 1:
        i, j, gap = _close_pairs(pos, p.radius, period)
        bad = np.nonzero(gap < -1e-6 * (p.radius[i] + p.radius[j]))[0]
        if bad.size:
            k = bad[np.argmin(gap[bad])]
            a, b = int(min(i[k], j[k])), int(max(i[k], j[k]))
            raise SceneError(
                "particles",
                f"particles {a} and {b} overlap by {-gap[k]:.3g} m at the start (centres "
                f"{tuple(pos[a])} and {tuple(pos[b])}, radii {p.radius[a]:g} and "
                f"{p.radius[b]:g}); separate them",
            )
    for k, w in enumerate(scene.all_walls()):
        if w.kind == "halfplane":
            nrm = np.asarray(w.normal, float)
            nrm = nrm / np.linalg.norm(nrm)
            dist = (pos - np.asarray(w.point, float)) @ nrm - p.radius
        else:
            e0, e1 = np.asarray(w.p0, float), np.asarray(w.p1, float)
            ab = e1 - e0
            s = np.clip((pos - e0) @ ab / (ab @ ab), 0.0, 1.0)
            dist = np.linalg.norm(e0 + s[:, None] * ab - pos, axis=1) - p.radius
        bad = np.nonzero(dist < -1e-6 * p.radius)[0]
        if bad.size:
            q = int(bad[0])
            where = f"walls.{k}" if k < len(scene.walls) else "vessel"
            raise SceneError(
                "particles",
                f"particle {q} at ({p.x[q]:g}, {p.y[q]:g}) with radius {p.radius[q]:g} m is "
                f"outside or inside the wall {where} ({w.kind}) by {-dist[q]:.3g} m; move it "
                f"to the free side",
            )


class Simulation:
    """A scene loaded into Taichi fields, ready to step.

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
        if not isinstance(scene, SceneConfig):
            scene = load_scene(scene, overrides)
        elif overrides:
            raise ValueError("overrides apply when loading; pass a path or dict")
        self.scene = scene
        sim = scene.simulation
        self.particles = particles if particles is not None else build_particles(scene)
        _check_particles(scene, self.particles)
        self.tables = pair_tables(scene)
        self._check_friction()
        self.limit = stability_limit(scene, self.particles, self.tables)
        if sim.dt > self.limit.dt_limit and not sim.allow_unstable_dt:
            raise SceneError(
                "simulation.dt",
                f"got {sim.dt:g} s; the contact stability limit is {self.limit.dt_limit:.4g} s "
                f"({self.limit.mode}); use dt <= {self.limit.dt_limit:.4g} or set "
                "simulation.allow_unstable_dt: true",
            )
        self.arch = init_taichi(arch, sim.precision, threads)
        self.threads = threads
        n = self.particles.n
        if sim.mode == "auto":
            # measured on the 2-vCPU CI machine: one fused thread beats two parallel threads
            # up to 1e5 particles (benchmarks/bench.py); GPUs need the parallel layout
            self.mode = "fused" if self.arch in ("x64", "arm64") and n <= 200_000 else "parallel"
        else:
            self.mode = sim.mode
        self.step_count = 0
        self.rebuilds = 0
        self.growths = 0
        self._field_funcs = self._make_field_funcs()
        self._build_engine(scene.contact.capacity)
        self._upload_initial()

    # ------------------------------------------------------------------ set-up

    def _check_friction(self) -> None:
        names = self.tables.names
        used = sorted(set(int(m) for m in self.particles.material))
        pairs = [(a, b) for a in used for b in used]
        pairs += [(a, names.index(w.material)) for a in used for w in self.scene.all_walls()]
        for a, b in pairs:
            if math.isnan(self.tables.mu[a, b]):
                raise SceneError(
                    "friction",
                    f"no coefficient for the pair '{names[a]}/{names[b]}', which can touch; "
                    f"add friction: {{'{names[a]}/{names[b]}': <mu>}}",
                )

    def _make_field_funcs(self) -> dict:
        es = self.scene.forces.electrostatic
        if es is None or not es.enabled:
            return {}
        from .electrostatics import (
            FieldParams,
            Waveform,
            make_taichi_field,
            make_taichi_roll_voltage,
        )

        self.field_params = FieldParams(
            es.half_period, es.image_half_width, es.gap, es.v_charge, es.n_terms
        )
        self.waveform = Waveform(es.v_high, es.v_low, es.frequency, es.duty, es.high_first)
        return {
            "efield": make_taichi_field(self.field_params, es.method),
            "voltage": make_taichi_roll_voltage(self.waveform),
        }

    def _spec(self, capacity: int) -> dict:
        s = self.scene
        p = self.particles
        walls = s.all_walls()
        rmax = float(p.radius.max())
        skin = s.contact.skin * rmax
        d = s.domain
        xs = [*(p.x - p.radius), *(p.x + p.radius)]
        ys = [*(p.y - p.radius), *(p.y + p.radius)]
        for w in walls:
            for pt in (w.point, w.p0, w.p1):
                if pt is not None:
                    xs.append(pt[0])
                    ys.append(pt[1])
        if s.vessel is not None:
            xs += [s.vessel.xmin, s.vessel.xmax]
        xlo = d.xmin if d.xmin is not None else min(xs)
        xhi = d.xmax if d.xmax is not None else max(xs)
        ylo = d.ymin if d.ymin is not None else min(ys)
        yhi = d.ymax if d.ymax is not None else max(ys)
        self.box = (xlo, xhi, ylo, yhi)
        nx, ny, cell, x0, y0 = eng.grid_layout(xlo, xhi, ylo, yhi, 2.0 * rmax + skin, d.periodic_x)
        drag = s.forces.drag
        return {
            "n": p.n,
            "precision": s.simulation.precision,
            "capacity": capacity,
            "n_walls": len(walls),
            "wall_kinds": [0 if w.kind == "halfplane" else 1 for w in walls],
            "n_materials": len(self.tables.names),
            "grid_nx": nx,
            "grid_ny": ny,
            "cell_size": cell,
            "grid_x0": x0,
            "grid_y0": y0,
            "periodic_x": d.periodic_x,
            "period": (xhi - xlo) if d.periodic_x else 0.0,
            "skin": skin,
            "dt": s.simulation.dt,
            "serial": self.mode == "fused",
            "guard": s.simulation.guard,
            "rotation": s.contact.rotation,
            "tangential": s.contact.tangential,
            "normal": s.contact.normal,
            "linear_stiffness": s.contact.linear_stiffness,
            "zeta": self.tables.zeta,
            "gravity": tuple(s.forces.gravity) if s.forces.gravity else None,
            "electrostatic": bool(self._field_funcs),
            "drag_coeff": 6.0 * math.pi * drag.air_viscosity if drag is not None else 0.0,
        }

    def _build_engine(self, capacity: int) -> None:
        self.capacity = capacity
        self.spec = self._spec(capacity)
        self.engine = eng.Engine(self.spec, self._field_funcs)

    def _upload_initial(self) -> None:
        e, p, s = self.engine, self.particles, self.scene
        real = eng.numpy_real(s.simulation.precision)
        dens = np.array([s.materials[n].density for n in self.tables.names])[p.material]
        m, j = mass_and_inertia(p.radius, dens)
        e.x.from_numpy(np.stack([p.x, p.y], 1).astype(real))
        e.v.from_numpy(np.stack([p.vx, p.vy], 1).astype(real))
        e.w.from_numpy(p.omega.astype(real))
        e.radius.from_numpy(p.radius.astype(real))
        e.mass.from_numpy(m.astype(real))
        e.inv_m.from_numpy((1.0 / m).astype(real))
        e.inv_j.from_numpy((1.0 / j).astype(real))
        e.charge.from_numpy((p.charge_to_mass * m).astype(real))
        e.mat.from_numpy(p.material.astype(np.int32))
        e.e_star.from_numpy(self.tables.e_star.astype(real))
        e.mu.from_numpy(np.nan_to_num(self.tables.mu).astype(real))
        e.ks_ratio.from_numpy(self.tables.ks_ratio.astype(real))
        e.ks_sqrt.from_numpy(np.sqrt(self.tables.ks_ratio).astype(real))
        self._upload_walls()
        e.wall_first_t.fill(-1.0)
        e.flags[eng.FLAG_REBUILD] = 1

    def _upload_walls(self) -> None:
        e = self.engine
        for k, w in enumerate(self.scene.all_walls()):
            if w.kind == "halfplane":
                nrm = np.asarray(w.normal, float)
                e.wall_a[k] = w.point
                e.wall_b[k] = (nrm / np.linalg.norm(nrm)).tolist()
            else:
                e.wall_a[k] = w.p0
                e.wall_b[k] = w.p1
            e.wall_mat[k] = self.tables.names.index(w.material)

    # ------------------------------------------------------------------ stepping

    @property
    def time(self) -> float:
        """Simulated time in s."""
        return self.step_count * self.scene.simulation.dt

    @property
    def n(self) -> int:
        return self.particles.n

    def advance(self, nsteps: int) -> None:
        """Advance nsteps steps, growing the contact table on overflow.

        Raises :class:`BlowUpError` when the guard fires (the state is then the last good
        one, before the failing step) and :class:`CapacityError` when the table cannot grow.
        """
        left = int(nsteps)
        while left > 0:
            e = self.engine
            if self.mode == "fused":
                done = e.run_fused(left, self.step_count)
            else:
                done = e.run_parallel(left, self.step_count)
            self.step_count += done
            left -= done
            flags = e.flags.to_numpy()
            self.rebuilds = int(flags[eng.FLAG_REBUILDS])
            if flags[eng.FLAG_BLOWUP]:
                self._blowup(flags)
            if flags[eng.FLAG_OVERFLOW]:
                self._grow(
                    int(flags[eng.FLAG_OVERFLOW_COUNT]), int(flags[eng.FLAG_OVERFLOW_PARTICLE])
                )

    def _blowup(self, flags: np.ndarray) -> None:
        e = self.engine
        i = int(flags[eng.FLAG_BLOWUP_PARTICLE])
        step = int(flags[eng.FLAG_BLOWUP_STEP])
        vals = e.blowup_values.to_numpy()
        names = ["x", "y", "vx", "vy", "omega", "step_length"]
        values = {k: float(v) for k, v in zip(names, vals)}
        # restore the last good state (before the failing step)
        e.x.copy_from(e.x_prev)
        e.v.copy_from(e.v_prev)
        e.w.copy_from(e.w_prev)
        self.step_count = step
        raise BlowUpError(
            f"blow-up guard: step {step} (t = {step * self.scene.simulation.dt:.6g} s), particle "
            f"{i} (radius {self.particles.radius[i]:g} m): x={values['x']:.4g} y={values['y']:.4g}"
            f" vx={values['vx']:.4g} vy={values['vy']:.4g} omega={values['omega']:.4g}, moved "
            f"{values['step_length']:.4g} m in one step; reduce simulation.dt (limit "
            f"{self.limit.dt_limit:.4g} s)",
            step,
            i,
            values,
        )

    def _grow(self, needed: int, particle: int) -> None:
        """Grow the contact table to hold `needed` slots and rebuild it from the old lists."""
        old = self.engine
        new_cap = max(2 * self.capacity, needed + needed // 4 + 1)
        if new_cap > self.scene.contact.max_capacity:
            raise CapacityError(
                f"particle {particle} has {needed} neighbours but the contact table may hold at "
                f"most contact.max_capacity = {self.scene.contact.max_capacity}; raise it"
            )
        cap_old = self.capacity
        per_particle = (
            "x",
            "v",
            "w",
            "x_ref",
            "wall_en",
            "wall_es",
            "wall_first_t",
            "wall_first_x",
            "old_count",
        )  # copied as they are
        per_slot = ("old_j", "old_en", "old_es")  # padded to the new capacity
        keep = {k: getattr(old, k).to_numpy() for k in (*per_particle, *per_slot, "flags")}
        self._build_engine(new_cap)
        self._upload_initial()
        e = self.engine
        for k in per_particle:
            getattr(e, k).from_numpy(keep[k])
        for k in per_slot:
            arr = np.zeros((self.n, new_cap), dtype=keep[k].dtype)
            arr[:, :cap_old] = keep[k]
            getattr(e, k).from_numpy(arr)
        flags = keep["flags"]
        flags[eng.FLAG_OVERFLOW] = 0
        flags[eng.FLAG_OVERFLOW_COUNT] = 0
        flags[eng.FLAG_REBUILD] = 0
        e.flags.from_numpy(flags)
        e.refill_after_growth()
        self.growths += 1
        if e.flags[eng.FLAG_OVERFLOW]:
            self._grow(int(e.flags[eng.FLAG_OVERFLOW_COUNT]), particle)

    def force_rebuild(self) -> None:
        """Re-bin and rebuild the contact table at the next step (history is carried over)."""
        self.engine.flags[eng.FLAG_REBUILD] = 1

    # ------------------------------------------------------------------ reading

    def state(self) -> dict[str, np.ndarray]:
        """Current state as float64 numpy arrays (SI units) plus per-particle contact counts."""
        e = self.engine
        e.diagnostics()
        x = e.x.to_numpy().astype(np.float64)
        v = e.v.to_numpy().astype(np.float64)
        return {
            "x": x[:, 0],
            "y": x[:, 1],
            "vx": v[:, 0],
            "vy": v[:, 1],
            "omega": e.w.to_numpy().astype(np.float64),
            "radius": self.particles.radius.copy(),
            "material": self.particles.material.copy(),
            "contacts": e.coord.to_numpy(),
        }

    def diagnostics(self) -> dict[str, float]:
        """Number of contacts (pairs + walls) and the largest overlap / smaller radius."""
        e = self.engine
        e.diagnostics()
        d = e.diag.to_numpy()
        return {
            "contacts": int(d[0]),
            "max_overlap_ratio": float(d[1]),
            "pair_contacts": int(d[2]),
            "wall_contacts": int(d[3]),
        }

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy in J (spheres, Eq. 23-25 masses)."""
        e = self.engine
        dens = np.array([self.scene.materials[n].density for n in self.tables.names])
        m, j = mass_and_inertia(self.particles.radius, dens[self.particles.material])
        v = e.v.to_numpy().astype(np.float64)
        w = e.w.to_numpy().astype(np.float64)
        return float(0.5 * (m * (v**2).sum(1)).sum() + 0.5 * (j * w**2).sum())

    def contacts(self) -> dict[str, np.ndarray]:
        """Active pair contacts: i, j, e_n, e_s (N) and their friction coefficient mu."""
        e = self.engine
        cnt = e.nb_count.to_numpy()
        jj = e.nb_j.to_numpy()
        en = e.nb_en.to_numpy().astype(np.float64)
        es = e.nb_es.to_numpy().astype(np.float64)
        mask = (np.arange(self.capacity)[None, :] < cnt[:, None]) & (en > 0)
        ii = np.nonzero(mask)[0]
        j = jj[mask]
        mats = self.particles.material
        return {
            "i": ii,
            "j": j,
            "en": en[mask],
            "es": es[mask],
            "mu": self.tables.mu[mats[ii], mats[j]],
        }

    def wall_contacts(self) -> dict[str, np.ndarray]:
        """Active wall contacts: particle i, wall k, e_n, e_s (N), mu and first-contact times."""
        e = self.engine
        nw = self.spec["n_walls"]
        en = e.wall_en.to_numpy().astype(np.float64)[:, :nw]
        es = e.wall_es.to_numpy().astype(np.float64)[:, :nw]
        ii, kk = np.nonzero(en > 0)
        wm = [self.tables.names.index(w.material) for w in self.scene.all_walls()]
        return {
            "i": ii,
            "wall": kk,
            "en": en[ii, kk],
            "es": es[ii, kk],
            "mu": self.tables.mu[self.particles.material[ii], np.asarray(wm, int)[kk]]
            if nw
            else np.zeros(0),
        }

    def first_wall_contact(self) -> tuple[np.ndarray, np.ndarray]:
        """(time s, x m) of each particle's first contact with each wall; -1 where none."""
        nw = self.spec["n_walls"]
        t = self.engine.wall_first_t.to_numpy().astype(np.float64)[:, :nw]
        x = self.engine.wall_first_x.to_numpy().astype(np.float64)[:, :nw]
        return t, x

    def set_state(self, **arrays: np.ndarray) -> None:
        """Overwrite x, y, vx, vy or omega (numpy arrays of length n) before stepping."""
        e = self.engine
        real = eng.numpy_real(self.scene.simulation.precision)
        xv = e.x.to_numpy()
        vv = e.v.to_numpy()
        for k, a in arrays.items():
            if k == "x":
                xv[:, 0] = a
            elif k == "y":
                xv[:, 1] = a
            elif k == "vx":
                vv[:, 0] = a
            elif k == "vy":
                vv[:, 1] = a
            elif k == "omega":
                e.w.from_numpy(np.asarray(a, real))
            else:
                raise KeyError(f"set_state: unknown array {k!r}; valid: x, y, vx, vy, omega")
        e.x.from_numpy(xv.astype(real))
        e.v.from_numpy(vv.astype(real))
        e.flags[eng.FLAG_REBUILD] = 1
