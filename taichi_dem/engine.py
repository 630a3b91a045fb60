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
many steps per launch, the pair pass over index blocks in three colours (blocks of one colour
never share a partner). Neither needs atomics and each sums every force in a fixed order:
every layout is deterministic (bit-identical reruns and restarts, whatever the thread count);
they differ from each other only in the order of the sums (round-off).
"""

import functools
from typing import Any

import taichi as ti

from . import schedule
from .arrays import Bundle
from .contact_counts import contact_counts_kernel
from .flags import F_BLOWUP, F_OVERFLOW, F_REBUILD, F_STEP_STATUS, V_SKIN_LEFT
from .kernels import NAMES, bundle_args, graph_args, make_kernel
from .model import Model, Structure, components
from .runtime import cpu_threads, current_arch, generation
from .state import Scratch, State

#: Taichi's CPU range-for gives each of its T threads one contiguous chunk of at least this
#: many iterations (the make_cpu_multithreaded_range_for pass; loop_config(block_dim) does not
#: change it): a loop over fewer than CPU_CHUNK x T items leaves threads idle
CPU_CHUNK = 512

# phase kinds of the parallel layout's schedule on CPUs (schedule.py)
K_STOP, K_START = 1, 9
K_CLEAR, K_COUNT, K_PREFIX, K_SCATTER, K_SORT, K_LISTS, K_TILES = 2, 3, 4, 5, 6, 7, 8
K_REACH = 10  # the partners' reach in index (the index blocks' size)
K_BLOCKS = 11  # + colour (0 to BLOCK_COLOURS - 1): the pair pass over index blocks
K_STEP = 14
K_PAIRS = 15  # + colour (0-3): the pair pass over tiles, where index blocks are too few
#: colours of index blocks: a block of at least half the reach reaches at most the next two
BLOCK_COLOURS = 3
#: fewer index blocks than this (partners far apart in index: a periodic domain, particles
#: numbered at random) and the pair pass runs over tiles in colours instead
MIN_BLOCKS = 2 * BLOCK_COLOURS
#: words of the sched array the workers keep between phases: the reach, block size and count
S_REACH, S_BLOCK, S_NBLOCKS = 1, 2, 3


class Engine:
    """The compiled kernels of one structure and how to call them."""

    def __init__(self, s: Structure) -> None:
        self.structure = s
        c = components(s)
        self.comps = c
        part, pairs, integ = c.partition, c.pairs, c.integrator
        L = c.ns
        s_colours = s.colours
        n_prm, n_iprm = c.layout.n_params, c.layout.n_iparams
        cpu = current_arch() in ("x64", "arm64")
        # CPU loops run over SLOTS slots, each a contiguous share of the work items (tiles of a
        # colour, particles): every thread gets an equal share however few the items, and a
        # slot's serial inner loop keeps pointers and parameters in registers. GPUs: one each.
        SLOTS = CPU_CHUNK * cpu_threads() if cpu else 0
        WORKERS = cpu_threads() if cpu else 1
        UNITS = 8 * WORKERS  # units per phase: a few per worker balance uneven ones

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

        def with_params(d: Any, prm: Any, iprm: Any) -> Any:
            """The bundle with the runtime parameters as local values (kept in registers);
            a plain Python call at compile time."""
            return Bundle(**{**d.__dict__, "prm": prm, "iprm": iprm})

        # ---------------------------------------------------------------- fused layout

        @ti.func
        def fused_step(d: ti.template(), step, s):
            """One step on one thread: the tables when due, the forces' per-step stage, the
            pair pass in index order (sequential in memory), each particle's step. The skin
            checks are skipped while the allowance since the table build lasts
            (Partition.spend_skin): the tables are rebuilt at the same steps."""
            if d.flags[F_REBUILD] != 0:
                part.rebuild_serial(d)
            if ok(d):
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
                if ok(d):
                    pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                    il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                    fused_step(with_params(d, pl, il), step0 + s, s)
                    if ok(d):
                        done += 1
            return done

        # ---------------------------------------------------------------- parallel layout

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
                            part.pair_tile(with_params(d, pl, il), c, m, pairs.particle)
            for slot in range(n_slots_of(d.iprm[ti.static(L.i_n)])):
                lo, hi = share(slot, d.iprm[ti.static(L.i_n)])
                if lo < hi:
                    pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
                    il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
                    for i in range(lo, hi):
                        integ.step(with_params(d, pl, il), i, step, s, True)
            d.fvals[V_SKIN_LEFT] = 0.0  # every step checks: none skipped after a layout change
            status = 0
            if ok(d):
                status = 1
                if d.flags[F_REBUILD] != 0:
                    status = 3
            d.flags[F_STEP_STATUS] = status

        # ------------------------------------------- parallel layout on CPUs: workers
        colours = tuple(range(s_colours))
        # One persistent worker per thread runs many steps per launch through the schedule
        # of schedule.py: the table build in the units of rebuild_body (cell and particle
        # ranges), the pair pass over index blocks in three colours (each block walked in
        # index order, as the fused layout walks all particles: sequential in memory, where
        # tiles in cell order gather particles from all over the arrays), each particle's
        # step in contiguous ranges; where blocks would be too few (partners far apart in
        # index), the tiles of parallel_body in colours. Deterministic for any thread count
        # (the blocks and that choice follow from the table alone); over blocks, the sums
        # of a particle's pair forces come in another order than in the fused layout or
        # the tile colours (round-off).

        @ti.func
        def units_of(d: ti.template(), kind):
            """Units of a phase: up to UNITS (a few per worker) contiguous shares."""
            count = count_of(d, kind)
            if kind == K_PREFIX or kind == K_TILES:
                count = 1
            elif kind == K_STOP:
                count = 0
            return ti.min(count, UNITS)

        @ti.func
        def count_of(d: ti.template(), kind):
            """The items a phase's units share (cells, particles, index blocks of a colour)."""
            count = d.iprm[ti.static(L.i_n)]
            if kind == K_CLEAR or kind == K_SORT:
                count = part.n_cells(d)
            elif kind >= K_PAIRS:
                count = part.colour_count(d, kind - K_PAIRS)
            elif kind >= K_BLOCKS and kind < K_STEP:
                count = blocks_of(d, kind - K_BLOCKS)
            return count

        @ti.func
        def first_pairs(d: ti.template()):
            """The pair pass's first phase: index blocks, or tiles where blocks are few."""
            k = K_BLOCKS
            if schedule.read(d, S_NBLOCKS) < MIN_BLOCKS:
                k = K_PAIRS
            return k

        @ti.func
        def blocks_of(d: ti.template(), c):
            """Index blocks of colour c: blocks c, c + BLOCK_COLOURS, ... of the block count."""
            k = schedule.read(d, S_NBLOCKS)
            return ti.max(0, (k - c + BLOCK_COLOURS - 1) // BLOCK_COLOURS)

        @ti.func
        def reach(d: ti.template(), lo, hi):
            """The largest j - i of the listed pairs (j > i) of particles lo..hi-1, into
            sched[S_REACH] (an atomic max, one per unit)."""
            cap = d.iprm[ti.static(L.i_cap_pairs)]
            r = 0
            for i in range(lo, hi):
                for k in range(d.nbc[i]):
                    r = ti.max(r, d.nb[part.slot(d, cap, 0, i, k)] - i)
            ti.atomic_max(d.sched[S_REACH], r)

        @ti.func
        def size_blocks(d: ti.template()):
            """Index blocks from the reach R (one thread, once the reach is known): blocks
            of B >= R / 2 particles (the last one longer), so that the pair pass of a block
            (particles i of the block and their partners j <= i + R) writes only particles of
            that block and of the next two; blocks BLOCK_COLOURS apart never meet, and all
            blocks of one colour run at once. Fewer than BLOCK_COLOURS blocks: one block.
            The blocks depend on the table only, not on the threads."""
            n = d.iprm[ti.static(L.i_n)]
            r = schedule.read(d, S_REACH)
            b = ti.max(1, (r + 1) // 2)
            k = n // b
            if k < BLOCK_COLOURS:
                k, b = 1, ti.max(n, 1)
            d.sched[S_BLOCK] = b
            d.sched[S_NBLOCKS] = k

        @ti.func
        def pair_block(d: ti.template(), b):
            """Pair contacts of the particles of index block b, in index order (as fused)."""
            size = schedule.read(d, S_BLOCK)
            lo = b * size
            hi = lo + size
            if b == schedule.read(d, S_NBLOCKS) - 1:
                hi = d.iprm[ti.static(L.i_n)]
            for i in range(lo, hi):
                if d.nbc[i] > 0:
                    pairs.particle(d, i)

        @ti.func
        def unit(d: ti.template(), kind, u, units, s):
            """Run unit u of a phase of kind at step offset s of this launch."""
            pl = ti.Vector([d.prm[k] for k in ti.static(range(n_prm))])
            il = ti.Vector([d.iprm[k] for k in ti.static(range(n_iprm))])
            unit_work(with_params(d, pl, il), kind, u, units, s)

        @ti.func
        def unit_work(dl: ti.template(), kind, u, units, s):
            lo, hi = schedule.share(u, units, count_of(dl, kind))
            step = dl.step0 + s
            if kind == K_STEP:
                for i in range(lo, hi):
                    integ.step(dl, i, step, s, True)
            elif kind >= K_PAIRS:
                for c in ti.static(colours):
                    if kind == K_PAIRS + c:
                        for m in range(lo, hi):
                            part.pair_tile(dl, c, m, pairs.particle)
            elif kind >= K_BLOCKS:
                for m in range(lo, hi):
                    pair_block(dl, kind - K_BLOCKS + BLOCK_COLOURS * m)
            elif kind == K_REACH:
                reach(dl, lo, hi)
            elif kind == K_CLEAR:
                for c_ in range(lo, hi):
                    part.clear_cell(dl, c_)
            elif kind == K_COUNT:
                for i in range(lo, hi):
                    part.bin_count(dl, i)
            elif kind == K_PREFIX:
                part.prefix_sum(dl)
            elif kind == K_SCATTER:
                for i in range(lo, hi):
                    part.scatter(dl, i)
            elif kind == K_SORT:
                for c_ in range(lo, hi):
                    part.sort_cell(dl, c_)
            elif kind == K_LISTS:
                for i in range(lo, hi):
                    part.build_lists(dl, i)
            elif kind == K_TILES:
                part.list_tiles(dl)
                part.finish(dl)

        @ti.func
        def start_of(d: ti.template(), s):
            """The first phase of step s of the launch: the table build when due, else the
            reach of the table (the launch's first step: the table may come from elsewhere)
            or the first block colour; a stop after the last step or at a fault."""
            kind = K_STOP
            if s < d.nsteps and ok(d):
                kind = K_REACH
                if s > 0:
                    kind = first_pairs(d)
                if d.flags[F_REBUILD] != 0:
                    kind = K_CLEAR
            return kind

        @ti.func
        def follow(d: ti.template(), kind, s):
            """The phase after one of kind at step offset s (read once all its units are
            done): the build stages, the table's reach, the block colours in order, then the
            particles' step; after it, the step is done unless a fault flag is raised (the
            host then stops)."""
            k, s2 = K_STOP, s
            if kind == K_START:  # the launch's first phase (s = -1)
                s2 = 0
                k = start_of(d, 0)
            elif kind == K_TILES:
                if ok(d):
                    k = K_REACH
            elif kind == K_REACH:
                size_blocks(d)
                k = first_pairs(d)
            elif kind == K_STEP:
                d.fvals[V_SKIN_LEFT] = 0.0  # every step checks: none skipped after a switch
                status = 0  # as parallel_body reports it (the state is the same)
                if ok(d):
                    status = 1 + 2 * ti.cast(d.flags[F_REBUILD] != 0, ti.i32)
                    d.sched[schedule.DONE] = s + 1
                    s2 = s + 1
                    k = start_of(d, s2)
                d.flags[F_STEP_STATUS] = status
            elif kind == K_BLOCKS + BLOCK_COLOURS - 1 or kind == K_PAIRS + s_colours - 1:
                k = K_STEP
            else:
                k = kind + 1
            return k, s2

        @ti.func
        def after(d: ti.template(), p, kind, s):
            """Publish record p: the first phase after (kind, s) that has units."""
            k, s2 = follow(d, kind, s)
            units = units_of(d, k)
            while k != K_STOP and units == 0:
                k, s2 = follow(d, k, s2)
                units = units_of(d, k)
            if k == K_REACH:
                d.sched[S_REACH] = 0  # the units take their maximum
            schedule.publish(d, p, k, units, s2, d.epoch)

        def with_launch(d: Any, nsteps: Any, step0: Any, epoch: Any) -> Any:
            """The bundle with the launch's scalars (a plain Python call at compile time)."""
            return Bundle(**{**d.__dict__, "nsteps": nsteps, "step0": step0, "epoch": epoch})

        @ti.func
        def workers_body(d: ti.template(), nsteps, step0, epoch):
            """Up to nsteps steps from absolute step step0, one worker per thread (launch
            epoch: see schedule.py); returns the steps completed."""
            for _ in range(1):
                d.sched[schedule.DONE] = 0
                after(with_launch(d, nsteps, step0, epoch), 0, K_START, -1)
            # Taichi gives each thread a contiguous chunk of at least CPU_CHUNK iterations:
            # one worker at the start of each chunk
            for w in range(CPU_CHUNK * WORKERS):
                if w % CPU_CHUNK == 0:
                    schedule.run(with_launch(d, nsteps, step0, epoch), epoch, unit, after, K_STOP)
            return d.sched[schedule.DONE]

        def kernel(name: str, body: Any, doc: str, **kw: Any) -> Any:
            return make_kernel(name, body, c.real, c.n_slots, doc=doc, **kw)

        self.run_fused = kernel(
            "run_fused", fused_body, "Advance up to nsteps steps on one thread.",
            scalars={"nsteps": ti.i32, "step0": ti.i64}, returns=ti.i32,
        )  # fmt: skip
        self.rebuild_parallel = kernel(
            "rebuild_parallel", rebuild_body, "Rebuild the tables with parallel loops."
        )
        self.cells_from_xref = kernel(
            "cells_from_xref", part.cells_of_last_build,
            "The cell lists of the last table build (after a state was restored).",
        )  # fmt: skip
        self.step_parallel = kernel(
            "step_parallel", parallel_body, "One step with parallel loops.",
            scalars={"step": ti.i64, "s": ti.i32},
        )  # fmt: skip
        self.run_workers = kernel(
            "run_workers", workers_body, "Advance up to nsteps steps with one worker a thread.",
            scalars={"nsteps": ti.i32, "step0": ti.i64, "epoch": ti.i32}, returns=ti.i32,
        )  # fmt: skip
        #: the parallel layout on CPUs runs persistent workers, unless a force has a
        #: per-step stage of its own parallel loops (space charge): then a kernel per step
        self.workers = cpu and s.layout == "parallel" and not integ.has_prepare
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
