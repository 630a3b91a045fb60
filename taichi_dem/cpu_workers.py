"""The parallel layout on CPUs: persistent workers, one per thread, many steps per launch.

The workers run the phases of :mod:`taichi_dem.schedule`: the table build in the units of
the step kernels' rebuild (cell and particle ranges), the table's *reach*, the pair pass over
*index blocks* in two colours, then each particle's step in contiguous ranges.

Index blocks: after each table build (and at each launch, whose table may come from
elsewhere) the reach R, the largest j - i of the listed pairs (half lists: j > i), sizes
blocks of max(R, N / 64) consecutive particles (the last one longer), so that the pair pass
of a block writes only its own particles and those of the next block; blocks two apart never
meet, and all blocks of one colour run at once (two colours). Each block is walked in index
order, as the fused layout walks all particles, so a worker reads the particle arrays and the
slot rows of the tables nearly in sequence (tiles walked cell by cell gather their particles
from all over the arrays: half the speed once the arrays outgrow the caches). Where blocks
would be too few (partners far apart in index: a periodic domain, particles numbered at
random) the pair pass runs over the tiles in colours instead, as the kernel per step does.

Deterministic for any thread count: the blocks and that choice follow from the table alone,
and which worker runs a unit changes no result. Over blocks, a particle's pair forces are
summed in another order than in the fused layout or the tile colours (round-off).
"""

from typing import Any

import taichi as ti

from . import schedule
from .flags import F_REBUILD, F_STEP_STATUS, V_SKIN_LEFT, running

# phase kinds (schedule.py records carry them)
K_STOP, K_START = 1, 9
K_CLEAR, K_COUNT, K_PREFIX, K_SCATTER, K_SORT, K_LISTS, K_TILES = 2, 3, 4, 5, 6, 7, 8
K_REACH = 10  # the partners' reach in index (the index blocks' size)
K_BLOCKS = 11  # + colour (0 to BLOCK_COLOURS - 1): the pair pass over index blocks
K_STEP = 14
K_PAIRS = 15  # + colour (0-3): the pair pass over tiles, where index blocks are too few
#: colours of index blocks: a block at least as long as the reach reaches at most the next
BLOCK_COLOURS = 2
#: index blocks aimed at: blocks of N / BLOCKS particles where the reach allows, so that a
#: block's partners beyond it (at most the reach) are a small part of it and the arrays are
#: read about once per step (N (1 + reach / block) particles touched)
BLOCKS = 64
#: fewer index blocks than this (partners far apart in index: a periodic domain, particles
#: numbered at random) and the pair pass runs over tiles in colours instead
MIN_BLOCKS = 2 * BLOCK_COLOURS
#: words of the sched array the workers keep between phases: the reach, block size and count
S_REACH, S_BLOCK, S_NBLOCKS = 1, 2, 3


@ti.data_oriented
class Workers:
    """The workers' phases over the components of a structure (comps: model.components).

    colours: the tile colours of the structure; threads: the workers; chunk: the iterations
    Taichi's CPU range-for gives each thread at least (one worker starts at each chunk)."""

    def __init__(self, comps: Any, colours: int, threads: int, chunk: int) -> None:
        self.part, self.pairs, self.integ = comps.partition, comps.pairs, comps.integrator
        self.L = comps.ns
        self.n_prm, self.n_iprm = comps.layout.n_params, comps.layout.n_iparams
        self.colours = colours
        self.threads = threads
        self.chunk = chunk
        self.units = 8 * threads  # units per phase: a few per worker balance uneven ones

    # ------------------------------------------------------------------ units

    @ti.func
    def units_of(self, d: ti.template(), kind):
        """Units of a phase: up to a few per worker, contiguous shares."""
        count = self.count_of(d, kind)
        if kind == K_PREFIX or kind == K_TILES:
            count = 1
        elif kind == K_STOP:
            count = 0
        return ti.min(count, ti.static(self.units))

    @ti.func
    def count_of(self, d: ti.template(), kind):
        """The items a phase's units share (cells, particles, blocks or tiles of a colour)."""
        count = d.iprm[ti.static(self.L.i_n)]
        if kind == K_CLEAR or kind == K_SORT:
            count = self.part.n_cells(d)
        elif kind >= K_PAIRS:
            count = self.part.colour_count(d, kind - K_PAIRS)
        elif kind >= K_BLOCKS and kind < K_STEP:
            count = self.blocks_of(d, kind - K_BLOCKS)
        return count

    @ti.func
    def unit(self, d: ti.template(), kind, u, units, s):
        """Run unit u of a phase of kind at step offset s of this launch."""
        pl = ti.Vector([d.prm[k] for k in ti.static(range(self.n_prm))])
        il = ti.Vector([d.iprm[k] for k in ti.static(range(self.n_iprm))])
        self.unit_work(d.but(prm=pl, iprm=il), kind, u, units, s)

    @ti.func
    def unit_work(self, dl: ti.template(), kind, u, units, s):
        part = self.part
        lo, hi = schedule.share(u, units, self.count_of(dl, kind))
        step = dl.step0 + s
        if kind == K_STEP:
            for i in range(lo, hi):
                self.integ.step(dl, i, step, s, True)
        elif kind >= K_PAIRS:
            for c in ti.static(range(self.colours)):
                if kind == K_PAIRS + c:
                    for m in range(lo, hi):
                        part.pair_tile(dl, c, m, self.pairs.particle)
        elif kind >= K_BLOCKS:
            for m in range(lo, hi):
                self.pair_block(dl, kind - K_BLOCKS + BLOCK_COLOURS * m)
        elif kind == K_REACH:
            self.reach(dl, lo, hi)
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

    # ------------------------------------------------------------------ index blocks

    @ti.func
    def first_pairs(self, d: ti.template()):
        """The pair pass's first phase: index blocks, or tiles where blocks are few."""
        k = K_BLOCKS
        if schedule.read(d, S_NBLOCKS) < MIN_BLOCKS:
            k = K_PAIRS
        return k

    @ti.func
    def blocks_of(self, d: ti.template(), c):
        """Index blocks of colour c: blocks c, c + BLOCK_COLOURS, ... of the block count."""
        k = schedule.read(d, S_NBLOCKS)
        return ti.max(0, (k - c + BLOCK_COLOURS - 1) // BLOCK_COLOURS)

    @ti.func
    def reach(self, d: ti.template(), lo, hi):
        """The largest j - i of the listed pairs (j > i) of particles lo..hi-1, into
        sched[S_REACH] (an atomic max, one per unit)."""
        cap = d.iprm[ti.static(self.L.i_cap_pairs)]
        r = 0
        for i in range(lo, hi):
            for k in range(d.nbc[i]):
                r = ti.max(r, d.nb[self.part.slot(d, cap, 0, i, k)] - i)
        ti.atomic_max(d.sched[S_REACH], r)

    @ti.func
    def size_blocks(self, d: ti.template()):
        """Index blocks from the reach R (one thread, once the reach is known): blocks of
        B = max(R, N / BLOCKS) particles (the last one longer), so that the pair pass of a
        block (particles i of the block and their partners j <= i + R) writes only
        particles of that block and of the next. Fewer than BLOCK_COLOURS blocks: one."""
        n = d.iprm[ti.static(self.L.i_n)]
        r = schedule.read(d, S_REACH)
        b = ti.max(1, ti.max(r, n // BLOCKS))
        k = n // b
        if k < BLOCK_COLOURS:
            k, b = 1, ti.max(n, 1)
        d.sched[S_BLOCK] = b
        d.sched[S_NBLOCKS] = k

    @ti.func
    def pair_block(self, d: ti.template(), b):
        """Pair contacts of the particles of index block b, in index order (as fused)."""
        size = schedule.read(d, S_BLOCK)
        lo = b * size
        hi = lo + size
        if b == schedule.read(d, S_NBLOCKS) - 1:
            hi = d.iprm[ti.static(self.L.i_n)]
        for i in range(lo, hi):
            if d.nbc[i] > 0:
                self.pairs.particle(d, i)

    # ------------------------------------------------------------------ the phases' order

    @ti.func
    def start_of(self, d: ti.template(), s):
        """The first phase of step s of the launch: the table build when due, else the
        reach of the table (the launch's first step: the table may come from elsewhere)
        or the first pair phase; a stop after the last step or at a fault."""
        kind = K_STOP
        if s < d.nsteps and running(d):
            kind = K_REACH
            if s > 0:
                kind = self.first_pairs(d)
            if d.flags[F_REBUILD] != 0:
                kind = K_CLEAR
        return kind

    @ti.func
    def follow(self, d: ti.template(), kind, s):
        """The phase after one of kind at step offset s (read once all its units are
        done): the build stages, the table's reach, the pair phases in order, then the
        particles' step; after it, the step is done unless a fault flag is raised (the
        host then stops)."""
        k, s2 = K_STOP, s
        if kind == K_START:  # the launch's first phase (s = -1)
            s2 = 0
            k = self.start_of(d, 0)
        elif kind == K_TILES:
            if running(d):
                k = K_REACH
        elif kind == K_REACH:
            self.size_blocks(d)
            k = self.first_pairs(d)
        elif kind == K_STEP:
            d.fvals[V_SKIN_LEFT] = 0.0  # every step checks: none skipped after a switch
            status = 0  # as the kernel per step reports it (the state is the same)
            if running(d):
                status = 1 + 2 * ti.cast(d.flags[F_REBUILD] != 0, ti.i32)
                d.sched[schedule.DONE] = s + 1
                s2 = s + 1
                k = self.start_of(d, s2)
            d.flags[F_STEP_STATUS] = status
        elif kind == K_BLOCKS + BLOCK_COLOURS - 1 or kind == K_PAIRS + self.colours - 1:
            k = K_STEP
        else:
            k = kind + 1
        return k, s2

    @ti.func
    def after(self, d: ti.template(), p, kind, s):
        """Publish record p: the first phase after (kind, s) that has units."""
        k, s2 = self.follow(d, kind, s)
        units = self.units_of(d, k)
        while k != K_STOP and units == 0:
            k, s2 = self.follow(d, k, s2)
            units = self.units_of(d, k)
        if k == K_REACH:
            d.sched[S_REACH] = 0  # the units take their maximum
        schedule.publish(d, p, k, units, s2, d.epoch)

    @ti.func
    def body(self, d: ti.template(), nsteps, step0, epoch):
        """Up to nsteps steps from absolute step step0, one worker per thread (launch
        epoch: see schedule.py); returns the steps completed."""
        for _ in range(1):
            d.sched[schedule.DONE] = 0
            self.after(d.but(nsteps=nsteps, step0=step0, epoch=epoch), 0, K_START, -1)
        # Taichi gives each thread a contiguous chunk of at least `chunk` iterations: one
        # worker at the start of each chunk
        for w in range(ti.static(self.chunk * self.threads)):
            if w % ti.static(self.chunk) == 0:
                schedule.run(d.but(nsteps=nsteps, step0=step0, epoch=epoch), epoch,
                             self.unit, self.after, K_STOP)  # fmt: skip
        return d.sched[schedule.DONE]
