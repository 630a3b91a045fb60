"""Neighbour search: grid binning and the fixed-capacity contact tables.

Particles are binned on a uniform grid of cells no smaller than 2 r_max + skin (a counting sort:
count per cell, exclusive prefix sum, scatter, then each cell's particles sorted by index so
the result does not depend on thread timing). Each particle i then lists

- its neighbours j > i within r_i + r_j + skin (the pair table, a half list), and
- the walls within r_i + skin of it (the wall table),

each slot with an explicit active flag and a history vector (the slots the contact sub-models
declared). Every table has two layers: ``[0]`` the current lists, ``[1]`` the lists of the
previous build, from which each rebuild carries the active flag and history of the pairs that
persist, so history survives re-binning. Tables are rebuilt when a particle has moved more
than half the skin since the last build (then no pair or wall can have come into contact
unlisted). A list longer than its capacity sets an overflow flag in the kernel; the step is
abandoned before any state changed and the host grows the table
(:func:`taichi_dem.tables.grown`) and refills it from layer [1] (rebuild flag 2), or stops
with a clear error past ``contact.max_capacity``.

The parallel layout computes pair forces tile by tile (TILE x TILE cells) in four colours:
tiles of one colour are a tile apart, so their particles' partners never coincide and all
tiles of a colour run in parallel without atomics, in a fixed order (deterministic).
"""

import math
from dataclasses import dataclass, replace

import taichi as ti

from . import walls as W
from .flags import (
    F_OVERFLOW,
    F_OVERFLOW_COUNT,
    F_OVERFLOW_PARTICLE,
    F_REBUILD,
    F_REBUILDS,
    V_SKIN_LEFT,
)

#: cells per tile side in y (and in x unless a narrow periodic box needs fewer, >= 2)
TILE = 4


@dataclass(frozen=True)
class Grid:
    """A uniform binning grid (SI units): nx x ny cells of side cell from (x0, y0)."""

    nx: int
    ny: int
    cell: float
    x0: float
    y0: float
    period: float  # 0 when x is not periodic
    tile_x: int = TILE  # cells per tile in x

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny

    @property
    def n_tiles(self) -> int:
        return -(-self.nx // self.tile_x) * -(-self.ny // TILE)


MAX_CELLS = 4_000_000


def grid_layout(
    box: tuple[float, float, float, float], cell_min: float, periodic: bool, n: int
) -> Grid:
    """Cells of at least cell_min covering box = (xlo, xhi, ylo, yhi).

    A periodic x direction is always divided into a whole number of equal cells, a multiple of
    twice the tile width (the colouring of the pair pass), also when cells are enlarged to
    bound the grid's memory (at most max(4e6, 4 n) cells): the cells tile the period exactly,
    so no pair across the seam is missed. Particles outside the
    box are clamped into the edge cells, which keeps the search exact.
    """
    xlo, xhi, ylo, yhi = box
    width = xhi - xlo
    limit = max(MAX_CELLS, 4 * n)
    cell = cell_min
    while True:
        tile_x = TILE
        if periodic:
            fit = int(math.floor(width / cell))
            tile_x = max(2, min(TILE, fit // 2))
            nx = 2 * tile_x * (fit // (2 * tile_x))
            if nx < 4:
                raise ValueError(
                    f"periodic period {width:g} m is shorter than four neighbour cells "
                    f"({4 * cell:g} m); widen domain.xmin..xmax"
                )
            cell_x = width / nx
        else:
            nx = max(1, int(math.ceil(width / cell)))
            cell_x = cell
        ny = max(1, int(math.ceil((yhi - ylo) / cell_x)))
        if nx * ny <= limit:
            return Grid(nx, ny, cell_x, xlo, ylo, width if periodic else 0.0, tile_x)
        cell *= 1.5


#: strips per colour below which the CPU parallel layout keeps TILE x TILE tiles
MIN_STRIPS = 8


def strips(grid: Grid) -> Grid:
    """The grid with full-width tiles (strips of TILE cell rows, two colours) for the parallel
    layout on CPUs, when each colour has at least MIN_STRIPS strips (the rule does not depend
    on the thread count, so neither do the results).

    One colour pass then walks half the grid's rows in row order instead of a quarter of the
    tiles scattered over all of it: particles numbered row by row (generated beds) are visited
    in nearly sequential memory, and the four passes do not each stream every particle's data
    through the cache. A strip wraps around a periodic x by itself and is walked by one thread,
    so it stays race-free.
    """
    if -(-grid.ny // TILE) // 2 < MIN_STRIPS:
        return grid
    return replace(grid, tile_x=grid.nx)


def colours(grid: Grid) -> int:
    """Colour passes the parallel pair loop needs on this grid: 2 for strips (tiles of the
    full width: colour by % 2), else 4 ((bx % 2) * 2 + by % 2); see Partition.list_tiles."""
    return 2 if grid.tile_x >= grid.nx else 4


@ti.data_oriented
class Partition:
    """The binning and table-building ``@ti.func``s of one structure.

    Flat table indexing, slot-major: slot (layer, i, k) of a table of capacity cap is
    (layer * cap + k) * n + i (:meth:`slot`), so that the k-th slots of consecutive particles
    are adjacent in memory and a pass over the particles streams the few slots in use densely;
    counts are at layer * n + i (see :mod:`taichi_dem.arrays`).
    """

    def __init__(self, periodic: bool, parallel: bool, has_walls: bool, local: bool) -> None:
        self.periodic = periodic
        self.local = local
        self.parallel = parallel
        self.has_walls = has_walls

    def bind(self, ns, real, n_slots: int) -> None:
        self.L = ns
        self.real = real
        self.n_slots = n_slots

    @ti.func
    def slot(self, d: ti.template(), cap, layer, i, k):
        """Index of slot k of particle i in layer 0 (current) or 1 (previous) of a table of
        capacity cap: (layer cap + k) n + i."""
        return (layer * cap + k) * d.iprm[ti.static(self.L.i_n)] + i

    # ------------------------------------------------------------------ geometry
    # Absolute frame (float64): kin[i] holds the position in metres. Local frame (float32):
    # kin[i] holds the position relative to the lattice point org[i] * H (H a power of two
    # of about a cell, so org * H is exact), re-based at every table build. Separations are
    # formed from integer lattice differences plus small relative coordinates, so float32
    # resolves overlaps to ~1e-7 of a cell anywhere in the domain, not of the coordinate.

    @ti.func
    def min_image(self, d: ti.template(), v):
        """Minimum-image separation in a periodic x direction (identity otherwise), m."""
        r = v
        if ti.static(self.periodic):
            period = d.prm[ti.static(self.L.p_period)]
            r = ti.Vector([v[0] - period * ti.round(v[0] / period), v[1]])
        return r

    @ti.func
    def origin(self, d: ti.template(), i):
        """The lattice point of particle i's frame (m; zero in the absolute frame)."""
        o = ti.Vector([0.0, 0.0], self.real)
        if ti.static(self.local):
            h = d.prm[ti.static(self.L.p_lattice)]
            g = d.org[i]
            o = ti.Vector([ti.cast(g[0], self.real) * h, ti.cast(g[1], self.real) * h])
        return o

    @ti.func
    def sep(self, d: ti.template(), i, xi, j, xj):
        """Separation x_j - x_i (m, minimum image) of particles i and j from their frame
        positions xi, xj (kin[.][0:2])."""
        r = xj - xi
        if ti.static(self.local):
            h = d.prm[ti.static(self.L.p_lattice)]
            gi, gj = d.org[i], d.org[j]
            ox = ti.cast(gj[0] - gi[0], self.real) * h
            oy = ti.cast(gj[1] - gi[1], self.real) * h
            if ti.static(self.periodic):
                period = d.prm[ti.static(self.L.p_period)]
                ox = ox - period * ti.round((ox + r[0]) / period)  # exact: both near period
            r = ti.Vector([ox + r[0], oy + r[1]])
        else:
            r = self.min_image(d, r)
        return r

    @ti.func
    def absolute(self, d: ti.template(), i, x):
        """Absolute position (m) of particle i from its frame position x (periodic x wrapped
        into the period; rounded to the coordinate's precision)."""
        p = x
        if ti.static(self.local):
            p = self.origin(d, i) + x
            if ti.static(self.periodic):
                x0 = d.prm[ti.static(self.L.p_grid_x0)]
                period = d.prm[ti.static(self.L.p_period)]
                p[0] = p[0] - period * ti.floor((p[0] - x0) / period)
        return p

    @ti.func
    def rebase(self, d: ti.template(), i):
        """Local frame: move particle i's frame to the lattice point below it (and wrap a
        periodic x), keeping its physical position; the relative coordinate changes by
        exact multiples of H, so it is rounded at the precision of a cell only."""
        if ti.static(self.local):
            h = d.prm[ti.static(self.L.p_lattice)]
            hinv = d.prm[ti.static(self.L.p_lattice_inv)]
            k = d.kin[i]
            g = d.org[i]
            x = ti.Vector([k[0], k[1]])
            sx = ti.cast(ti.floor(x[0] * hinv), ti.i32)
            sy = ti.cast(ti.floor(x[1] * hinv), ti.i32)
            x = ti.Vector([x[0] - ti.cast(sx, self.real) * h, x[1] - ti.cast(sy, self.real) * h])
            g = ti.Vector([g[0] + sx, g[1] + sy])
            if ti.static(self.periodic):
                x0 = d.prm[ti.static(self.L.p_grid_x0)]
                period = d.prm[ti.static(self.L.p_period)]
                ox = ti.cast(g[0], self.real) * h
                wrap = ti.floor((ox + x[0] - x0) / period)
                if wrap != 0.0:
                    # the new frame position: (old lattice point - wrap period - new lattice
                    # point) + x, in this order (the first difference is exact)
                    px = (ox - wrap * period) + x[0]
                    g0 = ti.cast(ti.floor(px * hinv), ti.i32)
                    x[0] = ((ox - wrap * period) - ti.cast(g0, self.real) * h) + x[0]
                    g[0] = g0
            d.kin[i] = ti.Vector([x[0], x[1], k[2], k[3], k[4], k[5], k[6], k[7]])
            d.org[i] = g

    @ti.func
    def wall_in_frame(self, d: ti.template(), i, k):
        """(kind, a, b) of wall k in particle i's frame: the points of a segment (and the
        point of a half-plane, whose b is its normal) moved by -origin (exact near the
        particle: both are close floats)."""
        wg = d.wall_geom[k]
        kind = d.wall_info[k][0]
        a = ti.Vector([wg[0], wg[1]])
        b = ti.Vector([wg[2], wg[3]])
        if ti.static(self.local):
            a, b = W.in_frame(kind, a, b, self.origin(d, i))
        return kind, a, b

    @ti.func
    def cell_coords(self, d: ti.template(), p):
        inv = d.prm[ti.static(self.L.p_cell_inv)]
        nx = d.iprm[ti.static(self.L.i_grid_nx)]
        ny = d.iprm[ti.static(self.L.i_grid_ny)]
        cx = ti.cast(ti.floor((p[0] - d.prm[ti.static(self.L.p_grid_x0)]) * inv), ti.i32)
        cy = ti.cast(ti.floor((p[1] - d.prm[ti.static(self.L.p_grid_y0)]) * inv), ti.i32)
        if ti.static(self.periodic):
            cx = cx % nx
        else:
            cx = ti.min(ti.max(cx, 0), nx - 1)
        cy = ti.min(ti.max(cy, 0), ny - 1)
        return cx, cy

    @ti.func
    def pos(self, d: ti.template(), i):
        """Particle i's position in its frame (m)."""
        k = d.kin[i]
        return ti.Vector([k[0], k[1]])

    # ------------------------------------------------------------------ binning (counting sort)
    # cells[c]: count, cells[stride + c]: start, cells[2 stride + c]: fill; stride = ncell + 1

    @ti.func
    def n_cells(self, d: ti.template()):
        return d.iprm[ti.static(self.L.i_grid_nx)] * d.iprm[ti.static(self.L.i_grid_ny)]

    @ti.func
    def clear_cell(self, d: ti.template(), c):
        d.cells[c] = 0

    @ti.func
    def bin_count(self, d: ti.template(), i):
        self.rebase(d, i)
        self.bin_count_at(d, i, self.absolute(d, i, self.pos(d, i)))

    @ti.func
    def bin_count_at(self, d: ti.template(), i, p):
        cx, cy = self.cell_coords(d, p)
        c = cy * d.iprm[ti.static(self.L.i_grid_nx)] + cx
        d.pcell[i] = c
        ti.atomic_add(d.cells[c], 1)

    @ti.func
    def cells_of_last_build(self, d: ti.template()):
        """The sorted cell lists of the last table build, from its positions (xref): what
        a restored state needs to walk its tables (same arithmetic, same result)."""
        for c in range(self.n_cells(d)):
            self.clear_cell(d, c)
        for i in range(d.iprm[ti.static(self.L.i_n)]):
            self.bin_count_at(d, i, self.absolute(d, i, d.xref[i]))
        for _ in range(1):
            self.prefix_sum(d)
        for i in range(d.iprm[ti.static(self.L.i_n)]):
            self.scatter(d, i)
        for c in range(self.n_cells(d)):
            self.sort_cell(d, c)
        for _ in range(1):
            self.list_tiles(d)

    @ti.func
    def prefix_sum(self, d: ti.template()):
        """Serial exclusive prefix sum of the cell counts (starts and fill pointers)."""
        ncell = self.n_cells(d)
        stride = ncell + 1
        acc = 0
        for c in range(ncell):
            d.cells[stride + c] = acc
            d.cells[2 * stride + c] = acc
            acc += d.cells[c]
        d.cells[stride + ncell] = acc

    @ti.func
    def scatter(self, d: ti.template(), i):
        stride = self.n_cells(d) + 1
        slot = ti.atomic_add(d.cells[2 * stride + d.pcell[i]], 1)
        d.pcell[d.iprm[ti.static(self.L.i_n)] + slot] = i

    @ti.func
    def sort_cell(self, d: ti.template(), c):
        """Insertion sort of one cell's particle indices (order independent of threads)."""
        stride = self.n_cells(d) + 1
        n = d.iprm[ti.static(self.L.i_n)]
        lo, hi = d.cells[stride + c], d.cells[stride + c + 1]
        for s in range(lo + 1, hi):
            v = d.pcell[n + s]
            t = s
            while t > lo and d.pcell[n + t - 1] > v:
                d.pcell[n + t] = d.pcell[n + t - 1]
                t -= 1
            d.pcell[n + t] = v

    # ------------------------------------------------------------------ tables

    @ti.func
    def keep_previous(self, d: ti.template(), i):
        """Copy particle i's current lists to layer [1] (what the rebuild carries from)."""
        n = d.iprm[ti.static(self.L.i_n)]
        cap = d.iprm[ti.static(self.L.i_cap_pairs)]
        cnt = d.nbc[i]
        for k in range(cnt):
            d.nb[self.slot(d, cap, 1, i, k)] = d.nb[self.slot(d, cap, 0, i, k)]
            d.nbh[self.slot(d, cap, 1, i, k)] = d.nbh[self.slot(d, cap, 0, i, k)]
        d.nbc[n + i] = cnt
        if ti.static(self.has_walls):
            wcap = d.iprm[ti.static(self.L.i_cap_walls)]
            cw = d.wlc[i]
            for k in range(cw):
                d.wl[self.slot(d, wcap, 1, i, k)] = d.wl[self.slot(d, wcap, 0, i, k)]
                d.wlh[self.slot(d, wcap, 1, i, k)] = d.wlh[self.slot(d, wcap, 0, i, k)]
            d.wlc[n + i] = cw

    @ti.func
    def overflow(self, d: ti.template(), kind, i, count):
        """Raise the overflow flag (plain stores: when several particles overflow at once any
        one is reported; the host grows at least twofold and retries until the lists fit).
        No atomic_max: it is not available on every backend (software Vulkan)."""
        d.flags[F_OVERFLOW] = kind
        d.flags[F_OVERFLOW_PARTICLE] = i
        d.flags[F_OVERFLOW_COUNT] = count

    @ti.func
    def fill_pairs(self, d: ti.template(), i):
        """List neighbours j > i within r_i + r_j + skin, carrying flag and history."""
        n = d.iprm[ti.static(self.L.i_n)]
        cap = d.iprm[ti.static(self.L.i_cap_pairs)]
        stride = self.n_cells(d) + 1
        cnt_old = d.nbc[n + i]
        xi = self.pos(d, i)
        ri = d.prop[i][0]
        skin = d.prm[ti.static(self.L.p_skin)]
        nx = d.iprm[ti.static(self.L.i_grid_nx)]
        ny = d.iprm[ti.static(self.L.i_grid_ny)]
        cx, cy = d.pcell[i] % nx, d.pcell[i] // nx
        cnt = 0
        for dy in ti.static(range(-1, 2)):
            yy = cy + dy
            if 0 <= yy < ny:
                for dx in ti.static(range(-1, 2)):
                    xx = cx + dx
                    ok = True
                    if ti.static(self.periodic):
                        xx = (xx + nx) % nx
                    else:
                        ok = 0 <= xx < nx
                    if ok:
                        c = yy * nx + xx
                        for s in range(d.cells[stride + c], d.cells[stride + c + 1]):
                            j = d.pcell[n + s]
                            if j > i:
                                dv = self.sep(d, i, xi, j, self.pos(d, j))
                                cut = ri + d.prop[j][0] + skin
                                if dv.dot(dv) < cut * cut:
                                    if cnt < cap:
                                        h = ti.Vector.zero(self.real, ti.static(self.n_slots))
                                        for k in range(cnt_old):
                                            old = self.slot(d, cap, 1, i, k)
                                            if d.nb[old] == j:
                                                h = d.nbh[old]
                                        d.nb[self.slot(d, cap, 0, i, cnt)] = j
                                        d.nbh[self.slot(d, cap, 0, i, cnt)] = h
                                    else:
                                        self.overflow(d, 1, i, cnt + 1)
                                    cnt += 1
        d.nbc[i] = ti.min(cnt, cap)

    @ti.func
    def fill_walls(self, d: ti.template(), i):
        """List the walls within r_i + skin of particle i, carrying flag and history."""
        n = d.iprm[ti.static(self.L.i_n)]
        wcap = d.iprm[ti.static(self.L.i_cap_walls)]
        cnt_old = d.wlc[n + i]
        xi = self.pos(d, i)
        reach = d.prop[i][0] + d.prm[ti.static(self.L.p_skin)]
        cnt = 0
        for k in range(d.iprm[ti.static(self.L.i_n_walls)]):
            kind, a, b = self.wall_in_frame(d, i, k)
            gap, _n = W.wall_gap(kind, a, b, xi)
            if gap < reach:
                if cnt < wcap:
                    h = ti.Vector.zero(self.real, ti.static(self.n_slots))
                    for m in range(cnt_old):
                        old = self.slot(d, wcap, 1, i, m)
                        if d.wl[old] == k:
                            h = d.wlh[old]
                    d.wl[self.slot(d, wcap, 0, i, cnt)] = k
                    d.wlh[self.slot(d, wcap, 0, i, cnt)] = h
                else:
                    self.overflow(d, 2, i, cnt + 1)
                cnt += 1
        d.wlc[i] = ti.min(cnt, wcap)

    @ti.func
    def build_lists(self, d: ti.template(), i):
        """Rebuild particle i's pair and wall lists (flag 1 keeps the current lists first)."""
        if d.flags[F_REBUILD] == 1:
            self.keep_previous(d, i)
        self.fill_pairs(d, i)
        if ti.static(self.has_walls):
            self.fill_walls(d, i)
        d.xref[i] = self.pos(d, i)

    # ------------------------------------------------------------------ colours
    # tiles of TILE x TILE cells coloured (tx mod 2, ty mod 2): two tiles of one colour are a
    # tile (>= 2 cells) apart, so the particles of one tile and their partners (within one
    # cell of their own) never meet those of another: all tiles of a colour can write their
    # pair forces at the same time, race-free, and each tile in a fixed serial order

    @ti.func
    def tiles(self, d: ti.template()):
        nx = d.iprm[ti.static(self.L.i_grid_nx)]
        ny = d.iprm[ti.static(self.L.i_grid_ny)]
        tx = d.iprm[ti.static(self.L.i_tile_x)]
        return (nx + tx - 1) // tx, (ny + TILE - 1) // TILE

    @ti.func
    def list_tiles(self, d: ti.template()):
        """Serial: the occupied tiles of each colour, in tile order, into d.tiles
        ([4 counts][4 offsets][tile indices]): the pair pass visits only these, so a sparse
        grid (a tall box, a wide domain) costs nothing per step for its empty cells."""
        nx = d.iprm[ti.static(self.L.i_grid_nx)]
        ny = d.iprm[ti.static(self.L.i_grid_ny)]
        tx = d.iprm[ti.static(self.L.i_tile_x)]
        stride = nx * ny + 1
        ntx, nty = self.tiles(d)
        for c in range(4):
            d.tiles[c] = 0
        for t in range(ntx * nty):
            if self.tile_occupied(d, t, ntx, tx, nx, ny, stride):
                bx, by = t % ntx, t // ntx
                c = (bx % 2) * 2 + by % 2
                d.tiles[c] = d.tiles[c] + 1  # a plain store: atomics in loops fail on llvmpipe
        acc = 8
        for c in range(4):
            d.tiles[4 + c] = acc
            acc += d.tiles[c]
            d.tiles[c] = 0
        for t in range(ntx * nty):
            if self.tile_occupied(d, t, ntx, tx, nx, ny, stride):
                bx, by = t % ntx, t // ntx
                c = (bx % 2) * 2 + by % 2
                d.tiles[d.tiles[4 + c] + d.tiles[c]] = t
                d.tiles[c] = d.tiles[c] + 1
        if self.full_width(d):
            # full-width tiles (strips): the particles of each strip, in index order, at the
            # strip's own range of the sorted order (a strip's cells are consecutive there);
            # the pair pass walks them as the fused layout does, in nearly sequential memory
            # (cell by cell it would interleave the particle rows that share a cell row). The
            # cells' fill pointers, spent after the scatter, serve as the strips' cursors.
            n = d.iprm[ti.static(self.L.i_n)]
            for b in range(nty):
                d.cells[2 * stride + b] = d.cells[stride + b * TILE * nx]
            for i in range(n):
                b = d.pcell[i] // nx // TILE
                p = d.cells[2 * stride + b]
                d.pcell[2 * n + p] = i
                d.cells[2 * stride + b] = p + 1

    @ti.func
    def tile_occupied(self, d: ti.template(), t, ntx, tx, nx, ny, stride):
        bx, by = t % ntx, t // ntx
        found = False
        for cy in range(by * TILE, ti.min((by + 1) * TILE, ny)):
            lo = d.cells[stride + cy * nx + bx * tx]
            hi = d.cells[stride + cy * nx + ti.min((bx + 1) * tx, nx)]
            if hi > lo:
                found = True
        return found

    @ti.func
    def full_width(self, d: ti.template()):
        """Whether each tile spans the grid's width (strips; host side: :func:`colours`)."""
        return d.iprm[ti.static(self.L.i_tile_x)] >= d.iprm[ti.static(self.L.i_grid_nx)]

    @ti.func
    def colour_count(self, d: ti.template(), c):
        """Number of occupied tiles of colour c (0..3)."""
        return d.tiles[c]

    @ti.func
    def pair_tile(self, d: ti.template(), c, m, pair: ti.template()):
        """Call pair(d, i) for the particles of the m-th occupied tile of colour c: in a
        tile narrower than the grid cell by cell (row-major in the tile; a tile row's cells
        are one contiguous range of the sorted order) and in each cell in sorted order; in
        a full-width tile (a strip) in index order, from the list of list_tiles."""
        nx = d.iprm[ti.static(self.L.i_grid_nx)]
        ny = d.iprm[ti.static(self.L.i_grid_ny)]
        tx = d.iprm[ti.static(self.L.i_tile_x)]
        n = d.iprm[ti.static(self.L.i_n)]
        stride = nx * ny + 1
        ntx, _nty = self.tiles(d)
        t = d.tiles[d.tiles[4 + c] + m]
        bx, by = t % ntx, t // ntx
        cy0, cy1 = by * TILE, ti.min((by + 1) * TILE, ny)
        if self.full_width(d):  # a strip: its particles in index order (list_tiles)
            for s_ in range(d.cells[stride + cy0 * nx], d.cells[stride + cy1 * nx]):
                pair(d, d.pcell[2 * n + s_])
        else:
            x0, x1 = bx * tx, ti.min((bx + 1) * tx, nx)
            for cy in range(cy0, cy1):
                for s_ in range(d.cells[stride + cy * nx + x0], d.cells[stride + cy * nx + x1]):
                    pair(d, d.pcell[n + s_])

    # ------------------------------------------------------------------ skin

    @ti.func
    def skin_check(self, d: ti.template(), i, x):
        """Request a table build when particle i (now at x) moved over half the skin."""
        dr = x - d.xref[i]  # local frame: the frame moves only at table builds
        if ti.static(not self.local):
            dr = self.min_image(d, dr)
        if dr.dot(dr) > d.prm[ti.static(self.L.p_half_skin_sq)]:
            d.flags[F_REBUILD] = 1  # plain store, no contended atomic per particle

    @ti.func
    def skin_checks_due(self, d: ti.template()):
        """Whether this step must check every particle's move: the allowance left since the
        table build (fvals[V_SKIN_LEFT], m) is spent (or NaN: an unguarded blow-up)."""
        return not d.fvals[V_SKIN_LEFT] > 0.0

    @ti.func
    def spend_skin(self, d: ti.template(), check, v2):
        """After a step on one thread whose largest |v|^2 was v2: spend max |v| dt of the
        allowance, and when it runs out check every particle now (and every step until the
        next build). The allowance, a quarter of half the skin, covers the rounded move
        x + v dt, at most twice v dt: while it lasts no check could fire, and the tables are
        rebuilt at the same steps as with every particle checked."""
        if not check:
            left = d.fvals[V_SKIN_LEFT] - ti.sqrt(v2) * d.prm[ti.static(self.L.p_dt)]
            if not left > 0.0:
                for i in range(d.iprm[ti.static(self.L.i_n)]):
                    self.skin_check(d, i, self.pos(d, i))
            d.fvals[V_SKIN_LEFT] = left

    # ------------------------------------------------------------------ serial rebuild

    @ti.func
    def rebuild_serial(self, d: ti.template()):
        """The whole rebuild on one thread (fused layout); particles stay in index order."""
        n = d.iprm[ti.static(self.L.i_n)]
        for c in range(self.n_cells(d)):
            self.clear_cell(d, c)
        for i in range(n):
            self.bin_count(d, i)
        self.prefix_sum(d)
        for i in range(n):
            self.scatter(d, i)
        for i in range(n):
            self.build_lists(d, i)
        if ti.static(self.parallel):  # tiles are the parallel pair pass's work items
            self.list_tiles(d)
        self.finish(d)
        if d.flags[F_REBUILD] == 0:  # built: the skin allowance starts again
            d.fvals[V_SKIN_LEFT] = 0.125 * d.prm[ti.static(self.L.p_skin)]

    @ti.func
    def finish(self, d: ti.template()):
        if d.flags[F_OVERFLOW] == 0:
            d.flags[F_REBUILD] = 0
            d.flags[F_REBUILDS] = d.flags[F_REBUILDS] + 1
