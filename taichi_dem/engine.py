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
scenes, where a launch costs more than a step), ``parallel`` runs on all threads (large
scenes, GPUs). On GPUs (and on CPUs for forces with a per-step stage of their own) it launches
one kernel per step that computes pair forces tile by tile in four colours (tiles of one
colour never share a partner; full-width strips in two colours when there are enough of
them, see :func:`taichi_dem.partition.strips`); on CPUs one persistent worker per thread runs
many steps per launch (:mod:`taichi_dem.cpu_workers`), the pair pass over index blocks in
two colours (blocks of one colour never share a partner). Neither needs atomics and each
sums every force in a fixed order: every layout is deterministic (bit-identical reruns and
restarts, whatever the thread count); they differ from each other only in the order of the
sums (round-off).
"""

import functools
from typing import Any

import taichi as ti

from . import schedule
from .contact_counts import contact_counts_kernel
from .cpu_workers import Workers
from .flags import F_OVERFLOW, F_REBUILD, F_STEP_STATUS, V_SKIN_LEFT, running
from .kernels import NAMES, bundle_args, graph_args, make_kernel
from .model import Model, Structure, components
from .runtime import cpu_threads, current_arch, generation
from .state import Scratch, State

#: Taichi's CPU range-for gives each of its T threads one contiguous chunk of at least this
#: many iterations (the make_cpu_multithreaded_range_for pass; loop_config(block_dim) does not
#: change it): a loop over fewer than CPU_CHUNK x T items leaves threads idle
CPU_CHUNK = 512


def fused_layout(c: Any) -> Any:
    """The fused layout's kernel body ``(d, nsteps, step0)`` over the components c: many
    steps per launch on one thread."""
    part, pairs, integ = c.partition, c.pairs, c.integrator
    L = c.ns
    n_prm, n_iprm = c.layout.n_params, c.layout.n_iparams

    @ti.func
    def fused_step(d: ti.template(), step, s):
        """One step on one thread: the tables when due, the forces' per-step stage, the
        pair pass in index order (sequential in memory), each particle's step. The skin
        checks are skipped while the allowance since the table build lasts
        (Partition.spend_skin): the tables are rebuilt at the same steps."""
        if d.flags[F_REBUILD] != 0:
            part.rebuild_serial(d)
        if running(d):
            integ.prepare(d, step)
            for i in range(d.iprm[ti.static(L.i_n)]):
                if d.nbc[i] > 0:  # a particle without listed partners adds nothing
                    pairs.particle(d, i)
            check = part.skin_checks_due(d)
            v2 = 0.0 * d.fvals[V_SKIN_LEFT]
            for i in range(d.iprm[ti.static(L.i_n)]):
                v2 = ti.max(v2, integ.step(d, i, step, s, check))
            part.spend_skin(d, check, v2)

    @ti.func
    def fused_body(d: ti.template(), nsteps, step0):
        """Advance up to nsteps steps on one thread; returns the steps completed."""
        done = 0
        ti.loop_config(serialize=True)
        for s in range(nsteps):
            if running(d):
                pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                fused_step(d.but(prm=pl, iprm=il), step0 + s, s)
                if running(d):
                    done += 1
        return done

    return fused_body


def parallel_layout(c: Any, colours: int, cpu: bool) -> tuple[Any, Any]:
    """The kernel per step of the parallel layout (GPUs; CPUs with a force's per-step stage):
    the bodies of its table rebuild ``(d)`` and of its step ``(d, step, s)``, parallel loops
    over the components c (tiles in colours for the pair pass)."""
    part, pairs, integ = c.partition, c.pairs, c.integrator
    L = c.ns
    s_colours = colours
    n_prm, n_iprm = c.layout.n_params, c.layout.n_iparams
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
        """Pair contacts and each particle's step with parallel loops; the status into
        flags[F_STEP_STATUS]: 1 done, +2 a rebuild is due before the next step, 0 a fault
        flag is raised (a flag, not a return value: the CPU launches it in a graph)."""
        integ.prepare(d, step)
        # the colours one after the other (four, or two for strips: the others are empty),
        # every tile of a colour in parallel
        for c in ti.static(range(s_colours)):
            for slot in range(n_slots_of(part.colour_count(d, c))):
                lo, hi = share(slot, part.colour_count(d, c))
                if lo < hi:
                    pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                    il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                    for m in range(lo, hi):
                        part.pair_tile(d.but(prm=pl, iprm=il), c, m, pairs.particle)
        for slot in range(n_slots_of(d.iprm[ti.static(L.i_n)])):
            lo, hi = share(slot, d.iprm[ti.static(L.i_n)])
            if lo < hi:
                pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                for i in range(lo, hi):
                    integ.step(d.but(prm=pl, iprm=il), i, step, s, True)
        d.fvals[V_SKIN_LEFT] = 0.0  # every step checks: none skipped after a layout change
        status = 0
        if running(d):
            status = 1
            if d.flags[F_REBUILD] != 0:
                status = 3
        d.flags[F_STEP_STATUS] = status

    return rebuild_body, parallel_body


class Engine:
    """The compiled kernels of one structure and how to call them."""

    def __init__(self, s: Structure) -> None:
        self.structure = s
        c = components(s)
        self.comps = c
        cpu = current_arch() in ("x64", "arm64")
        rebuild_body, parallel_body = parallel_layout(c, s.colours, cpu)
        workers = Workers(c, s.colours, cpu_threads() if cpu else 1, CPU_CHUNK)

        def kernel(name: str, body: Any, doc: str, **kw: Any) -> Any:
            return make_kernel(name, body, c.real, c.n_slots, doc=doc, **kw)

        self.run_fused = kernel(
            "run_fused", fused_layout(c), "Advance up to nsteps steps on one thread.",
            scalars={"nsteps": ti.i32, "step0": ti.i64}, returns=ti.i32,
        )  # fmt: skip
        self.rebuild_parallel = kernel(
            "rebuild_parallel", rebuild_body, "Rebuild the tables with parallel loops."
        )
        self.cells_from_xref = kernel(
            "cells_from_xref", c.partition.cells_of_last_build,
            "The cell lists of the last table build (after a state was restored).",
        )  # fmt: skip
        self.step_parallel = kernel(
            "step_parallel", parallel_body, "One step with parallel loops.",
            scalars={"step": ti.i64, "s": ti.i32},
        )  # fmt: skip
        self.run_workers = kernel(
            "run_workers", workers.body, "Advance up to nsteps steps with one worker a thread.",
            scalars={"nsteps": ti.i32, "step0": ti.i64, "epoch": ti.i32}, returns=ti.i32,
        )  # fmt: skip
        #: the parallel layout on CPUs runs persistent workers, unless a force has a
        #: per-step stage of its own parallel loops (space charge): then a kernel per step
        self.workers = cpu and s.layout == "parallel" and not c.integrator.has_prepare
        self._epoch = 0
        # On CPUs the parallel step runs as a one-kernel compute graph: its launch binds the
        # arrays in C++ (about 0.04 ms) instead of in Taichi's Python layer (about 0.2 ms),
        # a per-step cost as large as the work of a few thousand particles. Elsewhere (GPUs,
        # where launches are asynchronous) the kernel is launched directly.
        self._graph: Any = None
        if cpu and s.layout == "parallel":
            g = ti.graph.GraphBuilder()
            g.dispatch(self.step_parallel, *graph_args(self.step_parallel))
            self._graph = g.compile()
        #: launch the parallel step through the graph (False: directly, as on GPUs)
        self.use_graph = self._graph is not None
        self.diagnostics_kernel = contact_counts_kernel(c)

    # ------------------------------------------------------------------ host side

    @staticmethod
    def args(model: Model, state: State, scratch: Scratch) -> tuple:
        """The array arguments of the step kernels (kernels.ARRAYS)."""
        return bundle_args({**state.arrays, **model.dev, **scratch.arrays})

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
        if self.workers:
            done = 0
            while done < nsteps:
                n = min(nsteps - done, schedule.MAX_STEPS)
                self._epoch = self._epoch % (schedule.EPOCHS - 1) + 1
                k = int(self.run_workers(n, int(step0 + done), self._epoch, *args))
                done += k
                if k < n:
                    break
            return done
        done = 0
        flags = args[NAMES.index("flags")]
        rebuild = flags[F_REBUILD] != 0
        bound = dict(zip(NAMES, args)) if self.use_graph else None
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
