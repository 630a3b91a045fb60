"""Development result of a toner scene: the fate of every toner, and its summary.

A toner is *on the OPC* when it touches the OPC wall (the wall named 'opc', else the lowest
horizontal wall) or touches, through a chain of contacts, a toner that does; likewise *on the
roll* (wall 'roll', else the highest). Toner on the OPC with its centre inside an image area
(|x| < b, periodic with 2 L, Eq. 32; or an area of the latent image) is *developed*; outside
it is *fog*. Toner on the roll and not on the OPC is *on the roll*; the rest is *in flight*.
A toner whose centre lies behind a half-plane wall is *lost* (it went through it).
:func:`fates` is the one definition; the summary, the fate table and the validation cases all
use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .latent_image import profile_of
from .walls import HALFPLANE

FATES = ("developed", "fog", "in_flight", "on_roll", "lost")
#: summary keys of the fates (the names of earlier summaries)
SUMMARY_KEYS = {
    "developed": "image_area",
    "fog": "fog",
    "in_flight": "in_flight",
    "on_roll": "on_roll",
    "lost": "lost",
}


def wall_index(sim: Any, name: str, lowest: bool) -> int | None:
    """Index of the wall called name, else of the lowest (highest) horizontal half-plane."""
    w = sim.walls
    for k, nm in enumerate(w.names):
        if nm == name:
            return k
    horiz = [
        (float(w.a[k, 1]), k)
        for k in range(w.n)
        if w.kind[k] == HALFPLANE and abs(w.b[k, 0]) < 1e-12
    ]
    if not horiz:
        return None
    return min(horiz)[1] if lowest else max(horiz)[1]


def attached(n: int, seeds: np.ndarray, pairs_i: np.ndarray, pairs_j: np.ndarray) -> np.ndarray:
    """Particles connected to the seed set through the contact graph (flood fill)."""
    on = np.zeros(n, dtype=bool)
    on[seeds] = True
    while True:
        grow = on.copy()
        grow[pairs_j[on[pairs_i]]] = True
        grow[pairs_i[on[pairs_j]]] = True
        if (grow == on).all():
            return on
        on = grow


@dataclass
class Fates:
    """Per-toner fate (one of FATES) and the data it was decided on (SI units)."""

    fate: np.ndarray
    x: np.ndarray
    y: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    charge: np.ndarray
    landing_time: np.ndarray  # first contact with the OPC, s (-1: never)
    landing_x: np.ndarray  # m (NaN: never)

    def count(self, name: str) -> int:
        return int((self.fate == name).sum())

    def mass_of(self, name: str) -> float:
        return float(self.mass[self.fate == name].sum())


def fates(sim: Any) -> Fates:
    """The fate of every toner of a simulation with the development field."""
    es = sim.scene.forces.electrostatic
    if es is None:
        raise ValueError("fates: the scene has no forces.electrostatic section")
    k = sim.kinematics()
    x, y = k[:, 0], k[:, 1]
    n = sim.n
    pc, wc = sim.contacts(), sim.wall_contacts()
    k_opc = wall_index(sim, "opc", lowest=True)
    k_roll = wall_index(sim, "roll", lowest=False)

    def group(kw: int | None) -> np.ndarray:
        if kw is None:
            return np.zeros(n, dtype=bool)
        return attached(n, wc["i"][wc["wall"] == kw], pc["i"], pc["j"])

    on_opc, on_roll = group(k_opc), group(k_roll)
    lost = sim.walls.behind(np.stack([x, y], 1)) if sim.walls.n else np.zeros(n, bool)
    inside = profile_of(es).image_mask(x)
    fate = np.full(n, "in_flight", dtype="<U9")
    fate[on_roll & ~on_opc] = "on_roll"
    fate[on_opc & inside] = "developed"
    fate[on_opc & ~inside] = "fog"
    fate[lost] = "lost"
    t_land = np.full(n, -1.0)
    x_land = np.full(n, np.nan)
    if k_opc is not None:
        t_first, x_first = sim.first_wall_contact()
        t_land = t_first[:, k_opc]
        x_land = np.where(t_land >= 0, x_first[:, k_opc], np.nan)
    return Fates(
        fate,
        x,
        y,
        sim.particles.radius.copy(),
        sim.model.mass.copy(),
        sim.model.charge.copy(),
        t_land,
        x_land,
    )


def resolve_depth(scene: Any, particles: Any) -> None:
    """Set ``forces.space_charge.depth`` from ``supply_mass_per_area`` (when given): each disc
    stands for a row of toner spaced T along z, so the supply (all toner of the scene) has the
    mass per area ``sum m / (P T)`` over the box width P, and ``T = sum m / (P M_A)``.
    Called by the Simulation once the particles exist (the engine's parameters need T)."""
    sc = scene.forces.space_charge
    if sc is None or sc.supply_mass_per_area is None:
        return
    names = list(scene.materials)
    rho = np.array([scene.materials[n].density for n in names])[particles.material]
    mass = float(np.sum(4.0 / 3.0 * math.pi * particles.radius**3 * rho))
    width = float(scene.domain.xmax - scene.domain.xmin)
    sc.depth = mass / (width * float(sc.supply_mass_per_area))


#: packing fraction of a hexagonal layer of discs (2D): the layer density of the limit line
HEX_PACKING = math.pi / (2.0 * math.sqrt(3.0))


@dataclass
class Areas:
    """Lengths of x (m) of the image areas and of the rest of the OPC, and the depth D (m)
    one disc stands for (forces.space_charge.depth; None: masses per area are undefined)."""

    image_m: float
    fog_m: float
    depth_m: float | None

    def per_area(self, mass_kg: float, image: bool) -> float | None:
        """Mass per area (kg/m^2) on the image areas or on the rest."""
        if self.depth_m is None:
            return None
        length = self.image_m if image else self.fog_m
        return mass_kg / (length * self.depth_m) if length > 0 else math.nan


def areas(sim: Any) -> Areas:
    """The image-area and non-image lengths of the box (periodic: its width; else the drawing
    box) with the OPC's image pattern of period 2 L (Eq. 32's |x| < b, or the latent image's
    areas)."""
    es = sim.scene.forces.electrostatic
    xlo, xhi = sim.box[0], sim.box[1]
    width = xhi - xlo
    periods = width / (2.0 * es.half_period)
    per = sum(b - a for a, b in profile_of(es).areas_m)
    image = min(per * periods, width)
    sc = sim.scene.forces.space_charge
    depth = None if sc is None or sc.depth is None else float(sc.depth)
    return Areas(image, width - image, depth)


def limit_mass_per_area(sim: Any, dv: float) -> float | None:
    """Space-charge limit M/A in kg/m^2 of a uniform layer on the OPC under the bias dV (V):
    the layer's centroid at half its thickness M / (2 rho_layer) plus the dielectric OPC's
    d / kappa, ``(Q/M) M (M / (2 rho_layer) + d / kappa) = eps0 dV`` (without a layer:
    M/A = sqrt(2 eps0 dV rho_layer / (Q/M))): Q/M the mass-weighted mean of the toner,
    rho_layer the density of a hexagonal layer of the discs, 0.907 (4/3) r rho / D (r the
    mass-weighted mean radius; 0.6 rho for D = 2 r). None without a depth, or for dV <= 0."""
    from .strip_field import EPS0

    a = areas(sim)
    q, m = sim.model.charge, sim.model.mass
    if a.depth_m is None or dv <= 0 or q.sum() <= 0:
        return None
    rho = m / (4.0 / 3.0 * math.pi * sim.particles.radius**3)
    r_mean = float((m * sim.particles.radius).sum() / m.sum())
    rho_layer = HEX_PACKING * 4.0 / 3.0 * r_mean * float((m * rho).sum() / m.sum()) / a.depth_m
    qm = float(q.sum() / m.sum())
    pc = sim.scene.forces.electrostatic.photoconductor
    s = 0.0 if pc is None else float(pc.thickness) / float(pc.relative_permittivity)
    aa, bb, cc = qm / (2.0 * rho_layer), qm * s, -EPS0 * dv
    return (-bb + math.sqrt(bb * bb - 4.0 * aa * cc)) / (2.0 * aa)


def areal_densities(sim: Any) -> dict[str, Any]:
    """The areal densities the 2D slice stands for (each disc a row of toner spaced T along
    z): the depth T, the supply (all toner, the scene's start) as mass and toner per area, and
    the toner per mm^2 of a close-packed monolayer of the mean diameter for comparison. Empty
    without a depth."""
    a = areas(sim)
    if a.depth_m is None:
        return {}
    width = float(sim.box[1] - sim.box[0])
    m = float(sim.model.mass.sum())
    d_mean = 2.0 * float(np.mean(sim.particles.radius))
    return {
        "depth_m": a.depth_m,
        "charges": sim.scene.forces.space_charge.charges,
        "supply_kg_m2": m / (width * a.depth_m),
        "supply_toner_per_mm2": sim.n / (width * a.depth_m) * 1e-6,
        "monolayer_toner_per_mm2": 2.0 / (math.sqrt(3.0) * d_mean**2) * 1e-6,
    }


def field_report(sim: Any) -> dict[str, Any]:
    """How the applied field is evaluated: ``closed_form`` is exact (no truncation); a Fourier
    series (``recurrence``, ``direct``) of ``n_terms`` terms gets its truncation error at the
    height of the smallest toner radius, where a toner resting on the OPC has its centre
    (:func:`taichi_dem.latent_image.truncation_error`: the largest ``|E_N - E|`` over one period
    against the closed form, in V/m and relative to the field's maximum there)."""
    from . import latent_image as li

    es = sim.scene.forces.electrostatic
    if es.method == "closed_form":
        return {"method": "closed_form", "truncation": "none (exact)"}
    y = float(np.min(sim.particles.radius))
    err = li.truncation_error(li.profile_of(es), int(es.n_terms), y, float(es.gap))
    return {"method": es.method, "n_terms": int(es.n_terms), "truncation_at_smallest_radius": err}


def development_summary(sim: Any, f: Fates | None = None) -> dict[str, Any]:
    """Counts and masses (kg) of each fate, first landings on the OPC."""
    f = f if f is not None else fates(sim)
    es = sim.scene.forces.electrostatic
    out: dict[str, Any] = {
        key: {"count": f.count(name), "mass_kg": f.mass_of(name)}
        for name, key in SUMMARY_KEYS.items()
    }
    out["image_half_width_m"] = es.image_half_width
    out["field"] = field_report(sim)
    a = areas(sim)
    if a.depth_m is not None:
        out["image_area"]["mass_per_area_kg_m2"] = a.per_area(f.mass_of("developed"), True)
        out["fog"]["mass_per_area_kg_m2"] = a.per_area(f.mass_of("fog"), False)
        out["areal_densities"] = areal_densities(sim)
    landed = f.landing_time >= 0
    out["first_landing"] = [
        {
            "id": i,
            "radius_m": float(f.radius[i]),
            "time_s": float(f.landing_time[i]) if landed[i] else None,
            "x_m": float(f.landing_x[i]) if landed[i] else None,
        }
        for i in range(sim.n)
    ]
    out["landed_ever"] = int(landed.sum())
    out["mean_landing_time_s"] = float(f.landing_time[landed].mean()) if landed.any() else math.nan
    return out
