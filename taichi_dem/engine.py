"""Step kernels composed from the components of a structure, compiled once per structure.

One step (Eqs. 3-25):

1. neighbour tables, when due (:mod:`taichi_dem.partition`);
2. pair contacts: for each listed pair the composed contact law
   (:class:`~taichi_dem.contact.ContactModel`), forces and moments by Eqs. 20-22;
3. per particle: wall contacts (same law, the wall's material), body forces
   (:mod:`taichi_dem.forces`), then symplectic Euler and the guard (:mod:`taichi_dem.integrate`).

Every array is a kernel argument (Taichi ndarrays), and every value that does not change the
code (dt, voltages, materials, grid, capacities, sizes) is runtime data, so a second simulation
of the same :class:`~taichi_dem.model.Structure` compiles nothing. Two layouts run the same
``@ti.func`` pieces: ``fused`` loops over many steps inside one launch on one thread (small
scenes, where a launch costs more than a step), ``parallel`` launches one kernel per step whose
loops run on all threads (large scenes, GPUs); it computes pair forces tile by tile in four
colours (tiles of one colour never share a partner; on CPUs full-width strips in two colours
when there are enough of them, see :func:`taichi_dem.partition.strips`), so it needs no
atomics and sums every force in a fixed order: both layouts are deterministic (bit-identical
reruns and restarts, whatever the thread count); they differ from each other only in the order
of the sums (round-off).
"""

import functools
import warnings
from typing import Any

import taichi as ti

from . import walls as W
from .arrays import FX, FY, MATERIAL, N_KIN, N_PROP, N_QMAT, TQ, Bundle
from .contact_counts import contact_counts_kernel
from .flags import F_BLOWUP, F_OVERFLOW, F_REBUILD, F_STEP_STATUS, V_SKIN_LEFT
from .model import Model, Structure, components
from .runtime import cpu_threads, current_arch, generation, graph_args
from .state import Scratch, State

# Kernels pass their array arguments to the component funcs as one bundle object, built by a
# plain Python call at compile time; Taichi warns about such calls, which is expected here.
warnings.filterwarnings(
    "ignore", message=r".*Calling non-taichi function.*", category=SyntaxWarning
)

#: Taichi's CPU range-for gives each of its T threads one contiguous chunk of at least this
#: many iterations (the make_cpu_multithreaded_range_for pass; loop_config(block_dim) does not
#: change it): a loop over fewer than CPU_CHUNK x T items leaves threads idle
CPU_CHUNK = 512

ARGS = (
    "kin", "org", "xref", "first", "nbc", "nb", "nbh", "wlc", "wl", "wlh", "flags", "fvals",
    "fcache", "prop", "qmat", "tab", "wall_geom", "wall_info", "prm", "iprm", "aux",
    "cells", "pcell", "tiles", "xr", "xi", "xv",
)  # fmt: skip


class Engine:
    """The compiled kernels of one structure and how to call them."""

    def __init__(self, s: Structure) -> None:
        self.structure = s
        c = components(s)
        self.comps = c
        real = c.real
        nd = ti.types.ndarray

        def vec(n: int, dtype: Any = real, ndim: int = 1) -> Any:
            return nd(dtype=ti.types.vector(n, dtype), ndim=ndim)

        KIN, PROP, QM = vec(N_KIN), vec(N_PROP), vec(N_QMAT)
        V2, V22, W4 = vec(2), vec(2, ndim=2), vec(4)
        H1 = vec(c.n_slots)
        WI = vec(4, ti.i32)
        IV2 = vec(2, ti.i32)
        R1 = nd(dtype=real, ndim=1)
        I1 = nd(dtype=ti.i32, ndim=1)
        law, part, integ = c.contact, c.partition, c.integrator
        forces = tuple(c.forces)
        L = c.ns
        rotation = s.contact.rotation
        has_walls = s.has_walls
        s_colours, mixed = s.colours, s.mixed_materials
        n_col = c.n_columns
        n_slots = c.n_slots
        # one contact's geometry and identity: the relative rates du_n / dt, du_s / dt (m/s,
        # Eqs. 6-7) and d theta / dt (rad/s); the sub-models take the increments as rate * dt
        # and the dashpots the rates themselves; row: offset of its material pair in tab
        Geom = ti.types.struct(
            delta=real, vn=real, vs=real, wr=real, r_star=real, m_star=real, dt=real,
            kind=ti.i32, row=ti.i32, i=ti.i32, j=ti.i32,
        )  # fmt: skip

        def pack(*arrays: Any) -> Any:
            """The bundle of a step kernel's array arguments, given in the order of ARGS."""
            return Bundle(real, **dict(zip(ARGS, arrays)))

        def with_params(d: Any, prm: Any, iprm: Any) -> Any:
            """The bundle with the runtime parameters as local values (kept in registers)."""
            return Bundle(**{**d.__dict__, "prm": prm, "iprm": iprm})

        n_prm, n_iprm = c.layout.n_params, c.layout.n_iparams
        cpu = current_arch() in ("x64", "arm64")
        # CPU loops run over SLOTS slots, each a contiguous share of the work items (tiles of a
        # colour, particles): every thread gets an equal share however few the items, and a
        # slot's serial inner loop keeps pointers and parameters in registers. GPUs: one each.
        SLOTS = CPU_CHUNK * cpu_threads() if cpu else 0

        @ti.func
        def n_slots_of(count):
            """Parallel iterations over count work items: SLOTS on CPUs, count on GPUs."""
            n = count
            if ti.static(cpu):
                n = SLOTS
            return n

        @ti.func
        def share(slot, count):
            """[lo, hi): the work items 0..count-1 of one slot (contiguous, balanced)."""
            lo, hi = slot, slot + 1
            if ti.static(cpu):
                lo = ti.cast(ti.cast(slot, ti.i64) * count // SLOTS, ti.i32)
                hi = ti.cast(ti.cast(slot + 1, ti.i64) * count // SLOTS, ti.i32)
            return lo, hi

        @ti.func
        def ok(d: ti.template()):
            return d.flags[F_OVERFLOW] == 0 and d.flags[F_BLOWUP] == 0

        @ti.func
        def material(d: ti.template(), i):
            """Particle i's material index (compiled as a runtime constant when all share one)."""
            m = d.iprm[ti.static(L.i_particle_material)]
            if ti.static(mixed):
                m = ti.cast(d.qmat[i][ti.static(MATERIAL)], ti.i32)
            return m

        @ti.func
        def pair_pass(d: ti.template(), i):
            """Voigt contacts of particle i with its listed j > i (Eqs. 3-22)."""
            dt = d.prm[ti.static(L.p_dt)]
            nm = d.iprm[ti.static(L.i_n_materials)]
            cap = d.iprm[ti.static(L.i_cap_pairs)]
            ki, pi = d.kin[i], d.prop[i]
            xi = ti.Vector([ki[0], ki[1]])
            vi = ti.Vector([ki[2], ki[3]])
            wi, ri, mi = ki[4], pi[0], pi[1]
            mat_i = material(d, i)
            fi = ti.Vector([0.0, 0.0])
            ti_ = 0.0 * ri
            for k in range(d.nbc[i]):
                slot = part.slot(d, cap, 0, i, k)
                j = d.nb[slot]
                # the partner's position and radius first, the rest for touching pairs only
                dvec = part.sep(d, i, xi, j, ti.Vector([d.kin[j][0], d.kin[j][1]]))
                dist = dvec.norm()
                rj = d.prop[j][0]
                delta = ri + rj - dist  # Eq. 3
                fv = ti.Vector([0.0, 0.0])
                tj = 0.0 * ri
                if delta > 0.0:
                    kj, pj = d.kin[j], d.prop[j]
                    # rates (dv . d) / |d|, (d x dv) / |d|: off the chain through n (engine.md)
                    inv = 1.0 / dist
                    n = dvec * inv  # (cos a_ij, sin a_ij), Eq. 5
                    t = ti.Vector([-n[1], n[0]])
                    dv = vi - ti.Vector([kj[2], kj[3]])
                    vn = dv.dot(dvec) * inv  # du_n / dt, Eq. 6
                    wj = kj[4]
                    vs = (dvec[0] * dv[1] - dvec[1] * dv[0]) * inv  # dv . t
                    if ti.static(rotation):
                        vs = vs + ri * wi + rj * wj  # du_s / dt, Eq. 7
                    mj = pj[1]
                    g = Geom(
                        delta=delta, vn=vn, vs=vs, wr=wi - wj, r_star=ri * rj / (ri + rj),
                        m_star=mi * mj / (mi + mj), dt=dt, kind=0,
                        row=(mat_i * nm + material(d, j)) * n_col,
                        i=i, j=j,
                    )  # fmt: skip
                    h, fn, fs, mr = law.update(d, d.nbh[slot], g)
                    d.nbh[slot] = h
                    fv = -fn * n - fs * t  # Eqs. 20-21 (force on i)
                    fi += fv
                    ti_ += -ri * fs  # Eq. 22
                    tj = -rj * fs
                    if ti.static(law.has_rolling):
                        ti_ += mr
                        tj -= mr
                    # the partner's share: race-free (tiles of a colour share no partner: pair_tile)
                    d.kin[j][ti.static(FX)] = kj[ti.static(FX)] - fv[0]
                    d.kin[j][ti.static(FY)] = kj[ti.static(FY)] - fv[1]
                    d.kin[j][ti.static(TQ)] = kj[ti.static(TQ)] + tj
                else:  # apart: released if it was active (Eq. 18); a plain store (engine.md)
                    d.nbh[slot] = ti.Vector.zero(real, n_slots)
            # no partner of this pass is i itself, so kin[i]'s sums are still those read above
            d.kin[i][ti.static(FX)] = ki[ti.static(FX)] + fi[0]
            d.kin[i][ti.static(FY)] = ki[ti.static(FY)] + fi[1]
            d.kin[i][ti.static(TQ)] = ki[ti.static(TQ)] + ti_

        @ti.func
        def wall_contact_geometry(d: ti.template(), i, k, xi):
            """(gap m, unit normal towards the wall, polyline group) of listed wall k and
            particle i at frame position xi."""
            kind, a, b = part.wall_in_frame(d, i, k)
            gap, n = W.wall_gap(kind, a, b, xi)
            return gap, n, d.wall_info[k][3]

        @ti.func
        def shadowed(d: ti.template(), i, m, gap, n, group, xi):
            """Whether another segment of the same polyline, nearer and facing the same way
            (normals within 45 degrees), carries this contact: a particle at a joint of a
            polyline touches one surface, not two (a sharp corner keeps both contacts)."""
            wcap = d.iprm[ti.static(L.i_cap_walls)]
            hidden = False
            if group >= 0:
                for m2 in range(d.wlc[i]):
                    if m2 != m:
                        kw = d.wl[part.slot(d, wcap, 0, i, m2)]
                        gap2, n2, g2 = wall_contact_geometry(d, i, kw, xi)
                        if g2 == group and n.dot(n2) > 0.7071:
                            if gap2 < gap or (gap2 == gap and m2 < m):
                                hidden = True
            return hidden

        @ti.func
        def wall_pass(d: ti.template(), i, ki, pi, time):
            """Voigt contacts of particle i with its listed walls (R* = r_i, m* = m_i)."""
            dt = d.prm[ti.static(L.p_dt)]
            nm = d.iprm[ti.static(L.i_n_materials)]
            wcap = d.iprm[ti.static(L.i_cap_walls)]
            fi = ti.Vector([0.0, 0.0])
            tq = 0.0 * dt
            xi = ti.Vector([ki[0], ki[1]])
            vi = ti.Vector([ki[2], ki[3]])
            wi, ri = ki[4], pi[0]
            for m in range(d.wlc[i]):
                slot = part.slot(d, wcap, 0, i, m)
                k = d.wl[slot]
                info = d.wall_info[k]
                gap, n, group = wall_contact_geometry(d, i, k, xi)
                delta = ri - gap
                touching = delta > 0.0
                if touching:
                    touching = not shadowed(d, i, m, gap, n, group, xi)
                if touching:
                    t = ti.Vector([-n[1], n[0]])
                    vn = vi.dot(n)
                    vs = vi.dot(t)
                    if ti.static(rotation):
                        vs = vi.dot(t) + ri * wi
                    if info[2] >= 0:
                        if d.first[i, info[2]][0] < 0.0:
                            xa = part.absolute(d, i, xi)
                            d.first[i, info[2]] = ti.Vector([time, xa[0]])
                    g = Geom(
                        delta=delta, vn=vn, vs=vs, wr=wi, r_star=ri, m_star=pi[1], dt=dt, kind=1,
                        row=((nm + material(d, i)) * nm + info[1])
                        * n_col, i=i, j=-1,
                    )  # fmt: skip
                    h, fn, fs, mr = law.update(d, d.wlh[slot], g)
                    d.wlh[slot] = h
                    fi += -fn * n - fs * t
                    tq += -ri * fs
                    if ti.static(law.has_rolling):
                        tq += mr
                else:  # apart, or shadowed: released if it was active (Eq. 18)
                    d.wlh[slot] = ti.Vector.zero(real, n_slots)
            return fi, tq

        @ti.func
        def skin_check(d: ti.template(), i, x):
            """Request a table build when particle i (now at x) moved over half the skin."""
            dr = x - d.xref[i]  # local frame: the frame moves only at table builds
            if ti.static(not part.local):
                dr = part.min_image(d, dr)
            if dr.dot(dr) > d.prm[ti.static(L.p_half_skin_sq)]:
                d.flags[F_REBUILD] = 1  # plain store, no contended atomic per particle

        @ti.func
        def integrate(d: ti.template(), i, step, s, check):
            """Walls, body forces, Eqs. 23-25 and symplectic Euler for particle i; the skin
            check when check is set. Returns |v|^2 (m^2/s^2) after the step."""
            time = ti.cast(step, real) * d.prm[ti.static(L.p_dt)]
            ki, pi = d.kin[i], d.prop[i]
            fv = ti.Vector([ki[ti.static(FX)], ki[ti.static(FY)]])  # the pair forces' sums
            tq = ki[ti.static(TQ)]
            if ti.static(has_walls):
                fw, tw = wall_pass(d, i, ki, pi, time)
                fv += fw
                tq += tw
            if ti.static(len(forces) > 0):
                # (x, y, vx, vy, omega); the body forces see absolute positions
                ka = ti.Vector([ki[0], ki[1], ki[2], ki[3], ki[4]])
                if ti.static(part.local):
                    xa = part.absolute(d, i, ti.Vector([ki[0], ki[1]]))
                    ka = ti.Vector([xa[0], xa[1], ki[2], ki[3], ki[4]])
                for fo in ti.static(forces):
                    fv += fo.force(d, i, ka, pi, time)
            x, v = integ.step(d, i, ki, pi, fv, tq, s)
            if check:
                skin_check(d, i, x)
            return v.dot(v)

        @ti.func
        def prepare(d: ti.template(), step):
            """Per-step work of the forces that need it (fields of all particles at once)."""
            time = ti.cast(step, real) * d.prm[ti.static(L.p_dt)]
            for fo in ti.static(forces):
                if ti.static(fo.has_prepare):
                    fo.prepare(d, step, time)

        @ti.func
        def fused_step(d: ti.template(), step, s):
            """One step on one thread. The skin checks are skipped while the sum over steps
            since the table build of max |v| dt is under a quarter of half the skin
            (fvals[V_SKIN_LEFT] holds what is left): a rounded move x + v dt is at most twice
            v dt, so no check could fire, and the tables are rebuilt at the same steps."""
            if d.flags[F_REBUILD] != 0:
                part.rebuild_serial(d)
                if d.flags[F_REBUILD] == 0:
                    d.fvals[V_SKIN_LEFT] = 0.125 * d.prm[ti.static(L.p_skin)]
            if ok(d):
                prepare(d, step)
                for i in range(d.iprm[ti.static(L.i_n)]):  # index order: sequential in memory
                    if d.nbc[i] > 0:  # a particle without listed partners adds nothing
                        pair_pass(d, i)
                left = d.fvals[V_SKIN_LEFT]
                check = not left > 0.0  # NaN (an unguarded blow-up): check
                v2 = 0.0 * left
                for i in range(d.iprm[ti.static(L.i_n)]):
                    v2 = ti.max(v2, integrate(d, i, step, s, check))
                if not check:
                    left -= ti.sqrt(v2) * d.prm[ti.static(L.p_dt)]
                    if not left > 0.0:  # this step's checks, then every step's until the build
                        for i in range(d.iprm[ti.static(L.i_n)]):
                            skin_check(d, i, part.pos(d, i))
                    d.fvals[V_SKIN_LEFT] = left

        @ti.func
        def fused_body(d: ti.template(), nsteps, step0):
            done = 0
            ti.loop_config(serialize=True)
            for s in range(nsteps):
                if ok(d):
                    pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                    il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                    fused_step(with_params(d, pl, il), step0 + s, s)
                    if ok(d):
                        done += 1
            return done

        @ti.func
        def rebuild_body(d: ti.template()):
            """The table rebuild with parallel loops (binning, sorted cells, lists).

            Loop bounds are read inside each loop statement: a top-level local used as a
            bound of later loops is not carried between offloaded tasks on every backend."""
            for c_ in range(part.n_cells(d)):
                part.clear_cell(d, c_)
            for i in range(d.iprm[ti.static(L.i_n)]):
                part.bin_count(d, i)
            for _ in range(1):
                part.prefix_sum(d)
            for i in range(d.iprm[ti.static(L.i_n)]):
                part.scatter(d, i)
            for c_ in range(part.n_cells(d)):
                part.sort_cell(d, c_)
            for i in range(d.iprm[ti.static(L.i_n)]):
                part.build_lists(d, i)
            for _ in range(1):
                part.list_tiles(d)
                part.finish(d)

        @ti.func
        def parallel_body(d: ti.template(), step, s):
            """Pair contacts, gather and integration with parallel loops; the status into
            flags[F_STEP_STATUS]: 1 done, +2 a rebuild is due before the next step, 0 a fault
            flag is raised (a flag, not a return value: the CPU launches it in a graph)."""
            prepare(d, step)
            # the colours one after the other (four, or two for strips: the others are empty),
            # every tile of a colour in parallel
            for c in ti.static(range(s_colours)):
                for slot in range(n_slots_of(part.colour_count(d, c))):
                    lo, hi = share(slot, part.colour_count(d, c))
                    if lo < hi:
                        pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                        il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                        for m in range(lo, hi):
                            part.pair_tile(with_params(d, pl, il), c, m, pair_pass)
            for slot in range(n_slots_of(d.iprm[ti.static(L.i_n)])):
                lo, hi = share(slot, d.iprm[ti.static(L.i_n)])
                if lo < hi:
                    pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                    il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                    for i in range(lo, hi):
                        integrate(with_params(d, pl, il), i, step, s, True)
            d.fvals[V_SKIN_LEFT] = 0.0  # every step checks: none skipped after a layout change
            status = 0
            if ok(d):
                status = 1
                if d.flags[F_REBUILD] != 0:
                    status = 3
            d.flags[F_STEP_STATUS] = status

        # the kernels: every array an argument, in the order of ARGS
        @ti.kernel
        def run_fused(
            nsteps: ti.i32, step0: ti.i64,
            kin: KIN, org: IV2, xref: V2, first: V22, nbc: I1, nb: I1, nbh: H1,
            wlc: I1, wl: I1, wlh: H1, flags: I1, fvals: R1, fcache: V2,
            prop: PROP, qmat: QM, tab: R1, wall_geom: W4, wall_info: WI, prm: R1, iprm: I1,
            aux: R1, cells: I1, pcell: I1, tiles: I1, xr: R1, xi: I1, xv: V2,
        ) -> ti.i32:  # fmt: skip
            """Advance up to nsteps steps on one thread; returns the steps completed."""
            return fused_body(
                pack(
                    kin, org, xref, first, nbc, nb, nbh, wlc, wl, wlh, flags, fvals, fcache,
                    prop, qmat, tab, wall_geom, wall_info, prm, iprm, aux, cells, pcell, tiles,
                    xr, xi, xv,
                ),
                nsteps,
                step0,
            )  # fmt: skip

        @ti.kernel
        def rebuild_parallel(
            kin: KIN, org: IV2, xref: V2, first: V22, nbc: I1, nb: I1, nbh: H1,
            wlc: I1, wl: I1, wlh: H1, flags: I1, fvals: R1, fcache: V2,
            prop: PROP, qmat: QM, tab: R1, wall_geom: W4, wall_info: WI, prm: R1, iprm: I1,
            aux: R1, cells: I1, pcell: I1, tiles: I1, xr: R1, xi: I1, xv: V2,
        ):  # fmt: skip
            """Rebuild the tables with parallel loops (see rebuild_body)."""
            rebuild_body(
                pack(
                    kin, org, xref, first, nbc, nb, nbh, wlc, wl, wlh, flags, fvals, fcache,
                    prop, qmat, tab, wall_geom, wall_info, prm, iprm, aux, cells, pcell, tiles,
                    xr, xi, xv,
                )
            )  # fmt: skip

        @ti.kernel
        def cells_from_xref(
            kin: KIN, org: IV2, xref: V2, first: V22, nbc: I1, nb: I1, nbh: H1,
            wlc: I1, wl: I1, wlh: H1, flags: I1, fvals: R1, fcache: V2,
            prop: PROP, qmat: QM, tab: R1, wall_geom: W4, wall_info: WI, prm: R1, iprm: I1,
            aux: R1, cells: I1, pcell: I1, tiles: I1, xr: R1, xi: I1, xv: V2,
        ):  # fmt: skip
            """The cell lists of the last table build (after a state was restored)."""
            part.cells_of_last_build(
                pack(
                    kin, org, xref, first, nbc, nb, nbh, wlc, wl, wlh, flags, fvals, fcache,
                    prop, qmat, tab, wall_geom, wall_info, prm, iprm, aux, cells, pcell, tiles,
                    xr, xi, xv,
                )
            )  # fmt: skip

        @ti.kernel
        def step_parallel(
            step: ti.i64, s: ti.i32,
            kin: KIN, org: IV2, xref: V2, first: V22, nbc: I1, nb: I1, nbh: H1,
            wlc: I1, wl: I1, wlh: H1, flags: I1, fvals: R1, fcache: V2,
            prop: PROP, qmat: QM, tab: R1, wall_geom: W4, wall_info: WI, prm: R1, iprm: I1,
            aux: R1, cells: I1, pcell: I1, tiles: I1, xr: R1, xi: I1, xv: V2,
        ):  # fmt: skip
            """One step (after any due rebuild) with parallel loops; see parallel_body."""
            parallel_body(
                pack(
                    kin, org, xref, first, nbc, nb, nbh, wlc, wl, wlh, flags, fvals, fcache,
                    prop, qmat, tab, wall_geom, wall_info, prm, iprm, aux, cells, pcell, tiles,
                    xr, xi, xv,
                ),
                step,
                s,
            )  # fmt: skip

        self.run_fused = run_fused
        self.step_parallel = step_parallel
        # On CPUs the parallel step runs as a one-kernel compute graph: its launch binds the
        # 28 arrays in C++ (about 0.04 ms) instead of in Taichi's Python layer (about 0.2 ms),
        # a per-step cost as large as the work of a few thousand particles. Elsewhere (GPUs,
        # where launches are asynchronous) the kernel is launched directly.
        self._graph: Any = None
        if cpu and s.layout == "parallel":
            g = ti.graph.GraphBuilder()
            g.dispatch(step_parallel, *graph_args(step_parallel))
            self._graph = g.compile()
        #: launch the parallel step through the graph (False: directly, as on GPUs)
        self.use_graph = self._graph is not None
        self.rebuild_parallel = rebuild_parallel
        self.cells_from_xref = cells_from_xref
        self.diagnostics_kernel = contact_counts_kernel(c)

    # ------------------------------------------------------------------ host side

    @staticmethod
    def args(model: Model, state: State, scratch: Scratch) -> tuple:
        """The array arguments of the step kernels, in the order of ARGS."""
        pool = {**state.arrays, **model.dev, **scratch.arrays}
        return tuple(pool[k] for k in ARGS)

    def restored(self, args: tuple) -> None:
        """Derive the scratch data a restored state needs: the cell lists the pair pass walks
        (the grid of the last table build, a function of the reference positions)."""
        self.cells_from_xref(*args)

    def run(self, args: tuple, nsteps: int, step0: int) -> int:
        """Advance up to nsteps (< 2^31) steps from absolute step step0; returns steps done.

        Stops early (and the kernels stop stepping) when a flag is raised: table overflow or
        the blow-up guard.
        """
        if self.structure.layout == "fused":
            return int(self.run_fused(int(nsteps), int(step0), *args))
        done = 0
        flags = args[ARGS.index("flags")]
        rebuild = flags[F_REBUILD] != 0
        bound = dict(zip(ARGS, args)) if self.use_graph else None
        for s in range(nsteps):
            if rebuild:
                self.rebuild_parallel(*args)
                if flags[F_OVERFLOW] != 0:
                    break
            if bound is not None:
                bound["step"], bound["s"] = int(step0 + s), s
                self._graph.run(bound)
            else:
                self.step_parallel(int(step0 + s), s, *args)
            status = int(flags[F_STEP_STATUS])
            if status == 0:
                break
            done += 1
            rebuild = status == 3
        return done


@functools.lru_cache(maxsize=64)
def _engine(key: tuple[int, Structure]) -> Engine:
    return Engine(key[1])


def engine_for(s: Structure) -> Engine:
    """The (cached) engine of a structure for the running Taichi runtime."""
    return _engine((generation(), s))


def clear_cache() -> None:
    """Forget every compiled engine (the next use of each structure compiles again)."""
    _engine.cache_clear()
