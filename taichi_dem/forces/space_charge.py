"""Space charge: F = q E_sc, the field of all other toner and of the toner's own images in the
grounded electrodes (beyond the paper; its conclusion names toner-toner Coulomb forces).

Model (docs/physics/space_charge.md): 2D like the applied field of Eqs. 32-38. Each disc of charge q
stands for a row of toner along z with spacing D (``forces.space_charge.depth``), a line
charge lambda = q / D [C/m], in the strip 0 < y < h between the OPC (y = 0) and the roll
(y = h = ``forces.electrostatic.gap``), both grounded for this part of the field (their
potentials belong to the applied field, added by superposition), periodic in x with the box
period P. The field at disc i is the strip Green's function (G2) summed over every other disc,
its periodic copies and all plate images, plus the disc's own image field
-lambda_i / (4 eps0 h) cot(pi y_i / h) (``image_force``); it is evaluated once every
``refresh_every`` steps (default: every step) in the engine's prepare stage, by the near/far
method of :mod:`taichi_dem.space_charge` (exact pairs within the cut-off, sine-series modes
beyond, error per far source below ``tolerance`` K).
Geometry, depth, cut-off and modes are runtime values: changing them compiles nothing.
"""

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import taichi as ti

from .. import layered_strip as ls
from .. import space_charge as sc
from ..arrays import CHARGE
from ..flags import F_FIELD_GO, F_FIELD_STALE
from ..space_charge_stages import sc_stages, self_field
from .base import BodyForce


@dataclass(frozen=True)
class SpaceChargeSetup:
    """The evaluator's geometry for a scene (SI units)."""

    gap_m: float
    period_m: float
    x0_m: float
    n_sub: int
    n_bins: int
    width_m: float  # bin width P / n_bins
    n_modes: int
    row_spacing_m: float | None  # T of the rows of point charges (None: line charges)
    reach_m: float  # the rows' screened term is left out beyond it (0: lines)
    layer: ls.Layer  # the OPC's dielectric layer (ls.BARE: the conductor)
    cutoff_m: float  # the near zone's cut-off: forces.space_charge.cutoff or the reach

    @property
    def far_m(self) -> float:
        """The far sums hold every source at least this far away in x (n_sub bins)."""
        return self.n_sub * self.width_m

    @property
    def bound_per_source(self) -> float:
        """Largest field error of one far source in units of its lambda / (4 eps0 h)."""
        if self.layer.conductor:
            return sc.far_truncation_bound(self.gap_m, self.far_m, self.n_modes)
        k, norm = ls.eigenmodes(self.gap_m, self.layer, self.n_modes + 2000)
        tail = 2.0 * self.gap_m / norm[self.n_modes :] * np.exp(-k[self.n_modes :] * self.far_m)
        return float(tail.sum())


def layer_of(scene: Any) -> ls.Layer:
    """The scene's OPC layer (forces.electrostatic.photoconductor; ls.BARE without one)."""
    es = scene.forces.electrostatic
    pc = None if es is None else es.photoconductor
    if pc is None:
        return ls.BARE
    return ls.Layer(float(pc.thickness), float(pc.relative_permittivity))


def depth_of(scene: Any) -> float:
    """T [m]: forces.space_charge.depth (set from supply_mass_per_area by the Simulation)."""
    c = scene.forces.space_charge
    if c.depth is None:
        raise ValueError(
            "forces.space_charge.depth is not resolved: supply_mass_per_area needs the "
            "particles (taichi_dem.toner.resolve_depth)"
        )
    return float(c.depth)


def space_charge_setup(scene: Any) -> SpaceChargeSetup:
    """Bins and modes of ``forces.space_charge`` for the scene's box and gap: with rows the
    near zone reaches at least the rows' screened term (``reach_u(tolerance) T``)."""
    c = scene.forces.space_charge
    d = scene.domain
    gap = float(scene.forces.electrostatic.gap)
    period = float(d.xmax - d.xmin)
    layer = layer_of(scene)
    rows = c.charges == "rows"
    t_row = depth_of(scene) if rows else None
    tol = float(c.tolerance)
    reach = sc.row_reach_m(t_row, tol) if t_row is not None else 0.0
    cutoff = max(float(c.cutoff), reach)
    n_bins = sc.bins_for(period, cutoff, c.n_sub)
    width = period / n_bins
    if c.n_modes is not None:
        modes = int(c.n_modes)
    elif layer.conductor:
        modes = sc.modes_for_tolerance(gap, c.n_sub * width, tol)
    else:
        modes = sc.layer_modes(gap, layer, c.n_sub * width, tol)
    return SpaceChargeSetup(
        gap, period, float(d.xmin), int(c.n_sub), n_bins, width, modes, t_row, reach, layer,
        cutoff,
    )  # fmt: skip


def aux_of(s: SpaceChargeSetup) -> sc.AuxBlock:
    """The tables of the rows and of the layer for a setup (cached per setup)."""
    return _aux_cached(s)


@lru_cache(maxsize=8)
def _aux_cached(s: SpaceChargeSetup) -> sc.AuxBlock:
    return sc.aux_block(
        s.gap_m, s.width_m, s.n_bins, s.n_sub, s.n_modes, s.row_spacing_m, s.reach_m, s.layer
    )


#: the iparams of the stages that this force declares (the rest are the engine's: n, the
#: scratch offsets, the aux block)
_ENGINE_INTS = {"n": "n", "or": "x_space_charge_r", "oi": "x_space_charge_i",
                "ov": "x_space_charge_v", "aux": "aux_space_charge"}  # fmt: skip
_OWN_INTS = tuple(k for k in sc.INT_PARAMS if k not in _ENGINE_INTS)


@ti.data_oriented
class SpaceCharge(BodyForce):
    """q E_sc in N, E_sc of the strip Green's function with images (prepare: all at once);
    the variant says what is compiled in: 'rows' (point-charge rows), 'layer' (the dielectric
    OPC), both ('rows+layer') or neither ('')."""

    name = "space_charge"
    params = tuple(f"sc_{k}" for k in sc.REAL_PARAMS)
    iparams = (*(f"sc_{k}" for k in _OWN_INTS), "sc_refresh")
    has_prepare = True
    uses_aux = True

    def bind(self, ns: Any) -> None:
        super().bind(ns)
        reals = {k: getattr(ns, f"p_sc_{k}") for k in sc.REAL_PARAMS}
        ints = {k: getattr(ns, f"i_sc_{k}") for k in _OWN_INTS}
        ints.update({k: getattr(ns, f"i_{v}") for k, v in _ENGINE_INTS.items()})
        parts = set(self.variant.split("+")) if self.variant else set()
        self.ix = sc.SpaceChargeIndex(
            CHARGE,
            self.part,
            F_FIELD_GO,
            rows="rows" in parts,
            layer="layer" in parts,
            self_in_force=True,
            **{f"p_{k}": v for k, v in reals.items()},
            **{f"i_{k}": v for k, v in ints.items()},
        )

    def scratch_sizes(self, model: Any) -> tuple[int, int, int]:
        s = space_charge_setup(model.scene)
        return sc.scratch_sizes(model.n, s.n_bins, s.n_modes)

    def aux_values(self, scene: Any) -> np.ndarray:
        return aux_of(space_charge_setup(scene)).values

    def param_values(self, scene: Any) -> dict[str, float]:
        s = space_charge_setup(scene)
        c = scene.forces.space_charge
        out = {
            "sc_x0": s.x0_m,
            "sc_period": s.period_m,
            "sc_width": s.width_m,
            "sc_gap": s.gap_m,
            "sc_ymin": 1e-6 * s.gap_m,
            "sc_self": 1.0 if c.image_force else 0.0,
            "sc_inv_depth": 1.0 / depth_of(scene),
        }
        out.update({f"sc_{k}": v for k, v in aux_of(s).reals.items()})
        return out

    def iparam_values(self, scene: Any) -> dict[str, int]:
        s = space_charge_setup(scene)
        out = {
            "sc_nb": s.n_bins,
            "sc_sub": s.n_sub,
            "sc_modes": s.n_modes,
            "sc_sym": 1,
            "sc_refresh": int(scene.forces.space_charge.refresh_every),
        }
        out.update({f"sc_{k}": v for k, v in aux_of(s).ints.items()})
        return out

    @ti.func
    def prepare(self, d: ti.template(), step, time):
        """The pair field at every particle into d.fcache: bin sort, tabulation, far sums (F1)
        or (L4), near pairs (N1) with the rows' screened term (R3) and the layer's correction,
        and the far part at each target (the own images are the force's, every step); in the
        steps that are a multiple of
        refresh_every K, or the first after set_state (flag F_FIELD_STALE), else the field of
        the last evaluation is kept (multiple time stepping: the force lags by up to K - 1
        steps)."""
        for _ in range(1):  # one task: the gate every stage's loop bounds are multiplied by
            go = 0
            if step % d.iprm[ti.static(self.L.i_sc_refresh)] == 0 or d.flags[F_FIELD_STALE]:
                go = 1
            d.flags[F_FIELD_GO] = go
            d.flags[F_FIELD_STALE] = 0
        sc_stages(d, self.ix)

    @ti.func
    def force(self, d: ti.template(), i, k, p, time):
        """q E_sc in N: the pair field from prepare (kept between refreshes) plus the
        particle's own image field at its present height, every step (the image force of a
        toner nearing a plate changes fastest); the charge q in qmat[i]."""
        q = d.qmat[i][ti.static(CHARGE)]
        lam = q * d.prm[ti.static(self.L.p_sc_inv_depth)]
        e_self = d.prm[ti.static(self.L.p_sc_self)] * self_field(d, self.ix, k[1], lam)
        return q * (d.fcache[i] + ti.Vector([0.0 * e_self, e_self]))


def variant_of(scene: Any) -> str:
    """The compiled variant of a scene's space charge: 'rows', 'layer', 'rows+layer' or ''."""
    c = scene.forces.space_charge
    parts = []
    if c.charges == "rows":
        parts.append("rows")
    if not layer_of(scene).conductor:
        parts.append("layer")
    return "+".join(parts)


def describe(scene: Any) -> dict[str, Any]:
    """The evaluator's setup of a scene, for summaries and docs (SI units)."""
    s = space_charge_setup(scene)
    return {
        "charges": scene.forces.space_charge.charges,
        "depth_m": depth_of(scene),
        "row_reach_m": s.reach_m,
        "photoconductor_thickness_m": s.layer.thickness_m,
        "photoconductor_permittivity": s.layer.permittivity if not s.layer.conductor else None,
        "cutoff_m": s.cutoff_m,
        "bins": s.n_bins,
        "bin_width_m": s.width_m,
        "modes": s.n_modes,
        "far_distance_m": s.far_m,
        "bound_per_source": s.bound_per_source,
        "exp_decay_per_h": math.exp(-math.pi),
    }
