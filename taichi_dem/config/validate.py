"""Semantic checks of a built scene: what the types alone cannot say (cross-key rules).

Besides ranges and required combinations: two values that set the same thing are refused,
naming both keys; a value that has no effect under the chosen options is ignored with a
warning naming both keys (:func:`.schema.warn`; per-key conditions are declared as ``applies``
in the schema, the cross-section ones are here and in :mod:`.validate_particles`).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from .errors import SceneError
from .scene import SceneConfig
from .schema import given, warn
from .validate_particles import _vec2, check_particles

#: scene names: they become a folder (renders/<name>) and a file (<name>.mp4)
NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")
NAME_CHARS = "letters A-Z a-z, digits, '_', '-' and '.' (not first, no '..')"


def _check_name(s: SceneConfig) -> None:
    if NAME_RE.fullmatch(s.name) and ".." not in s.name:
        return
    origin = "" if given(s, "name") else " (taken from the scene file name; set name: to fix)"
    raise SceneError(
        "name",
        f"got {s.name!r}{origin}; valid: {NAME_CHARS}, so that the outputs stay inside the "
        "output folder",
    )


def _check_run_length(s: SceneConfig) -> None:
    """Exactly one of simulation.end_time, simulation.steps, forces.electrostatic.periods,
    and at least one step; periods set end_time = periods / frequency."""
    sim = s.simulation
    es = s.forces.electrostatic
    periods = es.periods if es is not None else None
    if periods is not None:
        for key in ("steps", "end_time"):
            if getattr(sim, key) is not None:
                raise SceneError(
                    f"simulation.{key}",
                    f"got {getattr(sim, key)!r} while forces.electrostatic.periods = {periods} "
                    "sets the run length; give one of them: remove simulation."
                    f"{key}, or set forces.electrostatic.periods: null (--set "
                    "forces.electrostatic.periods=null)",
                )
    elif sim.steps is not None and sim.end_time is not None:
        raise SceneError(
            "simulation.steps",
            f"got {sim.steps} beside simulation.end_time = {sim.end_time!r}; give one of them "
            "(e.g. --set simulation.end_time=null)",
        )
    elif sim.end_time is None and sim.steps is None:
        raise SceneError(
            "simulation.end_time",
            "missing; give simulation.end_time, simulation.steps or forces.electrostatic.periods",
        )
    if es is not None and not es.enabled and given(es, "frequency") and periods is None:
        warn(
            s,
            "forces.electrostatic.frequency",
            f"got {es.frequency!r}, which has no effect with forces.electrostatic.enabled = "
            "false and no forces.electrostatic.periods; ignored",
        )
    if es is not None and periods is not None:
        sim.end_time = periods / es.frequency
        sim.steps = None
        if sim.end_time < sim.dt * (1.0 - 1e-9):
            raise SceneError(
                "forces.electrostatic.periods",
                f"{periods} period(s) at frequency {es.frequency:g} Hz last {sim.end_time:g} s, "
                f"shorter than one step simulation.dt = {sim.dt:g} s; valid: periods / "
                "frequency >= dt",
            )
    elif sim.end_time is not None and sim.end_time < sim.dt * (1.0 - 1e-9):
        raise SceneError(
            "simulation.end_time",
            f"got {sim.end_time:g} s, shorter than one step simulation.dt = {sim.dt:g} s; "
            "valid: end_time >= dt",
        )


def _check_friction(s: SceneConfig) -> None:
    pairs: dict[frozenset[str], str] = {}
    for key, mu in s.friction.items():
        parts = key.split("/")
        if len(parts) != 2:
            raise SceneError(f"friction.{key}", "keys are 'materialA/materialB'")
        for p in parts:
            if p not in s.materials:
                raise SceneError(
                    f"friction.{key}",
                    f"unknown material '{p}'; defined: {', '.join(s.materials)}",
                )
        if mu < 0:
            raise SceneError(f"friction.{key}", f"got {mu}; must be >= 0")
        pair = frozenset(parts)
        if pair in pairs:
            raise SceneError(
                f"friction.{key}",
                f"the same pair as friction.{pairs[pair]} (order is free); give each pair once",
            )
        pairs[pair] = key


def _check_contact(s: SceneConfig) -> None:
    c = s.contact
    if c.normal == "linear" and c.linear_stiffness is None:
        raise SceneError("contact.linear_stiffness", "missing; required for normal: linear")
    if c.damping == "restitution" and c.restitution is None:
        raise SceneError("contact.restitution", "missing; required for damping: restitution")
    if c.max_capacity < c.capacity:
        raise SceneError("contact.max_capacity", "must be >= contact.capacity")
    a = c.adhesion
    if a is not None and (a.work_of_adhesion is None) == (a.pull_off_force is None):
        how = "got both" if a.work_of_adhesion is not None else "missing"
        raise SceneError(
            "contact.adhesion.work_of_adhesion",
            f"{how}: give one of contact.adhesion.work_of_adhesion (J/m^2, F_ad = 2 pi w R*) "
            "and contact.adhesion.pull_off_force (N)",
        )


def _check_walls(s: SceneConfig) -> None:
    for i, w in enumerate(s.walls):
        p = f"walls.{i}"
        if w.material not in s.materials:
            raise SceneError(f"{p}.material", f"unknown material '{w.material}'")
        if w.kind == "halfplane":
            if w.point is None or w.normal is None:
                raise SceneError(p, "a halfplane needs point and normal")
            _vec2(w.point, f"{p}.point")
            _vec2(w.normal, f"{p}.normal")
            if math.hypot(*w.normal) == 0:
                raise SceneError(f"{p}.normal", "must not be zero")
        elif w.kind == "polyline":
            pts = w.points or []
            if len(pts) < 2:
                raise SceneError(f"{p}.points", f"got {pts!r}; a polyline needs 2 or more points")
            for j, q in enumerate(pts):
                _vec2(q, f"{p}.points.{j}")
                if j and q == pts[j - 1]:
                    raise SceneError(f"{p}.points.{j}", f"repeats point {j - 1}; remove it")
        else:
            if w.p0 is None or w.p1 is None:
                raise SceneError(p, "a segment needs p0 and p1")
            _vec2(w.p0, f"{p}.p0")
            _vec2(w.p1, f"{p}.p1")
            if w.p0 == w.p1:
                raise SceneError(f"{p}.p1", "must differ from p0")
    if s.vessel is not None:
        if s.vessel.xmax <= s.vessel.xmin:
            raise SceneError("vessel.xmax", f"got {s.vessel.xmax}; must be > vessel.xmin")
        if s.vessel.material not in s.materials:
            raise SceneError("vessel.material", f"unknown material '{s.vessel.material}'")


def _check_domain_and_field(s: SceneConfig) -> None:
    d = s.domain
    if d.periodic_x and (d.xmin is None or d.xmax is None or d.xmax <= d.xmin):
        raise SceneError("domain.periodic_x", "needs domain.xmin < domain.xmax")
    walls = s.all_walls()
    if d.periodic_x and any(w.kind == "segment" or (w.normal and w.normal[0] != 0) for w in walls):
        raise SceneError("domain.periodic_x", "only horizontal half-plane walls are allowed")
    es = s.forces.electrostatic
    if es is not None:
        if es.image_half_width >= es.half_period:
            raise SceneError(
                "forces.electrostatic.image_half_width",
                f"got {es.image_half_width}; must be < half_period = {es.half_period}",
            )
        if d.periodic_x:
            ratio = (d.xmax - d.xmin) / (2 * es.half_period)  # type: ignore[operator]
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise SceneError(
                    "domain.xmax",
                    f"the periodic width {d.xmax - d.xmin:g} m must be a whole number of field "  # type: ignore[operator]
                    f"periods 2 L = {2 * es.half_period:g} m",
                )


def _check_electrodes(s: SceneConfig) -> None:
    """An enabled development field (Eqs. 32-38) and the space charge put the OPC at y = 0
    and the roll at y = forces.electrostatic.gap: a horizontal half-plane facing up (an OPC)
    elsewhere than y = 0, or facing down (a roll) elsewhere than y = gap, contradicts them."""
    es = s.forces.electrostatic
    if es is None or not es.enabled:
        return
    tol = 1e-9 * es.gap
    walls = [(f"walls.{k}", w) for k, w in enumerate(s.walls)]
    if s.vessel is not None:
        floor = s.vessel.floor
        if abs(floor) > tol:
            raise SceneError(
                "vessel.floor",
                f"got {floor:g} m; forces.electrostatic puts the OPC at y = 0 (the field of "
                "Eqs. 32-38 and the electrode images assume it): set vessel.floor: 0",
            )
    for key, w in walls:
        if w.kind != "halfplane" or w.normal is None or w.point is None or w.normal[0] != 0:
            continue
        y = float(w.point[1])
        name = f" ({w.name})" if w.name else ""
        if w.normal[1] > 0 and abs(y) > tol:
            raise SceneError(
                f"{key}.point",
                f"the wall{name} facing up is at y = {y:g} m, but forces.electrostatic puts "
                "the OPC at y = 0 (the field of Eqs. 32-38 and the electrode images assume "
                "it); move the wall to y = 0 (and the scene with it)",
            )
        if w.normal[1] < 0 and abs(y - es.gap) > tol:
            raise SceneError(
                f"{key}.point",
                f"the wall{name} facing down is at y = {y:g} m, but forces.electrostatic.gap "
                f"= {es.gap:g} m puts the roll there (the field and the electrode images "
                "assume it); make them equal",
            )


def _check_space_charge(s: SceneConfig) -> None:
    """forces.space_charge: one of tolerance and n_modes; an enabled field needs the
    electrostatic gap and a periodic box at least 2 n_sub + 1 bins of the cut-off wide."""
    sc = s.forces.space_charge
    if sc is None:
        return
    p = "forces.space_charge"
    if given(sc, "depth") and given(sc, "supply_mass_per_area"):
        raise SceneError(
            f"{p}.supply_mass_per_area",
            f"got {sc.supply_mass_per_area!r} beside {p}.depth = {sc.depth!r}, which it would "
            "set; give one of them",
        )
    if sc.depth is None and sc.supply_mass_per_area is None:
        raise SceneError(
            f"{p}.depth",
            "missing; give depth (m, the spacing of each disc's row of toner along z) or "
            "supply_mass_per_area (kg/m^2, which sets it)",
        )
    if given(sc, "tolerance") and given(sc, "n_modes"):
        raise SceneError(
            f"{p}.tolerance",
            f"got {sc.tolerance!r} beside {p}.n_modes = {sc.n_modes!r}, which sets the number "
            "of modes itself; give one of them",
        )
    if not sc.enabled:
        return
    es = s.forces.electrostatic
    if es is None or not es.enabled:
        raise SceneError(
            p,
            "needs an enabled forces.electrostatic section (its gap h: the OPC at y = 0 and the "
            "roll at y = h are the grounded plates); add it, or set "
            f"{p}.enabled: false",
        )
    d = s.domain
    if not d.periodic_x:
        raise SceneError(
            p,
            "needs domain.periodic_x: true (the field is periodic in x with the box period, "
            "a whole number of field periods 2 L)",
        )
    period = float(d.xmax - d.xmin)  # type: ignore[operator]
    longest = period * sc.n_sub / (2 * sc.n_sub + 1)
    if int(math.floor(sc.n_sub * period / sc.cutoff * (1.0 + 1e-9))) < 2 * sc.n_sub + 1:
        raise SceneError(
            f"{p}.cutoff",
            f"got {sc.cutoff:g} m, too long for the periodic width {period:g} m with n_sub = "
            f"{sc.n_sub}; valid: cutoff <= {longest:g} m",
        )


def _check_without_effect(s: SceneConfig) -> None:
    """Scene-wide keys that have no effect with the chosen particle groups."""
    kinds = [g.kind for g in s.particles]
    if given(s.simulation, "seed") and not any(k in ("pour", "layer") for k in kinds):
        warn(
            s,
            "simulation.seed",
            f"got {s.simulation.seed}, which has no effect: no particle group is drawn at random "
            f"(particles.*.kind are {', '.join(sorted(set(kinds)))}; seed applies to pour and "
            "layer groups); ignored",
        )
    relative_csv = any(
        g.kind == "csv" and not Path(g.file or "/").is_absolute() for g in s.particles
    )
    if given(s, "base_dir") and not relative_csv:
        warn(
            s,
            "base_dir",
            f"got {s.base_dir!r}, which has no effect: no particles.*.file (kind: csv) is a "
            "relative path; ignored",
        )


def _validate(s: SceneConfig) -> None:
    _check_name(s)
    _check_run_length(s)
    if not s.materials:
        raise SceneError("materials", "at least one material is required")
    _check_friction(s)
    _check_contact(s)
    if s.forces.gravity is not None:
        _vec2(s.forces.gravity, "forces.gravity")
    _check_walls(s)
    _check_domain_and_field(s)
    _check_electrodes(s)
    _check_space_charge(s)
    check_particles(s)
    _check_without_effect(s)
