"""What limits development: the field on top of each developed layer, and what holds the supply.

For each image area of the OPC profile (the paper's |x| < b, or each area of a latent image;
results gathered over the box's periods) at one instant of a run (SI units; the roll at its
high level ``v_high``, the development phase):

* **the field at the top of the developed layer**: probes across the area's middle 80 % at
  the height where a toner of the mean radius would rest on the local layer (the highest
  ``y + r`` of the developed toner within one radius in x, plus that radius). There the
  applied field (the engine's: Eq. 38 or the profile's closed form, with the
  photoconductor's share of the roll voltage) gives the *drive* ``-s E_y`` (``s`` the toner's
  charge sign: positive pushes toner to the OPC); the toner's own field (the model of
  ``forces.space_charge``: all toner, their images, at zero charge probes) gives the
  *total*; the field of the toner on the OPC alone, over the drive, is the fraction of the
  drive *the layer cancels*.
* **the force balance of the toner still on the roll above the area**: ``q E_y`` of the
  applied field at ``v_high`` and of the space charge (the supply's own charge and images,
  the layer's), against the DMT pull-off ``2 pi w r`` of a toner on the roll; a toner is
  *detachable* if the two fields push it towards the OPC harder than that.
* **the limit**, in this order: *space charge* if the layer cancels at least 90 % of the
  drive at its top (the developed layer has stopped development; what remains of the total
  field there is then the supply's own, which cannot pull its toner off); *supply* if no
  toner on the roll above the area is detachable (none left, or all of it held: the field
  cannot pull off what is left); otherwise *time* (toner could still come). In a supply of
  several rows only the lowest row can be detachable at a time (the rows below a toner push
  it towards the roll), and it leaves first, so one detachable toner means development goes
  on.

The toner's field at the probes is evaluated by a standalone
:class:`taichi_dem.space_charge.SpaceChargeField` of the scene's setup (the toner plus the
probes, which carry no charge), so it is the force model of the run itself.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from . import latent_image as li
from . import toner

__all__ = ["AreaLimit", "LIMIT_FRACTION", "area_limits", "probe_fields"]

#: threshold of the limit's name: the layer cancelling all but this fraction of the drive is
#: "space charge"
LIMIT_FRACTION = 0.1
#: probes per image area
N_PROBES = 9


@dataclass
class AreaLimit:
    """The limit of development on one image area of the profile (over the box's periods)."""

    area: int
    start_m: float
    end_m: float
    width_m: float
    developed: int
    developed_kg_m2: float | None
    layer_top_m: float  # median height of the probes (the resting test toner's centre)
    drive_V_m: float  # median applied field pushing toner to the OPC (v_high)
    total_V_m: float  # median total field (applied + all toner's) at the layer top
    layer_cancels: float  # median fraction of the drive the OPC's toner cancels
    on_roll: int  # toner still on the roll above the area
    roll_pull_N: float  # median applied force towards the OPC on them (v_high)
    roll_space_charge_N: float  # median space-charge force on them, towards the OPC
    roll_adhesion_N: float  # median pull-off 2 pi w r (0 without adhesion)
    roll_detachable: int  # those pushed to the OPC harder than their pull-off
    limit: str  # "space charge", "supply" or "time"


def _applied(sim: Any, x: np.ndarray, y: np.ndarray, v_dev: float) -> tuple[Any, Any]:
    """The engine's applied field [V/m] at points (its method and terms)."""
    from . import electrostatics as es
    from .forces.development import field_params, gain, profile

    scene = sim.scene
    c = scene.forces.electrostatic
    yc = np.clip(y, 0.0, c.gap)
    if c.method == "closed_form":
        return li.closed_form_field(profile(scene), x, yc, c.gap, v_dev, gain(scene))
    if c.latent_image is None:
        ex, ey = es.field(x, yc, v_dev, field_params(scene))
        return ex, ey + (1.0 - gain(scene)) * v_dev / c.gap
    p = profile(scene)
    alpha, a_n, b_n = li.fourier_coefficients(p, int(c.n_terms))
    return li.fourier_field(x, yc, p.mean_V, alpha, a_n, b_n, c.gap, v_dev, gain(scene))


def probe_fields(
    sim: Any, probes: np.ndarray, charged: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The toner's own field [V/m] at ``probes`` (n, 2) [m] and at every toner: the scene's
    space-charge model with only the toner ``charged`` (bool mask; all by default) carrying
    charge. Zeros without an enabled forces.space_charge."""
    n = sim.n
    sc_cfg = sim.scene.forces.space_charge
    if sc_cfg is None or not sc_cfg.enabled:
        return np.zeros((probes.shape[0], 2)), np.zeros((n, 2))
    from .forces.space_charge import depth_of, space_charge_setup
    from .space_charge import SpaceChargeField

    s = space_charge_setup(sim.scene)
    key = (n + probes.shape[0], s)
    cache = sim.__dict__.setdefault("_limit_fields", {})
    if key not in cache:
        cache.clear()
        cache[key] = SpaceChargeField(
            n + probes.shape[0], s.gap_m, s.period_m, s.cutoff_m, s.n_modes, n_sub=s.n_sub,
            x0_m=s.x0_m, self_image=bool(sc_cfg.image_force), row_spacing_m=s.row_spacing_m,
            layer=None if s.layer.conductor else s.layer, row_tol=float(sc_cfg.tolerance),
        )  # fmt: skip
    f = cache[key]
    k = sim.kinematics()
    lam = sim.model.charge / depth_of(sim.scene)
    if charged is not None:
        lam = np.where(charged, lam, 0.0)
    xy = np.concatenate([k[:, :2], probes])
    xy[:, 1] = np.clip(xy[:, 1], 1e-3 * s.gap_m, (1 - 1e-3) * s.gap_m)
    e = f.evaluate_numpy(xy, np.concatenate([lam, np.zeros(probes.shape[0])]), reuse=True)
    return e[n:], e[:n]


def _median(v: np.ndarray) -> float:
    return float(np.median(v)) if v.size else math.nan


def area_limits(sim: Any, f: toner.Fates | None = None) -> list[AreaLimit]:
    """The limit of development on each image area (module docstring), now."""
    f = f if f is not None else toner.fates(sim)
    scene = sim.scene
    es = scene.forces.electrostatic
    prof = li.profile_of(es)
    h = float(es.gap)
    v_high = float(es.v_high)
    q = sim.model.charge
    sign = 1.0 if q.sum() >= 0 else -1.0
    x, y, r = f.x, f.y, f.radius
    r_mean = float(np.mean(r))
    xlo, xhi = sim.box[0], sim.box[1]
    period = prof.period_m
    m_lo = math.floor((xlo - prof.x0_m) / period)
    m_hi = math.ceil((xhi - prof.x0_m) / period)
    on_opc = (f.fate == "developed") | (f.fate == "fog")
    area_of = prof.area_index(x)
    probes, owner = [], []
    for ia, (a, b) in enumerate(prof.areas_m):
        for m in range(m_lo, m_hi):
            lo, hi = a + m * period, b + m * period
            if hi <= xlo or lo >= xhi:
                continue
            xs = lo + (hi - lo) * (0.1 + 0.8 * (np.arange(N_PROBES) + 0.5) / N_PROBES)
            for xp in xs:
                near = on_opc & (np.abs(x - xp) < r)
                top = float(np.max(y[near] + r[near])) if near.any() else 0.0
                probes.append((xp, min(top + r_mean, h - r_mean)))
                owner.append(ia)
    pr = np.array(probes, dtype=np.float64).reshape(-1, 2)
    own = np.array(owner, dtype=np.int64)
    e_all, e_toner = probe_fields(sim, pr)
    e_layer, _ = probe_fields(sim, pr, charged=on_opc)
    ax, ay = _applied(sim, pr[:, 0], pr[:, 1], v_high)
    del ax
    drive = -sign * np.asarray(ay)
    total = -sign * (np.asarray(ay) + e_all[:, 1])
    cancels = sign * e_layer[:, 1] / np.where(drive != 0, drive, math.nan)
    _, ty = _applied(sim, x, y, v_high)
    pull = -q * np.asarray(ty)  # forces towards the OPC (any charge sign)
    push_sc = -q * e_toner[:, 1]
    ad = scene.contact.adhesion
    w = 0.0 if ad is None else float(getattr(ad, "work_of_adhesion", 0.0) or 0.0)
    pull_off = 2.0 * math.pi * w * r
    a_ = toner.areas(sim)
    periods = (xhi - xlo) / period
    out = []
    for ia, (a, b) in enumerate(prof.areas_m):
        sel = own == ia
        dev = (f.fate == "developed") & (area_of == ia)
        roll = (f.fate == "on_roll") & (area_of == ia)
        mass = float(f.mass[dev].sum())
        per_area = None
        if a_.depth_m is not None:
            per_area = mass / ((b - a) * periods * a_.depth_m)
        det = int(np.sum(pull[roll] + push_sc[roll] > pull_off[roll]))
        tot, drv, canc = _median(total[sel]), _median(drive[sel]), _median(cancels[sel])
        if canc >= 1.0 - LIMIT_FRACTION:
            limit = "space charge"
        elif det == 0:
            limit = "supply"
        else:
            limit = "time"
        out.append(
            AreaLimit(
                ia,
                float(a),
                float(b),
                float(b - a),
                int(dev.sum()),
                per_area,
                _median(pr[sel, 1]),
                drv,
                tot,
                _median(cancels[sel]),
                int(roll.sum()),
                _median(pull[roll]),
                _median(push_sc[roll]),
                _median(pull_off[roll]),
                det,
                limit,
            )  # fmt: skip
        )
    return out


def summary(limits: list[AreaLimit]) -> list[dict[str, Any]]:
    """The limits as summary.json entries (floats rounded to 6 digits)."""
    rows = []
    for lim in limits:
        d = asdict(lim)
        rows.append({k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in d.items()})
    return rows
