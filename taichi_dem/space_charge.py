"""Fast Taichi evaluator of the toner's space-charge field between grounded plates (2D).

Physics and notation as in ``taichi_dem.strip_field`` (docs/physics/space_charge.md): line charges
``lambda_j = q_j / D`` [C/m] in the strip ``0 < y < h`` between grounded plates, periodic in
``x`` with period ``P``; ``a = pi / (2 h)``, ``K_j = lambda_j / (4 eps0 h)`` [V/m].  The field
at every particle is the sum over all other particles, all periodic copies and all plate
images, plus the particle's own image field ``-K_i cot(pi y_i / h)``.

Method: near/far split on ``n_b`` x-bins of width ``w_b = P / n_b``, ``s`` bins per cut-off
``w <= s w_b`` (``n_sub``):

* near, exact: sources in the ``2 s + 1`` bins around the target's with the closed form (G2)
  of strip_field, rewritten so that a pair needs no transcendental function.  With
  per-particle ``e = exp(a xi)`` (``xi`` the position inside its bin), ``s = sin(a y)``,
  ``c = cos(a y)``: ``p = exp(a dx) = e_i / e_j exp(-a delta w_b)``, ``sh, ch = (p -+ 1/p)/2``,
  ``sin v_d = s_i c_j - c_i s_j``, ``sin v_m = s_i c_j + c_i s_j``,
  ``D_d = sh^2 + sin^2 v_d``, ``D_m = sh^2 + sin^2 v_m`` and::

      E_x = sin(2 a y_i) sum_j K_j sin(2 a y_j) sh ch / (D_d D_m)                      (N1)
      E_y = sum_j K_j sin(2 a y_j) (sin v_d sin v_m - sh^2 cos(2 a y_i)) / (D_d D_m)

  One division per pair; ``D_d`` is a sum of squares, accurate for touching pairs.  By
  default each pair is evaluated once for both particles (``D_d D_m`` is symmetric).

* far, modal: the strip Green's function as a sine series in ``y``::

      lambda G = sum_{n>=1} lambda / (eps0 n pi) sin(k_n y) sin(k_n y0) exp(-k_n |dx|),
      k_n = n pi / h = 2 a n,                                                           (F1)
      E_x = 4 sum_n sin(k_n y) (S^L_n - S^R_n),   E_y = -4 sum_n cos(k_n y) (S^L_n + S^R_n),
      S^L_n = sum_{j left}  K_j sin(k_n y_j) exp(-k_n (x - x_j)),   S^R_n likewise to the right.

  Per bin and mode the sources are summed once (referred to the bin edges); a recursive
  ring scan over the bins (``L_b = exp(-k_n w_b) L_{b-1} + B_b``, closed over the period by
  ``1 / (1 - exp(-k_n P))``) gives every target the sum over all sources ``s + 1`` or more
  bins away, every periodic copy included.  ``sin/cos(k_n y)`` come from angle-addition
  recurrences and ``exp(-k_n d)`` from running products: no transcendental per mode.
  Truncation after ``M`` modes: a source at distance ``d >= s w_b`` is in error by at most
  ``4 K r^(M+1) / (1 - r)``, ``r = exp(-pi d / h)`` (``far_truncation_bound``).

Cost per evaluation ~ ``N ((2 + 1/s) w n_x c_pair / 2 + M c_mode) + n_b M``, ``n_x`` particles
per metre of x; ``M = 0`` is a plain cut-off pair sum (error bound with ``M = 0``).

The stages are ``@ti.func`` (``sc_bin``, ``sc_tabulate``, ``sc_far_sums``, ``sc_near_pairs``,
``sc_field``; ``sc_stages`` calls them in order) whose loops are parallel tasks when called at
the top level of a kernel.  They work on a bundle ``d`` of arrays (the engine's, see
``taichi_dem.forces.space_charge``): positions ``d.kin[i][0:2]`` [m], charges ``d.qmat``,
runtime scalars ``d.prm`` / ``d.iprm`` and three flat scratch arrays ``d.xr`` (real),
``d.xi`` (i32), ``d.xv`` (vec2), read at the indices of a static namespace ``ix``
(``SpaceChargeIndex``): every loop bound and offset is read from ``d.iprm`` inside its own
loop statement, so nothing is carried between offloaded tasks in a local.  Scratch layout
(``scratch_sizes``), with ``m = max(M, 1)``: ``xr`` = table ``(n, 6)`` | left ``(n_b, m)`` |
right ``(n_b, m)`` | aux ``(3, m)``; ``xi`` = bin of each particle ``(n)`` | counts ``(n_b)``
| starts ``(n_b + 1)`` | order ``(n)`` | bin of each slot of order ``(n)``; ``xv`` = near
accumulator ``(n)``. The field is written to ``d.fcache`` (vec2 per particle: the engine's
State array, so that a field kept between refreshes survives restart and blow-up restores; the
output array in the standalone kernel).
``space_charge_kernel`` runs them in one launch for the standalone ``SpaceChargeField``
(which owns its scratch arrays); the engine runs them in the prepare stage of a step.
Everything is an ndarray or a runtime scalar (compiled once per dtype); the stages are in
:mod:`taichi_dem.space_charge_stages`.  Positions outside ``[x0, x0 + P)`` are wrapped;
``y`` is clamped to ``[y_min, h - y_min]`` (a centre on a plate would have an infinite image
force).  The bin sort is serial and every sum runs in a fixed order (one thread per particle,
per bin, per mode or per colour), so the result is bitwise the same for any thread count
(checked for 1 and 2 threads) and for the engine's fused and parallel layouts.
"""

import math
import warnings
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import taichi as ti

from taichi_dem import layered_strip as ls
from taichi_dem import point_rows as pr
from taichi_dem.arrays import Bundle
from taichi_dem.space_charge_stages import (
    _N_COLS,
    MAX_SUB,
    sc_bin,
    sc_far_sums,
    sc_field,
    sc_near_pairs,
    sc_stages,
    sc_tabulate,
)
from taichi_dem.strip_field import EPS0

# the standalone kernel passes its arrays to the stages as one bundle object, built by a plain
# Python call at compile time (as the engine does); Taichi warns about such calls
warnings.filterwarnings(
    "ignore", message=r".*Calling non-taichi function.*", category=SyntaxWarning
)

__all__ = [
    "MAX_SUB",
    "SpaceChargeField",
    "SpaceChargeIndex",
    "bins_for",
    "far_truncation_bound",
    "modes_for_tolerance",
    "sc_bin",
    "sc_far_sums",
    "sc_field",
    "sc_near_pairs",
    "sc_stages",
    "sc_tabulate",
    "scratch_sizes",
    "space_charge_kernel",
]

ND1 = ti.types.ndarray(ndim=1)


#: names of the runtime scalars the stages read (``p_``: d.prm, ``i_``: d.iprm); the second
#: lines are those of the rows (point_rows) and of the dielectric OPC (layered_strip), whose
#: tables lie in this field's block of d.aux (offsets ``o_*`` relative to it, ``i_aux``)
REAL_PARAMS = (
    "x0", "period", "width", "gap", "ymin", "self", "inv_depth",
    "row_t", "inv_row_t", "reach2", "phi_inv_du", "layer_d", "tab_inv", "ytab_inv", "xtab_inv",
)  # fmt: skip
INT_PARAMS = (
    "n", "nb", "sub", "modes", "sym", "or", "oi", "ov",
    "aux", "n_phi", "o_phi", "n_rimg", "o_rimg", "n_fimg", "o_fimg", "o_taba", "nya", "o_tabb",
    "nyb", "nxt", "o_modes", "o_ytab", "nyt", "o_xtab", "nxtab",
)  # fmt: skip
#: the parameters of REAL_PARAMS and INT_PARAMS that aux_block sets (the rest: geometry)
AUX_REALS = REAL_PARAMS[7:]
AUX_INTS = INT_PARAMS[9:]


class _Index(SimpleNamespace):
    """A namespace compared by identity (hashable: a kernel's template argument)."""

    __hash__ = object.__hash__  # type: ignore[assignment]

    def __eq__(self, other: object) -> bool:
        return self is other


def SpaceChargeIndex(  # noqa: N802
    lam_col: int,
    part: Any = None,
    gate: int = -1,
    rows: bool = False,
    layer: bool = False,
    self_in_force: bool = False,
    **indices: Any,
) -> SimpleNamespace:
    """Static indices of the stages' runtime scalars: ``p_<name>`` in ``d.prm`` for
    REAL_PARAMS (``x0``, ``period``, ``width`` [m]: box origin, period, bin width; ``gap``
    [m]; ``ymin`` [m]: clamp; ``self``: factor of the own image field, 1 or 0;
    ``inv_depth`` [1/m]), ``i_<name>`` in ``d.iprm`` for INT_PARAMS (particles, bins, bins per
    cut-off, modes, symmetric near pairs, offsets of this field's blocks in xr, xi, xv).
    ``lam_col``: the line charge is ``d.qmat[i][lam_col] * inv_depth`` (``lam = q / D``), or
    ``d.qmat[i]`` itself for ``lam_col = -1``. ``part``: the engine's Partition when positions
    are in local frames (``d.kin`` relative to ``d.org``; its ``absolute`` gives metres), None
    when ``d.kin`` holds absolute positions (standalone, float64 engine). ``gate``: index in
    ``d.flags`` of the engine's evaluate-this-step flag (``refresh_every``), -1: always.
    ``rows``, ``layer`` (compile time): add the rows' screened term (each disc a row of point
    charges along z) and the dielectric OPC's correction (near tables, free images and the
    layered eigenmodes far away). ``self_in_force``: leave each particle's own image field out
    of the stages (the engine's force adds it every step, ``space_charge_stages.self_field``)."""
    want = {f"p_{k}" for k in REAL_PARAMS} | {f"i_{k}" for k in INT_PARAMS}
    if set(indices) != want:
        raise ValueError(f"SpaceChargeIndex needs exactly {sorted(want)}, got {sorted(indices)}")
    local = part is not None and bool(getattr(part, "local", False))
    return _Index(
        lam_col=int(lam_col),
        part=part if local else None,
        local=local,
        gate=int(gate),
        rows=bool(rows),
        layer=bool(layer),
        self_in_force=bool(self_in_force),
        **{k: int(v) for k, v in indices.items()},
    )


def scratch_sizes(n: int, n_bins: int, n_modes: int) -> tuple[int, int, int]:
    """Elements of xr, xi, xv the stages use for ``n`` particles, ``n_bins`` bins, ``M``
    modes (layout in the module docstring)."""
    m = max(int(n_modes), 1)
    return _N_COLS * n + (2 * n_bins + 3) * m, 3 * n + 2 * n_bins + 1, 2 * n


@dataclass(frozen=True)
class AuxBlock:
    """The tables of the rows and of the dielectric OPC for the stages: ``values`` (float64,
    this field's block of aux), ``reals`` and ``ints`` (the AUX_REALS and AUX_INTS)."""

    values: np.ndarray
    reals: dict[str, float]
    ints: dict[str, int]


def row_reach_m(row_spacing_m: float, tol: float) -> float:
    """Distance beyond which the rows' screened term is left out: ``reach_u(tol) T``."""
    return pr.reach_u(tol) * row_spacing_m


def layer_modes(gap_m: float, layer: ls.Layer, far_m: float, tol: float) -> int:
    """Far modes of the layered strip for a truncation ``tol`` per far source (units of K)."""
    return ls.modes_for_tolerance(gap_m, layer, far_m, tol)


def aux_block(
    gap_m: float,
    width_m: float,
    n_bins: int,
    n_sub: int,
    n_modes: int,
    row_spacing_m: float | None,
    reach_m: float,
    layer: ls.Layer | None,
) -> AuxBlock:
    """Build the tables (SI units): the cubic pieces of phi and the image rows within
    ``reach_m`` (rows); the free-image weights, the near tables for ``|dx| <= (s + 1) w_b``,
    per far mode ``(k_m, 1 / (2 eps0 N_m), r_m, r_m^s, 1 / (1 - r_m^n_b))`` and the modes'
    tables of ``psi_m, chi_m`` in y and ``exp(-k_m x)`` across a bin (4-point interpolation,
    grid steps ``0.25 / k_M``: within 1e-4 of the last mode, itself below the tolerance)."""
    reals = dict.fromkeys(AUX_REALS, 0.0)
    ints = dict.fromkeys(AUX_INTS, 0)
    parts: list[np.ndarray] = []
    size = 0

    def put(a: np.ndarray) -> int:
        nonlocal size
        off = size
        parts.append(np.asarray(a, np.float64).ravel())
        size += parts[-1].size
        return off

    lay = layer if layer is not None else ls.BARE
    if row_spacing_m is not None:
        table = pr.phi_table()
        ints["n_phi"] = table.shape[0]
        ints["o_phi"] = put(table)
        reals["phi_inv_du"] = table.shape[0] / pr.PHI_TABLE_U_MAX
        sig, off, wgt = ls.image_system(gap_m, lay, reach_m)
        ints["n_rimg"] = sig.size
        ints["o_rimg"] = put(np.stack([sig, off, wgt], axis=1))
        reals["row_t"] = row_spacing_m
        reals["inv_row_t"] = 1.0 / row_spacing_m
        reals["reach2"] = reach_m * reach_m
    if not lay.conductor:
        x_max = (n_sub + 1) * width_m * (1.0 + 1e-9)
        t = ls.near_tables(gap_m, lay, x_max)
        ints["n_fimg"] = t.n_images
        ints["o_fimg"] = put(ls.free_image_weights(lay, t.n_images))
        ints["o_taba"], ints["nya"] = put(t.a), t.a.shape[1]
        ints["o_tabb"], ints["nyb"] = put(t.b), t.b.shape[1]
        ints["nxt"] = t.a.shape[0]
        reals["tab_inv"] = 1.0 / t.step_m
        reals["layer_d"] = lay.thickness_m
        m = max(n_modes, 1)
        k, norm = ls.eigenmodes(gap_m, lay, m)
        r = np.exp(-k * width_m)
        modes = np.stack(
            [k, 1.0 / (2.0 * EPS0 * norm), r, r**n_sub, 1.0 / (-np.expm1(-k * width_m * n_bins))],
            axis=1,
        )
        ints["o_modes"] = put(modes)
        step_y = min(0.25 / k[-1], gap_m / 64.0)
        ny = math.ceil(gap_m / step_y) + 4
        yg = (np.arange(ny) - 1.0) * step_y
        ytab = np.stack([np.sin(np.outer(gap_m - yg, k)), np.cos(np.outer(gap_m - yg, k))], -1)
        ints["o_ytab"], ints["nyt"] = put(ytab), ny
        reals["ytab_inv"] = 1.0 / step_y
        step_x = min(0.25 / k[-1], width_m / 16.0)
        nx = math.ceil(width_m / step_x) + 4
        xg = (np.arange(nx) - 1.0) * step_x
        ints["o_xtab"], ints["nxtab"] = put(np.exp(-np.outer(xg, k))), nx
        reals["xtab_inv"] = 1.0 / step_x
    values = np.concatenate(parts) if parts else np.zeros(1)
    return AuxBlock(values, reals, ints)


def far_truncation_bound(gap_m: float, far_m: float, n_modes: int) -> float:
    """Largest error of one far source [in units of its ``K``] after ``n_modes`` modes:
    ``4 r^(M+1) / (1 - r)``, ``r = exp(-pi d / h)``, for sources at least ``d = far_m`` away
    in x.  With ``n_modes = 0`` it bounds the field of one source left out by a cut-off."""
    r = math.exp(-math.pi * far_m / gap_m)
    return 4.0 * r ** (n_modes + 1) / (1.0 - r)


def modes_for_tolerance(gap_m: float, far_m: float, tol: float) -> int:
    """Smallest ``M`` with ``far_truncation_bound(h, d, M) <= tol``."""
    if not 0.0 < tol < 1.0:
        raise ValueError(f"tol must satisfy 0 < tol < 1, got {tol!r}")
    m = 0
    while far_truncation_bound(gap_m, far_m, m) > tol:
        m += 1
    return m


# --------------------------------------------------------------------------------------------
# standalone driver
# --------------------------------------------------------------------------------------------
#: the standalone kernel's indices (its own prm / iprm arrays, lam given per particle), one
#: per compiled variant (rows, layer)
_INDICES: dict[str, Any] = {
    **{f"p_{k}": i for i, k in enumerate(REAL_PARAMS)},
    **{f"i_{k}": i for i, k in enumerate(INT_PARAMS)},
}
_STANDALONE = {
    (rows, layer): SpaceChargeIndex(-1, rows=rows, layer=layer, **_INDICES)
    for rows in (False, True)
    for layer in (False, True)
}


@ti.kernel
def space_charge_kernel(
    pos: ND1,  # type: ignore[valid-type]
    lam: ND1,  # type: ignore[valid-type]
    out: ND1,  # type: ignore[valid-type]
    xr: ND1,  # type: ignore[valid-type]
    xi: ND1,  # type: ignore[valid-type]
    xv: ND1,  # type: ignore[valid-type]
    prm: ND1,  # type: ignore[valid-type]
    iprm: ND1,  # type: ignore[valid-type]
    aux: ND1,  # type: ignore[valid-type]
    ix: ti.template(),  # type: ignore[valid-type]
):
    """Space-charge field [V/m] of line charges ``lam`` [C/m] at positions ``pos`` [m] into
    ``out`` (vec2 ndarrays): the stages in order, one launch; ``xr``, ``xi``, ``xv`` the
    scratch arrays (``scratch_sizes``), ``prm``, ``iprm`` the runtime scalars in the order of
    REAL_PARAMS and INT_PARAMS, ``aux`` the tables (``aux_block``), ``ix`` the variant's
    index namespace."""
    sc_stages(
        Bundle(
            None, kin=pos, qmat=lam, xr=xr, xi=xi, xv=xv, prm=prm, iprm=iprm, aux=aux, fcache=out
        ),
        ix,
    )


def _real() -> Any:
    return ti.lang.impl.current_cfg().default_fp


class SpaceChargeField:
    """Scratch arrays and parameters for the space-charge field of ``n`` particles.

    Args:
        n_particles: number of particles (the size of the position/charge ndarrays).
        gap_m: ``h`` [m].
        period_m: ``P`` [m], the x-period of the box.
        cutoff_m: near/far distance ``w`` [m]: every source within ``|dx| < w`` (and some up
            to ``w + w_b``) is summed exactly by (N1); all farther ones by ``n_modes`` modes.
        n_modes: ``M``, modes of the far part (0: a plain cut-off pair sum).
        n_sub: bins per cut-off, ``s``: the box gets ``n_b = floor(s P / w)`` bins of
            ``w_b = P / n_b``, the near zone is ``2 s + 1`` bins (``(2 + 1/s) w`` wide) and the
            far sums start ``s`` bins (``s w_b >= w``) away.  Needs ``n_b >= 2 s + 1``.
        x0_m: left edge of the box [m].
        y_min_m: ``y`` is clamped to ``[y_min, h - y_min]`` [m] (default ``1e-6 h``).
        symmetric: evaluate each near pair once for both particles (half shell, bins coloured
            with stride ``s + 1`` so parallel threads never write the same particle) instead
            of once per target.
        self_image: include each particle's own image field (``-K cot(pi y / h)``).
        row_spacing_m: ``T`` [m]: each disc is a row of point charges ``q = lambda T`` along z
            (point_rows); None: line charges.
        layer: the OPC's dielectric layer (layered_strip.Layer); None: the bare conductor.
        row_tol: the rows' screened term is left out beyond ``reach_u(row_tol) T``, which must
            not exceed ``cutoff_m``.

    ``evaluate(pos, lam, out)`` fills ``out`` (vec2 ndarray, [V/m]) from ``pos`` (vec2
    ndarray, [m]) and ``lam`` (ndarray of line charges ``q / D``, [C/m]), all of the runtime's
    float type; the force on disc ``i`` is ``q_i E_i``.  The error per far (or, with
    ``M = 0``, left-out) source ``j`` is at most ``error_bound_per_source * K_j``.
    """

    def __init__(
        self,
        n_particles: int,
        gap_m: float,
        period_m: float,
        cutoff_m: float,
        n_modes: int,
        n_sub: int = 1,
        x0_m: float = 0.0,
        y_min_m: float | None = None,
        symmetric: bool = True,
        self_image: bool = True,
        row_spacing_m: float | None = None,
        layer: ls.Layer | None = None,
        row_tol: float = 1e-6,
    ) -> None:
        for name, v in (("gap_m", gap_m), ("period_m", period_m), ("cutoff_m", cutoff_m)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"SpaceChargeField.{name} must be a positive length, got {v!r}")
        if not 1 <= int(n_sub) <= MAX_SUB:
            raise ValueError(f"SpaceChargeField.n_sub must be 1..{MAX_SUB}, got {n_sub!r}")
        n_bins = bins_for(period_m, cutoff_m, n_sub)
        if n_bins < 2 * n_sub + 1:
            raise ValueError(
                f"SpaceChargeField.cutoff_m={cutoff_m!r} is too long for the period "
                f"{period_m!r} m: at most period * n_sub / (2 n_sub + 1) is valid"
            )
        if int(n_modes) < 0:
            raise ValueError(f"SpaceChargeField.n_modes must be >= 0, got {n_modes!r}")
        if int(n_particles) < 1:
            raise ValueError(f"SpaceChargeField.n_particles must be >= 1, got {n_particles!r}")
        self.n = int(n_particles)
        self.gap_m = float(gap_m)
        self.period_m = float(period_m)
        self.n_sub = int(n_sub)
        self.n_bins = n_bins
        self.width_m = self.period_m / n_bins
        self.n_modes = int(n_modes)
        self.x0_m = float(x0_m)
        self.y_min_m = 1e-6 * self.gap_m if y_min_m is None else float(y_min_m)
        self.symmetric = bool(symmetric)
        self.layer = layer if layer is not None else ls.BARE
        self.row_spacing_m = row_spacing_m
        self.reach_m = 0.0 if row_spacing_m is None else row_reach_m(row_spacing_m, row_tol)
        rows, lay = row_spacing_m is not None, not self.layer.conductor
        if (rows or lay) and not self.symmetric:
            raise ValueError("SpaceChargeField: rows and a layer need symmetric=True")
        if self.reach_m > cutoff_m:
            raise ValueError(
                f"SpaceChargeField.cutoff_m={cutoff_m!r} is shorter than the rows' reach "
                f"{self.reach_m!r} m (reach_u(row_tol) T): raise it"
            )
        self.ix = _STANDALONE[(rows, lay)]
        blk = aux_block(
            self.gap_m, self.period_m / n_bins, n_bins, self.n_sub, self.n_modes, row_spacing_m,
            self.reach_m, self.layer,
        )  # fmt: skip
        real = _real()
        nr, ni, nv = scratch_sizes(self.n, n_bins, self.n_modes)
        self.xr = ti.ndarray(real, nr)
        self.xi = ti.ndarray(ti.i32, ni)
        self.xv = ti.ndarray(ti.types.vector(2, real), nv)
        np_real = np.float64 if real == ti.f64 else np.float32
        reals = {
            "x0": self.x0_m, "period": self.period_m, "width": self.width_m, "gap": self.gap_m,
            "ymin": self.y_min_m, "self": 1.0 if self_image else 0.0, "inv_depth": 1.0,
        }  # fmt: skip
        ints = {
            "n": self.n, "nb": n_bins, "sub": self.n_sub, "modes": self.n_modes,
            "sym": int(self.symmetric), "or": 0, "oi": 0, "ov": 0,
        }  # fmt: skip
        reals.update(blk.reals)
        ints.update(blk.ints)
        ints["aux"] = 0
        self.prm = ti.ndarray(real, len(REAL_PARAMS))
        self.prm.from_numpy(np.array([reals[k] for k in REAL_PARAMS], np_real))
        self.iprm = ti.ndarray(ti.i32, len(INT_PARAMS))
        self.iprm.from_numpy(np.array([ints[k] for k in INT_PARAMS], np.int32))
        self.aux = ti.ndarray(real, blk.values.size)
        self.aux.from_numpy(blk.values.astype(np_real))

    @property
    def far_distance_m(self) -> float:
        """``s w_b`` [m]: the far sums hold the sources at least this far away in x."""
        return self.n_sub * self.width_m

    @property
    def error_bound_per_source(self) -> float:
        """``far_truncation_bound(h, s w_b, M)``: error of one far source in units of K."""
        return far_truncation_bound(self.gap_m, self.far_distance_m, self.n_modes)

    def evaluate(self, pos: Any, lam: Any, out: Any) -> None:
        """Space-charge field [V/m] at every particle into ``out`` (see class doc)."""
        for name, arr in (("pos", pos), ("lam", lam), ("out", out)):
            if arr.shape[0] != self.n:
                raise ValueError(
                    f"SpaceChargeField.evaluate: {name} holds {arr.shape[0]} particles, "
                    f"the field was built for n_particles={self.n}"
                )
        space_charge_kernel(
            pos, lam, out, self.xr, self.xi, self.xv, self.prm, self.iprm, self.aux, self.ix
        )

    def evaluate_numpy(self, xy: np.ndarray, lam: np.ndarray, reuse: bool = False) -> np.ndarray:
        """Convenience for tests, benchmarks and analyses: numpy ``(n, 2)`` [m] and ``(n,)``
        [C/m] in, ``(n, 2)`` [V/m] out (copies through ndarrays of the runtime's float type;
        ``reuse``: keep those ndarrays for the next call)."""
        xy = np.asarray(xy, dtype=np.float64)
        if xy.shape != (self.n, 2):
            raise ValueError(f"xy must have shape ({self.n}, 2), got {xy.shape}")
        real = _real()
        np_real = np.float64 if real == ti.f64 else np.float32
        vec2 = ti.types.vector(2, real)
        arrays = getattr(self, "_io", None) if reuse else None
        if arrays is None:
            arrays = (ti.ndarray(vec2, self.n), ti.ndarray(real, self.n), ti.ndarray(vec2, self.n))
            if reuse:
                self._io = arrays
        pos, q, out = arrays
        pos.from_numpy(xy.astype(np_real))
        q.from_numpy(np.broadcast_to(np.asarray(lam, np.float64), (self.n,)).astype(np_real))
        self.evaluate(pos, q, out)
        return out.to_numpy().astype(np.float64)


def bins_for(period_m: float, cutoff_m: float, n_sub: int) -> int:
    """``n_b = floor(s P / w)``: bins of the box for cut-off ``w`` and ``s`` bins per cut-off
    (a quotient within 1e-9 of a whole number counts as that number: 400 um / 20 um = 20)."""
    return int(math.floor(n_sub * period_m / cutoff_m * (1.0 + 1e-9)))
