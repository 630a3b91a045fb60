"""The ``@ti.func`` stages of the space-charge evaluator (method: :mod:`taichi_dem.space_charge`).

Each stage works on a bundle ``d`` of arrays and a static index namespace ``ix``
(:func:`taichi_dem.space_charge.SpaceChargeIndex`); the layout of the flat scratch arrays
``d.xr``, ``d.xi``, ``d.xv`` is in the docstring of :mod:`taichi_dem.space_charge`. Called at
the top level of a kernel, every loop of a stage is a task (parallel unless marked serial);
inside a serial loop (the engine's fused layout) they run in the same order, so the result is
the same to the bit.
"""

import taichi as ti

from taichi_dem.strip_field import EPS0

#: columns of the per-particle table, in bin order (``_XI``: x in its bin, ``_Y``: the clamped
#: y, ``_LAM``: the line charge; read by the rows' and the layer's terms)
_E, _IE, _S, _C, _K, _KS, _XI, _Y, _LAM = range(9)
_N_COLS = 9
#: aux entries per far mode of the layered strip: k_m, 1 / (2 eps0 N_m), r_m = exp(-k_m w_b),
#: r_m^s, 1 / (1 - r_m^n_b)
_MODE_COLS = 5

#: largest bins-per-cut-off ``n_sub`` (the near colours are unrolled at compile time)
MAX_SUB = 2

__all__ = [
    "MAX_SUB",
    "self_field",
    "sc_bin",
    "sc_far_sums",
    "sc_field",
    "sc_near_pairs",
    "sc_stages",
    "sc_tabulate",
]


# --------------------------------------------------------------------------------------------
# indices and offsets (read from d.iprm where they are used)
# --------------------------------------------------------------------------------------------
@ti.func
def _ip(d: ti.template(), ix: ti.template(), name: ti.template()):
    return d.iprm[ti.static(getattr(ix, "i_" + name))]


@ti.func
def _rp(d: ti.template(), ix: ti.template(), name: ti.template()):
    return d.prm[ti.static(getattr(ix, "p_" + name))]


@ti.func
def _modes_alloc(d: ti.template(), ix: ti.template()):
    """``max(M, 1)``: the row length of the left/right/aux blocks."""
    return ti.max(_ip(d, ix, "modes"), 1)


@ti.func
def _real_offsets(d: ti.template(), ix: ti.template()):
    """Offsets in xr of the table, left, right and aux blocks."""
    n, nb, m = _ip(d, ix, "n"), _ip(d, ix, "nb"), _modes_alloc(d, ix)
    ot = _ip(d, ix, "or")
    ol = ot + _N_COLS * n
    return ot, ol, ol + nb * m, ol + 2 * nb * m


@ti.func
def _int_offsets(d: ti.template(), ix: ti.template()):
    """Offsets in xi of bin_of, counts, starts and order."""
    n, nb = _ip(d, ix, "n"), _ip(d, ix, "nb")
    ob = _ip(d, ix, "oi")
    return ob, ob + n, ob + n + nb, ob + n + 2 * nb + 1


@ti.func
def _sorted_bins(d: ti.template(), ix: ti.template()):
    """Offset in xi of the bin of each slot of order (read in order: no gather)."""
    return _ip(d, ix, "oi") + 2 * _ip(d, ix, "n") + 2 * _ip(d, ix, "nb") + 1


@ti.func
def _go(d: ti.template(), ix: ti.template()):
    """1 when the field is evaluated this step, 0 when the cached one is kept (every loop
    bound of the stages is multiplied by it: a zero-trip loop keeps the tasks of the parallel
    layout, an ``if`` around them would serialise them): ``d.flags[ix.gate]`` in the engine
    (``forces.space_charge.refresh_every``), always 1 in the standalone kernel."""
    go = 1
    if ti.static(ix.gate >= 0):
        go = d.flags[ti.static(ix.gate)]
    return go


@ti.func
def _xy0(d: ti.template(), ix: ti.template(), i):
    """Position [m] of particle i relative to the box origin, ``(x - x0, y)``: from ``d.kin``
    itself, or, when the engine keeps float32 positions in local frames, as
    ``(lattice point - x0) + offset``, exact to the offset's rounding anywhere in the box."""
    k = d.kin[i]
    x0 = _rp(d, ix, "x0")
    p = ti.Vector([k[0] - x0, k[1]])
    if ti.static(ix.local):
        o = ix.part.origin(d, i)
        p = ti.Vector([(o[0] - x0) + k[0], o[1] + k[1]])
    return p


@ti.func
def _lam(d: ti.template(), ix: ti.template(), i):
    """Line charge ``lambda_i = q_i / D`` [C/m]."""
    lam = 0.0
    if ti.static(ix.lam_col < 0):
        lam = d.qmat[i]
    else:
        lam = d.qmat[i][ti.static(ix.lam_col)] * _rp(d, ix, "inv_depth")
    return lam


@ti.func
def _aux(d: ti.template(), ix: ti.template(), k):
    """``d.aux`` at ``k`` entries past this field's block (``i_aux``)."""
    return d.aux[d.iprm[ti.static(ix.i_aux)] + k]


@ti.func
def _lagrange4(f):
    """Weights of 4-point Lagrange interpolation at the fraction ``f`` between the second and
    third of four equally spaced nodes."""
    return ti.Vector(
        [
            -f * (f - 1.0) * (f - 2.0) / 6.0,
            (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
            -(f + 1.0) * f * (f - 2.0) / 2.0,
            (f + 1.0) * f * (f - 1.0) / 6.0,
        ]
    )


@ti.func
def _phi(d: ti.template(), ix: ti.template(), u):
    """The rows' screening function ``phi(u)`` (point_rows (R3)) from its cubic table."""
    x = u * _rp(d, ix, "phi_inv_du")
    i = ti.min(ti.cast(x, ti.i32), _ip(d, ix, "n_phi") - 1)
    t = x - i
    o = _ip(d, ix, "o_phi") + 4 * i
    return _aux(d, ix, o) + t * (
        _aux(d, ix, o + 1) + t * (_aux(d, ix, o + 2) + t * _aux(d, ix, o + 3))
    )


@ti.func
def _row_pull(d: ti.template(), ix: ti.template(), dx, dy):
    """``phi(rho / T) / (4 pi eps0 rho^3)`` [1/(F m^2)] for ``rho < reach``, else 0: times
    ``q_j (dx, dy)`` the screened term (R3) of a row (or image row) at ``(dx, dy)``."""
    r2 = dx * dx + dy * dy
    f = 0.0 * r2
    if r2 < _rp(d, ix, "reach2"):
        r = ti.sqrt(r2)
        f = _phi(d, ix, r * _rp(d, ix, "inv_row_t")) / (4.0 * ti.math.pi * EPS0 * r2 * r)
    return f


@ti.func
def _tab2(d: ti.template(), ix: ti.template(), o, ny, u, v):
    """Bicubic (4 x 4 Lagrange) value of a near table of the layer (layered_strip.NearTables)
    at ``(|dx|, |Y|) = (u, v)``: ``(E_x, E_y)`` per unit line charge; ``o`` the table's
    offset in aux (absolute)."""
    inv = _rp(d, ix, "tab_inv")
    gx = u * inv
    i0 = ti.min(ti.cast(gx, ti.i32), _ip(d, ix, "nxt") - 4)
    gy = v * inv
    j0 = ti.min(ti.cast(gy, ti.i32), ny - 4)
    wx = _lagrange4(gx - i0)
    wy = _lagrange4(gy - j0)
    acc = ti.Vector([0.0 * u, 0.0 * u])
    k0 = o + (i0 * ny + j0) * 2
    for p in range(4):  # runtime loop: one copy of the code in each inlined caller
        k = k0 + p * ny * 2
        ax = (wy[0] * d.aux[k] + wy[1] * d.aux[k + 2] + wy[2] * d.aux[k + 4]
              + wy[3] * d.aux[k + 6])  # fmt: skip
        ay = (wy[0] * d.aux[k + 1] + wy[1] * d.aux[k + 3] + wy[2] * d.aux[k + 5]
              + wy[3] * d.aux[k + 7])  # fmt: skip
        acc += wx[p] * ti.Vector([ax, ay])
    return acc


@ti.func
def _layer_pair(d: ti.template(), ix: ti.template(), dx, yi, yj):
    """The layer's correction of a near pair per unit line charge (layered_strip): the free
    OPC-side images ``w_m`` at ``-y_j - 2 m d`` plus the tables of the rest; returns the field
    at ``i`` from ``j`` and at ``j`` from ``i`` (x flips, the ``Y+`` part of y stays, the
    ``Y-`` part flips)."""
    yp = yi + yj
    ym = yi - yj
    fi = ti.Vector([0.0 * dx, 0.0 * dx])
    fj = ti.Vector([0.0 * dx, 0.0 * dx])
    for m in range(_ip(d, ix, "n_fimg")):
        yy = yp + 2.0 * m * _rp(d, ix, "layer_d")
        g = _aux(d, ix, _ip(d, ix, "o_fimg") + m) / (2.0 * ti.math.pi * EPS0 * (dx * dx + yy * yy))
        fi += g * ti.Vector([dx, yy])
        fj += g * ti.Vector([-dx, yy])
    ax = ti.abs(dx)
    sx = 1.0 if dx >= 0.0 else -1.0
    sy = 1.0 if ym >= 0.0 else -1.0
    base = d.iprm[ti.static(ix.i_aux)]
    ta = _tab2(d, ix, base + _ip(d, ix, "o_taba"), _ip(d, ix, "nya"), ax, yp)
    tb = _tab2(d, ix, base + _ip(d, ix, "o_tabb"), _ip(d, ix, "nyb"), ax, ti.abs(ym))
    fi += ti.Vector([sx * (ta[0] + tb[0]), ta[1] + sy * tb[1]])
    fj += ti.Vector([-sx * (ta[0] + tb[0]), ta[1] - sy * tb[1]])
    return fi, fj


@ti.func
def _ytab(d: ti.template(), ix: ti.template(), y):
    """Grid row and 4-point weights of the layered modes' y table at height ``y``."""
    g = y * _rp(d, ix, "ytab_inv")
    g0 = ti.min(ti.cast(g, ti.i32), _ip(d, ix, "nyt") - 4)
    return g0, _lagrange4(g - g0)


@ti.func
def _xtab(d: ti.template(), ix: ti.template(), x):
    """Grid row and 4-point weights of the layered modes' x table (exp(-k_m x), x in a bin)."""
    g = ti.max(x, 0.0) * _rp(d, ix, "xtab_inv")
    g0 = ti.min(ti.cast(g, ti.i32), _ip(d, ix, "nxtab") - 4)
    return g0, _lagrange4(g - g0)


# --------------------------------------------------------------------------------------------
# stages: @ti.func with top-level loops (inlined into the caller's kernel, where each loop is
# a parallel task unless marked serial)
# --------------------------------------------------------------------------------------------
@ti.func
def sc_bin(d: ti.template(), ix: ti.template()):
    """Bin ``floor(((x - x0) mod P) / w_b)`` of every particle, then a serial (deterministic)
    counting sort: slots ``starts[b] .. starts[b+1]`` of ``order`` are bin ``b``'s particles."""
    for b in range(_ip(d, ix, "nb") * _go(d, ix)):
        _ob, oc, _os, _oo = _int_offsets(d, ix)
        d.xi[oc + b] = 0
    for i in range(_ip(d, ix, "n") * _go(d, ix)):
        ob, oc, _os, _oo = _int_offsets(d, ix)
        period = _rp(d, ix, "period")
        xy = _xy0(d, ix, i)
        xi = xy[0]
        xi -= ti.floor(xi / period) * period
        b = ti.min(ti.max(ti.cast(xi / _rp(d, ix, "width"), ti.i32), 0), _ip(d, ix, "nb") - 1)
        d.xi[ob + i] = b
        ti.atomic_add(d.xi[oc + b], 1)
    ti.loop_config(serialize=True)
    for b in range(_ip(d, ix, "nb") * _go(d, ix)):
        _ob, oc, os, _oo = _int_offsets(d, ix)
        if b == 0:
            d.xi[os] = 0
        d.xi[os + b + 1] = d.xi[os + b] + d.xi[oc + b]
        d.xi[oc + b] = d.xi[os + b]
    ti.loop_config(serialize=True)
    for i in range(_ip(d, ix, "n") * _go(d, ix)):
        ob, oc, _os, oo = _int_offsets(d, ix)
        b = d.xi[ob + i]
        slot = d.xi[oc + b]
        d.xi[oo + slot] = i
        d.xi[_sorted_bins(d, ix) + slot] = b
        d.xi[oc + b] = slot + 1


@ti.func
def sc_tabulate(d: ti.template(), ix: ti.template()):
    """Per particle in bin order, the inputs of (N1) and (F1): ``exp(+-a xi)`` (``xi`` the
    position in its bin), ``sin/cos(a y)``, ``K = lambda / (4 eps0 h)``, ``K sin(2 a y)``,
    and ``xi``, ``y``, ``lambda`` themselves; zeroes the two near-field accumulators (the
    first for (N1), whose x part is multiplied by ``sin(2 a y)`` later, the second for the
    rows' and the layer's terms)."""
    for k in range(_ip(d, ix, "n") * _go(d, ix)):
        ot, _ol, _or, _oa = _real_offsets(d, ix)
        _ob, _oc, _os, oo = _int_offsets(d, ix)
        gap = _rp(d, ix, "gap")
        period = _rp(d, ix, "period")
        ymin = _rp(d, ix, "ymin")
        a = ti.math.pi / (2.0 * gap)
        i = d.xi[oo + k]
        xy = _xy0(d, ix, i)
        xi = xy[0]
        xi -= ti.floor(xi / period) * period
        xi -= d.xi[_sorted_bins(d, ix) + k] * _rp(d, ix, "width")
        y = ti.min(ti.max(xy[1], ymin), gap - ymin)
        e = ti.exp(a * xi)
        s = ti.sin(a * y)
        c = ti.cos(a * y)
        kk = _lam(d, ix, i) / (4.0 * EPS0 * gap)
        row = ot + _N_COLS * k
        d.xr[row + _E] = e
        d.xr[row + _IE] = 1.0 / e
        d.xr[row + _S] = s
        d.xr[row + _C] = c
        d.xr[row + _K] = kk
        d.xr[row + _KS] = 2.0 * kk * s * c
        d.xr[row + _XI] = xi
        d.xr[row + _Y] = y
        d.xr[row + _LAM] = _lam(d, ix, i)
        d.xv[_ip(d, ix, "ov") + k] = ti.Vector([0.0, 0.0])
        d.xv[_ip(d, ix, "ov") + _ip(d, ix, "n") + k] = ti.Vector([0.0, 0.0])


@ti.func
def sc_far_sums(d: ti.template(), ix: ti.template()):
    """The far sums per bin and mode, (F1) of the bare strip or (L4) of the dielectric OPC
    (``ix.layer``), then the ring scans (``_far_scans``)."""
    if ti.static(ix.layer):
        _far_sums_layered(d, ix)
    else:
        _far_sums_harmonic(d, ix)
    _far_scans(d, ix)


@ti.func
def _far_sums_layered(d: ti.template(), ix: ti.template()):
    """(L4) per bin and mode for the dielectric OPC: ``left[b, n] = sum_j lambda_j
    psi_n(y_j) exp(-k_n (w_b - xi_j))``, ``right[b, n]`` with ``exp(-k_n xi_j)``; ``psi_n``
    and the exponentials by 4-point interpolation in the modes' tables (one thread per bin;
    the tables' rows for a source are located once, outside the loop over modes)."""
    for b in range(_ip(d, ix, "nb") * ti.min(_ip(d, ix, "modes"), 1) * _go(d, ix)):
        ot, ol, orr, _oa = _real_offsets(d, ix)
        _ob, _oc, os, _oo = _int_offsets(d, ix)
        n_modes = _ip(d, ix, "modes")
        m = _modes_alloc(d, ix)
        base = d.iprm[ti.static(ix.i_aux)]
        oy = base + _ip(d, ix, "o_ytab")
        ox = base + _ip(d, ix, "o_xtab")
        width = _rp(d, ix, "width")
        lb = ol + b * m
        rb = orr + b * m
        for n in range(n_modes):
            d.xr[lb + n] = 0.0
            d.xr[rb + n] = 0.0
        for j in range(d.xi[os + b], d.xi[os + b + 1]):
            row = ot + _N_COLS * j
            xi, lam = d.xr[row + _XI], d.xr[row + _LAM]
            gy, wy = _ytab(d, ix, d.xr[row + _Y])
            gl, wl = _xtab(d, ix, width - xi)
            gr, wr = _xtab(d, ix, xi)
            y0 = oy + gy * 2 * n_modes
            l0 = ox + gl * n_modes
            r0 = ox + gr * n_modes
            s2 = 2 * n_modes
            for n in range(n_modes):
                psi = lam * (
                    wy[0] * d.aux[y0 + 2 * n] + wy[1] * d.aux[y0 + s2 + 2 * n]
                    + wy[2] * d.aux[y0 + 2 * s2 + 2 * n] + wy[3] * d.aux[y0 + 3 * s2 + 2 * n]
                )  # fmt: skip
                el = (
                    wl[0] * d.aux[l0 + n] + wl[1] * d.aux[l0 + n_modes + n]
                    + wl[2] * d.aux[l0 + 2 * n_modes + n] + wl[3] * d.aux[l0 + 3 * n_modes + n]
                )  # fmt: skip
                er = (
                    wr[0] * d.aux[r0 + n] + wr[1] * d.aux[r0 + n_modes + n]
                    + wr[2] * d.aux[r0 + 2 * n_modes + n] + wr[3] * d.aux[r0 + 3 * n_modes + n]
                )  # fmt: skip
                d.xr[lb + n] = d.xr[lb + n] + psi * el
                d.xr[rb + n] = d.xr[rb + n] + psi * er


@ti.func
def _far_sums_harmonic(d: ti.template(), ix: ti.template()):
    """(F1) per bin and mode for the bare conductor, ``left[b, n] = sum_j K_j sin(k_n y_j)
    exp(-k_n (w_b - xi_j))`` (to the bin's right edge), ``right[b, n]`` with
    ``exp(-k_n xi_j)`` (left edge); one thread per bin, no atomics; odd and even modes as two
    interleaved angle-addition recurrences."""
    for b in range(_ip(d, ix, "nb") * ti.min(_ip(d, ix, "modes"), 1) * _go(d, ix)):
        ot, ol, orr, _oa = _real_offsets(d, ix)
        _ob, _oc, os, _oo = _int_offsets(d, ix)
        n_modes = _ip(d, ix, "modes")
        m = _modes_alloc(d, ix)
        a = ti.math.pi / (2.0 * _rp(d, ix, "gap"))
        e2w = ti.exp(-2.0 * a * _rp(d, ix, "width"))
        lb = ol + b * m
        rb = orr + b * m
        for n in range(n_modes):
            d.xr[lb + n] = 0.0
            d.xr[rb + n] = 0.0
        for j in range(d.xi[os + b], d.xi[os + b + 1]):
            row = ot + _N_COLS * j
            s, c, kj = d.xr[row + _S], d.xr[row + _C], d.xr[row + _K]
            s1 = 2.0 * s * c  # sin(k_1 y), k_1 = 2 a
            c1 = c * c - s * s
            s2 = 2.0 * s1 * c1
            c2 = c1 * c1 - s1 * s1
            el1 = d.xr[row + _E] ** 2 * e2w  # exp(-k_1 (w_b - xi))
            er1 = d.xr[row + _IE] ** 2  # exp(-k_1 xi)
            el2 = el1 * el1
            er2 = er1 * er1
            sa, ca, ela, era = kj * s1, kj * c1, el1, er1
            sb, cb, elb, erb = kj * s2, kj * c2, el2, er2
            for h2 in range(n_modes // 2):
                n = 2 * h2
                d.xr[lb + n] = d.xr[lb + n] + sa * ela
                d.xr[rb + n] = d.xr[rb + n] + sa * era
                d.xr[lb + n + 1] = d.xr[lb + n + 1] + sb * elb
                d.xr[rb + n + 1] = d.xr[rb + n + 1] + sb * erb
                sa, ca = sa * c2 + ca * s2, ca * c2 - sa * s2
                sb, cb = sb * c2 + cb * s2, cb * c2 - sb * s2
                ela *= el2
                era *= er2
                elb *= el2
                erb *= er2
            if n_modes % 2 == 1:
                d.xr[lb + n_modes - 1] = d.xr[lb + n_modes - 1] + sa * ela
                d.xr[rb + n_modes - 1] = d.xr[rb + n_modes - 1] + sa * era


@ti.func
def _far_scans(d: ti.template(), ix: ti.template()):
    """The ring scans of the far sums, in place: ``left[b]`` becomes the sum over all sources
    and copies left of the right edge of bin ``b``, ``L_b = r_n L_{b-1} + B_b``,
    ``r_n = exp(-k_n w_b)``, closed over the period by ``1 / (1 - r_n^{n_b})``; ``right[b]``
    likewise to the right."""
    for n in range(_ip(d, ix, "modes") * _go(d, ix)):
        _ot, _ol, _or, oa = _real_offsets(d, ix)
        m = _modes_alloc(d, ix)
        r = ti.exp(-ti.math.pi * (n + 1) * _rp(d, ix, "width") / _rp(d, ix, "gap"))
        if ti.static(ix.layer):
            r = _aux(d, ix, _ip(d, ix, "o_modes") + _MODE_COLS * n + 2)
        d.xr[oa + n] = r
        d.xr[oa + m + n] = 1.0 / (1.0 - r ** _ip(d, ix, "nb"))
    ti.loop_config(serialize=True)
    for b in range(1, _ip(d, ix, "nb") * ti.min(_ip(d, ix, "modes"), 1) * _go(d, ix)):
        _ot, ol, orr, oa = _real_offsets(d, ix)
        m = _modes_alloc(d, ix)
        nb = _ip(d, ix, "nb")
        for n in range(_ip(d, ix, "modes")):
            d.xr[ol + b * m + n] = d.xr[ol + b * m + n] + d.xr[oa + n] * d.xr[ol + (b - 1) * m + n]
            rt = orr + (nb - 1 - b) * m + n
            d.xr[rt] = d.xr[rt] + d.xr[oa + n] * d.xr[orr + (nb - b) * m + n]
    for n in range(_ip(d, ix, "modes") * _go(d, ix)):
        _ot, ol, orr, oa = _real_offsets(d, ix)
        m = _modes_alloc(d, ix)
        last = ol + (_ip(d, ix, "nb") - 1) * m + n
        d.xr[last] = d.xr[last] * d.xr[oa + m + n]
        d.xr[orr + n] = d.xr[orr + n] * d.xr[oa + m + n]
        d.xr[oa + 2 * m + n] = d.xr[oa + n]
    ti.loop_config(serialize=True)
    for b in range((_ip(d, ix, "nb") - 1) * ti.min(_ip(d, ix, "modes"), 1) * _go(d, ix)):
        _ot, ol, orr, oa = _real_offsets(d, ix)
        m = _modes_alloc(d, ix)
        nb = _ip(d, ix, "nb")
        for n in range(_ip(d, ix, "modes")):
            f = d.xr[oa + 2 * m + n]
            d.xr[ol + b * m + n] = d.xr[ol + b * m + n] + f * d.xr[ol + (nb - 1) * m + n]
            rt = orr + (nb - 1 - b) * m + n
            d.xr[rt] = d.xr[rt] + f * d.xr[orr + n]
            d.xr[oa + 2 * m + n] = f * d.xr[oa + n]


@ti.func
def _near_half_shell(d: ti.template(), ix: ti.template(), b):
    """(N1) for every pair of bin ``b`` with itself (``j > i``) and bins ``b+1 .. b+s``,
    added to both particles (``D_d D_m`` is symmetric; ``sh`` and ``sin v_d`` change sign):
    ``acc[k] += (sum_j KS_j sh ch / D, sum_j KS_j (sin v_d sin v_m - sh^2 cos 2ay_k) / D)``
    (the x part is multiplied by ``sin(2 a y_k)`` later).  Writes bins ``b .. b + s`` only,
    by plain read-modify-writes."""
    ot, _ol, _or, _oa = _real_offsets(d, ix)
    _ob, _oc, os, _oo = _int_offsets(d, ix)
    oacc = _ip(d, ix, "ov")
    oacc2 = oacc + _ip(d, ix, "n")
    n_sub = _ip(d, ix, "sub")
    n_bins = _ip(d, ix, "nb")
    width = _rp(d, ix, "width")
    a = ti.math.pi / (2.0 * _rp(d, ix, "gap"))
    e_step = ti.exp(-a * width)
    for i in range(d.xi[os + b], d.xi[os + b + 1]):
        ri = ot + _N_COLS * i
        ei, iei = d.xr[ri + _E], d.xr[ri + _IE]
        si, ci = d.xr[ri + _S], d.xr[ri + _C]
        ksi = d.xr[ri + _KS]
        xi_i, yi, lam_i = d.xr[ri + _XI], d.xr[ri + _Y], d.xr[ri + _LAM]
        cti = ci * ci - si * si
        ax = 0.0
        ay = 0.0
        acc2 = ti.Vector([0.0 * ax, 0.0 * ax])
        t = 1.0  # exp(-a d w_b): source bin b + d lies d bins to the right
        for dd in range(n_sub + 1):
            bb = (b + dd) % n_bins
            pi_ = ei * t
            ipi = iei / t
            j0 = d.xi[os + bb]
            if dd == 0:
                j0 = i + 1
            for j in range(j0, d.xi[os + bb + 1]):
                rj = ot + _N_COLS * j
                p = pi_ * d.xr[rj + _IE]  # exp(a (x_i - x_j))
                ip = ipi * d.xr[rj + _E]
                sh = 0.5 * (p - ip)
                ch = 0.5 * (p + ip)
                sj, cj = d.xr[rj + _S], d.xr[rj + _C]
                sd = si * cj - ci * sj
                sm = si * cj + ci * sj
                sh2 = sh * sh
                inv = 1.0 / ((sh2 + sd * sd) * (sh2 + sm * sm))
                ksj = d.xr[rj + _KS] * inv
                ax += sh * ch * ksj
                ay += (sd * sm - sh2 * cti) * ksj
                ksi_inv = ksi * inv
                d.xv[oacc + j] = d.xv[oacc + j] - ti.Vector(
                    [sh * ch * ksi_inv, (sd * sm + sh2 * (cj * cj - sj * sj)) * ksi_inv]
                )
                if ti.static(ix.rows or ix.layer):
                    dx = xi_i - d.xr[rj + _XI] - dd * width
                    yj, lam_j = d.xr[rj + _Y], d.xr[rj + _LAM]
                    fi = ti.Vector([0.0 * dx, 0.0 * dx])
                    fj = ti.Vector([0.0 * dx, 0.0 * dx])
                    if ti.static(ix.layer):
                        li, lj = _layer_pair(d, ix, dx, yi, yj)
                        fi += lam_j * li
                        fj += lam_i * lj
                    if ti.static(ix.rows):
                        fi += _row_pair(d, ix, dx, yi, yj) * lam_j * _rp(d, ix, "row_t")
                        fj += _row_pair(d, ix, -dx, yj, yi) * lam_i * _rp(d, ix, "row_t")
                    acc2 += fi
                    d.xv[oacc2 + j] = d.xv[oacc2 + j] + fj
            t *= e_step
        d.xv[oacc + i] = d.xv[oacc + i] + ti.Vector([ax, ay])
        if ti.static(ix.rows or ix.layer):
            d.xv[oacc2 + i] = d.xv[oacc2 + i] + acc2


@ti.func
def _row_pair(d: ti.template(), ix: ti.template(), dx, yi, yj):
    """The screened term (R3) at ``i`` of the row ``j`` and of its image rows (the images
    ``sigma y_j + offset`` with their weights, from aux), per unit charge ``q_j`` [V/m per
    C]."""
    f = ti.Vector([0.0 * dx, 0.0 * dx])
    if dx * dx < _rp(d, ix, "reach2"):  # most near pairs are farther apart than the reach
        o = _ip(d, ix, "o_rimg")
        for m in range(_ip(d, ix, "n_rimg")):
            dy = yi - (_aux(d, ix, o + 3 * m) * yj + _aux(d, ix, o + 3 * m + 1))
            f += _aux(d, ix, o + 3 * m + 2) * _row_pull(d, ix, dx, dy) * ti.Vector([dx, dy])
    return f


@ti.func
def _colour_count(d: ti.template(), ix: ti.template(), c: ti.template()):
    """Bins of colour ``c`` (``b = c + m (s + 1)``) among the first ``n_b - s`` (0 when the
    near pairs are summed per target instead)."""
    n_sub = _ip(d, ix, "sub")
    n_par = _ip(d, ix, "nb") - n_sub
    count = ti.max(0, (n_par - c + n_sub) // (n_sub + 1)) * ti.cast(c <= n_sub, ti.i32)
    return count * _ip(d, ix, "sym") * _go(d, ix)


@ti.func
def sc_near_pairs(d: ti.template(), ix: ti.template()):
    """Near pairs once per pair into the accumulator (``_near_half_shell``): the bins whose
    half shell does not wrap, coloured by ``b mod (s + 1)`` (disjoint writes within a colour,
    one parallel task per colour), then the last ``s`` bins serially.  Nothing unless the
    symmetric evaluation is selected (``i_sym``)."""
    for c in ti.static(range(MAX_SUB + 1)):
        for m in range(_colour_count(d, ix, c)):
            _near_half_shell(d, ix, c + m * (_ip(d, ix, "sub") + 1))
    ti.loop_config(serialize=True)
    for m in range(_ip(d, ix, "sub") * _ip(d, ix, "sym") * _go(d, ix)):
        _near_half_shell(d, ix, _ip(d, ix, "nb") - _ip(d, ix, "sub") + m)


@ti.func
def sc_field(d: ti.template(), ix: ti.template()):
    """Field at every particle [V/m] into ``d.fcache`` (by particle index): the
    ``2 s + 1`` near bins by (N1) (from the accumulator if the near pairs were summed
    symmetrically, else summed here per target), the own image ``-K cot(2 a y)``
    (``self_image_field_y``, times the ``self`` factor) and all bins ``s + 1`` or more away
    by the modal sums (F1) of ``sc_far_sums``."""
    for k in range(_ip(d, ix, "n") * _go(d, ix)):
        ot, ol, orr, _oa = _real_offsets(d, ix)
        ob, _oc, os, oo = _int_offsets(d, ix)
        oacc = _ip(d, ix, "ov")
        n_bins = _ip(d, ix, "nb")
        n_sub = _ip(d, ix, "sub")
        n_modes = _ip(d, ix, "modes")
        m = _modes_alloc(d, ix)
        near_done = _ip(d, ix, "sym")
        width = _rp(d, ix, "width")
        a = ti.math.pi / (2.0 * _rp(d, ix, "gap"))
        e_step = ti.exp(-a * width)
        e_first = ti.exp(a * width * n_sub)
        e2w = ti.exp(-2.0 * a * width)
        e2s = ti.exp(-2.0 * a * width * n_sub)
        rk = ot + _N_COLS * k
        ei, iei = d.xr[rk + _E], d.xr[rk + _IE]
        si, ci = d.xr[rk + _S], d.xr[rk + _C]
        st = 2.0 * si * ci  # sin(2 a y_i)
        ct = ci * ci - si * si  # cos(2 a y_i)
        b = d.xi[_sorted_bins(d, ix) + k]
        ax = 0.0
        ay = 0.0
        if near_done:
            acc = d.xv[oacc + k]
            ax = acc[0]
            ay = acc[1]
        t = e_first  # exp(-a delta w_b) for the source bin b + delta, delta = -s .. s
        for dd in range((1 - near_done) * (2 * n_sub + 1)):
            bb = (b + dd - n_sub + n_bins) % n_bins
            pi_ = ei * t
            ipi = iei / t
            for j in range(d.xi[os + bb], d.xi[os + bb + 1]):
                if j != k:
                    rj = ot + _N_COLS * j
                    p = pi_ * d.xr[rj + _IE]  # exp(a dx)
                    ip = ipi * d.xr[rj + _E]
                    sh = 0.5 * (p - ip)
                    ch = 0.5 * (p + ip)
                    sj, cj = d.xr[rj + _S], d.xr[rj + _C]
                    sd = si * cj - ci * sj
                    sm = si * cj + ci * sj
                    sh2 = sh * sh
                    inv = d.xr[rj + _KS] / ((sh2 + sd * sd) * (sh2 + sm * sm))
                    ax += sh * ch * inv
                    ay += (sd * sm - sh2 * ct) * inv
            t *= e_step
        ex = st * ax
        ey = ay
        if ti.static(not ix.self_in_force):
            ey -= _rp(d, ix, "self") * d.xr[rk + _K] * ct / st
        if ti.static(ix.rows or ix.layer):
            acc2 = d.xv[oacc + _ip(d, ix, "n") + k]
            ex += acc2[0]
            ey += acc2[1]
            if ti.static(not ix.self_in_force):
                ey += _rp(d, ix, "self") * _self_extra(d, ix, rk)
        if ti.static(ix.layer):
            if n_modes > 0:
                fl = _far_layered(d, ix, rk, b)
                ex += fl[0]
                ey += fl[1]
        else:
            if n_modes > 0:
                el1 = iei * iei * e2s  # exp(-k_1 (xi + s w_b)): right edge of bin b - s - 1
                er1 = ei * ei * e2s * e2w  # exp(-k_1 ((s + 1) w_b - xi)): left edge of b + s + 1
                bl = ol + ((b - n_sub - 1 + 2 * n_bins) % n_bins) * m
                br = orr + ((b + n_sub + 1) % n_bins) * m
                s2 = 2.0 * st * ct  # sin(2 k_1 y): odd and even modes as two recurrences
                c2 = ct * ct - st * st
                el2 = el1 * el1
                er2 = er1 * er1
                sa, ca, ela, era = st, ct, el1, er1
                sb, cb, elb, erb = s2, c2, el2, er2
                fxa = 0.0
                fya = 0.0
                fxb = 0.0
                fyb = 0.0
                for h2 in range(n_modes // 2):
                    n = 2 * h2
                    sla = d.xr[bl + n] * ela
                    sra = d.xr[br + n] * era
                    slb = d.xr[bl + n + 1] * elb
                    srb = d.xr[br + n + 1] * erb
                    fxa += sa * (sla - sra)
                    fya += ca * (sla + sra)
                    fxb += sb * (slb - srb)
                    fyb += cb * (slb + srb)
                    sa, ca = sa * c2 + ca * s2, ca * c2 - sa * s2
                    sb, cb = sb * c2 + cb * s2, cb * c2 - sb * s2
                    ela *= el2
                    era *= er2
                    elb *= el2
                    erb *= er2
                if n_modes % 2 == 1:
                    sla = d.xr[bl + n_modes - 1] * ela
                    sra = d.xr[br + n_modes - 1] * era
                    fxa += sa * (sla - sra)
                    fya += ca * (sla + sra)
                ex += 4.0 * (fxa + fxb)
                ey -= 4.0 * (fya + fyb)
        d.fcache[d.xi[oo + k]] = ti.Vector([ex, ey])


@ti.func
def _self_extra(d: ti.template(), ix: ti.template(), rk):
    """``E_y`` of a particle's own images beyond the line's cot term (``self_field``) for
    the particle in table row ``rk``."""
    y, lam = d.xr[rk + _Y], d.xr[rk + _LAM]
    return self_field(d, ix, y, lam) - _cot_term(d, ix, y, lam)


@ti.func
def _cot_term(d: ti.template(), ix: ti.template(), y, lam):
    """The line's own image field ``-lambda / (4 eps0 h) cot(pi y / h)`` [V/m]."""
    gap = _rp(d, ix, "gap")
    return -lam / (4.0 * EPS0 * gap) / ti.tan(ti.math.pi * y / gap)


@ti.func
def self_field(d: ti.template(), ix: ti.template(), y, lam):
    """``E_y`` [V/m] of a particle's own images at height ``y`` (clamped like the stages')
    with line charge ``lam``: the line's cot term, the layer's (free images at ``2 y + 2 m d``
    and the table of the rest at ``dx = 0``, ``Y+ = 2 y``) and the rows' screened term of its
    image rows. A function of the particle alone, so the engine adds it every step in the
    force (``ix.self_in_force``) while the pair field may be kept between refreshes."""
    gap = _rp(d, ix, "gap")
    ymin = _rp(d, ix, "ymin")
    yc = ti.min(ti.max(y, ymin), gap - ymin)
    ey = _cot_term(d, ix, yc, lam)
    if ti.static(ix.layer):
        for m in range(_ip(d, ix, "n_fimg")):
            yy = 2.0 * yc + 2.0 * m * _rp(d, ix, "layer_d")
            ey += lam * _aux(d, ix, _ip(d, ix, "o_fimg") + m) / (2.0 * ti.math.pi * EPS0 * yy)
        ta = _tab2(
            d, ix, d.iprm[ti.static(ix.i_aux)] + _ip(d, ix, "o_taba"), _ip(d, ix, "nya"),
            0.0 * yc, 2.0 * yc,
        )  # fmt: skip
        ey += lam * ta[1]
    if ti.static(ix.rows):
        o = _ip(d, ix, "o_rimg")
        q = lam * _rp(d, ix, "row_t")
        for m in range(1, _ip(d, ix, "n_rimg")):
            dy = yc - (_aux(d, ix, o + 3 * m) * yc + _aux(d, ix, o + 3 * m + 1))
            ey += _aux(d, ix, o + 3 * m + 2) * q * _row_pull(d, ix, 0.0 * yc, dy) * dy
    return ey


@ti.func
def _far_layered(d: ti.template(), ix: ti.template(), rk, b):
    """(L4) at a target from the far sums: ``E_x = sum_n w_n psi_n(y) (L_n e^{-k_n (xi + s
    w_b)} - R_n e^{-k_n ((s + 1) w_b - xi)})``, ``E_y`` likewise with ``chi_n(y)`` and a plus
    sign, ``w_n = 1 / (2 eps0 N_n)``; ``L`` of bin ``b - s - 1``, ``R`` of bin ``b + s + 1``."""
    _ot, ol, orr, _oa = _real_offsets(d, ix)
    m = _modes_alloc(d, ix)
    n_bins = _ip(d, ix, "nb")
    n_sub = _ip(d, ix, "sub")
    n_modes = _ip(d, ix, "modes")
    base = d.iprm[ti.static(ix.i_aux)]
    om = base + _ip(d, ix, "o_modes")
    oy = base + _ip(d, ix, "o_ytab")
    ox = base + _ip(d, ix, "o_xtab")
    xi = d.xr[rk + _XI]
    bl = ol + ((b - n_sub - 1 + 2 * n_bins) % n_bins) * m
    br = orr + ((b + n_sub + 1) % n_bins) * m
    gy, wy = _ytab(d, ix, d.xr[rk + _Y])
    gl, wl = _xtab(d, ix, xi)
    gr, wr = _xtab(d, ix, _rp(d, ix, "width") - xi)
    y0 = oy + gy * 2 * n_modes
    l0 = ox + gl * n_modes
    r0 = ox + gr * n_modes
    s2 = 2 * n_modes
    fx = 0.0 * xi
    fy = 0.0 * xi
    for n in range(n_modes):
        k2 = y0 + 2 * n
        psi = (wy[0] * d.aux[k2] + wy[1] * d.aux[k2 + s2] + wy[2] * d.aux[k2 + 2 * s2]
               + wy[3] * d.aux[k2 + 3 * s2])  # fmt: skip
        chi = (wy[0] * d.aux[k2 + 1] + wy[1] * d.aux[k2 + s2 + 1] + wy[2] * d.aux[k2 + 2 * s2 + 1]
               + wy[3] * d.aux[k2 + 3 * s2 + 1])  # fmt: skip
        nm = n_modes
        el = (wl[0] * d.aux[l0 + n] + wl[1] * d.aux[l0 + nm + n]
              + wl[2] * d.aux[l0 + 2 * nm + n] + wl[3] * d.aux[l0 + 3 * nm + n])  # fmt: skip
        er = (wr[0] * d.aux[r0 + n] + wr[1] * d.aux[r0 + nm + n]
              + wr[2] * d.aux[r0 + 2 * nm + n] + wr[3] * d.aux[r0 + 3 * nm + n])  # fmt: skip
        w = d.aux[om + _MODE_COLS * n + 1]
        rs = d.aux[om + _MODE_COLS * n + 3]
        sl = d.xr[bl + n] * el * rs
        sr = d.xr[br + n] * er * rs
        fx += w * psi * (sl - sr)
        fy += w * chi * (sl + sr)
    return ti.Vector([fx, fy])


@ti.func
def sc_stages(d: ti.template(), ix: ti.template()):
    """The whole evaluation, stage by stage (each loop a task): bin, tabulate, far sums,
    near pairs, field."""
    sc_bin(d, ix)
    sc_tabulate(d, ix)
    sc_far_sums(d, ix)
    sc_near_pairs(d, ix)
    sc_field(d, ix)
