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
from typing import Any

import taichi as ti

from .. import space_charge as sc
from ..arrays import CHARGE
from ..flags import F_FIELD_GO, F_FIELD_STALE
from ..space_charge_stages import sc_stages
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

    @property
    def far_m(self) -> float:
        """The far sums hold every source at least this far away in x (n_sub bins)."""
        return self.n_sub * self.width_m

    @property
    def bound_per_source(self) -> float:
        """Largest field error of one far source in units of its lambda / (4 eps0 h)."""
        return sc.far_truncation_bound(self.gap_m, self.far_m, self.n_modes)


def space_charge_setup(scene: Any) -> SpaceChargeSetup:
    """Bins and modes of ``forces.space_charge`` for the scene's box and gap."""
    c = scene.forces.space_charge
    d = scene.domain
    gap = float(scene.forces.electrostatic.gap)
    period = float(d.xmax - d.xmin)
    n_bins = sc.bins_for(period, c.cutoff, c.n_sub)
    width = period / n_bins
    if c.n_modes is not None:
        modes = int(c.n_modes)
    else:
        modes = sc.modes_for_tolerance(gap, c.n_sub * width, c.tolerance)
    return SpaceChargeSetup(gap, period, float(d.xmin), int(c.n_sub), n_bins, width, modes)


@ti.data_oriented
class SpaceCharge(BodyForce):
    """q E_sc in N, E_sc of the strip Green's function with images (prepare: all at once)."""

    name = "space_charge"
    params = ("sc_x0", "sc_period", "sc_width", "sc_gap", "sc_ymin", "sc_self", "sc_inv_depth")
    iparams = ("sc_n_bins", "sc_n_sub", "sc_n_modes", "sc_symmetric", "sc_refresh")
    has_prepare = True

    def bind(self, ns: Any) -> None:
        super().bind(ns)
        reals = {k: getattr(ns, f"p_sc_{k}") for k in sc.REAL_PARAMS}
        ints = {
            "n": ns.i_n,
            "nb": ns.i_sc_n_bins,
            "sub": ns.i_sc_n_sub,
            "modes": ns.i_sc_n_modes,
            "sym": ns.i_sc_symmetric,
            "or": ns.i_x_space_charge_r,
            "oi": ns.i_x_space_charge_i,
            "ov": ns.i_x_space_charge_v,
        }
        self.ix = sc.SpaceChargeIndex(
            CHARGE,
            self.part,
            F_FIELD_GO,
            **{f"p_{k}": v for k, v in reals.items()},
            **{f"i_{k}": v for k, v in ints.items()},
        )

    def scratch_sizes(self, model: Any) -> tuple[int, int, int]:
        s = space_charge_setup(model.scene)
        return sc.scratch_sizes(model.n, s.n_bins, s.n_modes)

    def param_values(self, scene: Any) -> dict[str, float]:
        s = space_charge_setup(scene)
        c = scene.forces.space_charge
        return {
            "sc_x0": s.x0_m,
            "sc_period": s.period_m,
            "sc_width": s.width_m,
            "sc_gap": s.gap_m,
            "sc_ymin": 1e-6 * s.gap_m,
            "sc_self": 1.0 if c.image_force else 0.0,
            "sc_inv_depth": 1.0 / float(c.depth),
        }

    def iparam_values(self, scene: Any) -> dict[str, int]:
        s = space_charge_setup(scene)
        return {
            "sc_n_bins": s.n_bins,
            "sc_n_sub": s.n_sub,
            "sc_n_modes": s.n_modes,
            "sc_symmetric": 1,
            "sc_refresh": int(scene.forces.space_charge.refresh_every),
        }

    @ti.func
    def prepare(self, d: ti.template(), step, time):
        """E_sc at every particle into d.fcache: bin sort, tabulation, far sums (F1), near
        pairs (N1), the own image and the far part at each target; in the steps that are a
        multiple of refresh_every K, or the first after set_state (flag F_FIELD_STALE), else
        the field of the last evaluation is kept (multiple time stepping: the force lags by
        up to K - 1 steps)."""
        for _ in range(1):  # one task: the gate every stage's loop bounds are multiplied by
            go = 0
            if step % d.iprm[ti.static(self.L.i_sc_refresh)] == 0 or d.flags[F_FIELD_STALE]:
                go = 1
            d.flags[F_FIELD_GO] = go
            d.flags[F_FIELD_STALE] = 0
        sc_stages(d, self.ix)

    @ti.func
    def force(self, d: ti.template(), i, k, p, time):
        """q E_sc in N (the charge q in qmat[i]; E_sc from prepare)."""
        return d.qmat[i][ti.static(CHARGE)] * d.fcache[i]


def describe(scene: Any) -> dict[str, Any]:
    """The evaluator's setup of a scene, for summaries and docs (SI units)."""
    s = space_charge_setup(scene)
    return {
        "bins": s.n_bins,
        "bin_width_m": s.width_m,
        "modes": s.n_modes,
        "far_distance_m": s.far_m,
        "bound_per_source": s.bound_per_source,
        "exp_decay_per_h": math.exp(-math.pi),
    }
