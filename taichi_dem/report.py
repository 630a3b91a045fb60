"""Speed against error of the engine's knobs (dt, precision, field terms and method).

    python -m taichi_dem.report [--out DIR] [--repeats N] [--quick] [--tol T] [--only CASES]

Runs a fixed set of cases and writes ``renders/report/`` (or ``--out``): ``report.md`` (one
Markdown table per case and a "What this means" paragraph generated from the numbers),
``report.json`` (every number) and one log-log PNG per case of error against wall time, one
line per knob, so the fastest setting that meets a tolerance can be read off.

Cases and their references:

1. Head-on impact of two equal spheres (Kim 2008 Table 1 particle material, r = 5 mm,
   approach speed v = 2 m/s, no tangential force). Hertz without damping against Hertz impact
   theory (Johnson, *Contact Mechanics*, 1985, section 11.4): contact time
   t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5) (2.87 in the usual 3-digit form, which is 0.06 %
   high: the exact factor is 2 (2/5) Gamma(2/5) sqrt(pi) / Gamma(9/10) (15/16)^(2/5)), largest
   overlap delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5) and rebound speed v; Hertz with
   the dashpot chosen for restitution e = 0.8 against e; a linear spring K against the
   undamped oscillator of the reduced mass: t_c = pi sqrt(m*/K), delta_max = v sqrt(m*/K).
2. Oblique impact of a sphere on a floor with Coulomb friction (mu = 0.17, Hertz, e = 0.8,
   rotation) at incidence angles where it slides throughout, tan(theta) > 7/2 mu (1 + e):
   rigid-body impulse solution (e.g. Stronge, *Impact Mechanics*, 2000, ch. 5; Brach 1991)
   e_t = 1 - mu (1 + e) / tan(theta) and omega' = -5/2 mu (1 + e) V cos(theta) / R (omega
   counter-clockwise positive), with the measured normal restitution e_n and with e = 0.8.
3. The packing scene (Kim 2008 section 3.1, Table 1, Fig. 5): bed height, packing fraction
   and mean coordination against a float64 run at a tenth of the paper's dt.
4. The toner scene (Kim 2008 section 3.2, Table 2, Eqs. 32-38): first landing time and x of
   every toner on the OPC and the developed count against a float64 run at a tenth of the
   paper's dt with a 200-term field.
5. The development field alone (Eq. 38) on a grid in the gap against the converged float64
   numpy sum (terms until exp(-alpha_n y) < 1e-17).

Timing: the stepping only, median of ``--repeats`` runs with the spread (min-max).
Impacts: one Simulation per setting; the step-by-step measurement run compiles the kernel;
the simulation is then reset to its initial state with ``Simulation.set_state`` (exact: the
contact history is zero once the bodies have separated, which the report checks by comparing
the end state bit for bit) and ``advance(n)`` of the whole impact is timed in one call.
Scenes: one Simulation per setting whose Taichi fields are all copied before the first step and
restored before every repeat (each repeat must reproduce the first bit for bit), ``advance(1)``
first (the first repeat compiles there; not timed), then the remaining steps timed in one call.
Field: the kernel's first launch compiles, then ``launches`` launches per repeat are timed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import taichi as ti
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from . import toner as toner_mod
from .config import load_scene
from .electrostatics import FieldParams, field, make_taichi_field
from .generate import build_particles
from .materials import effective_modulus, pair_tables
from .runner import _bed_metrics
from .runtime import init_taichi
from .simulation import Simulation, mass_and_inertia, stability_limit

__all__ = [
    "HERTZ_TC_COEFF",
    "contact_duration",
    "converged_field",
    "head_on_reference",
    "main",
    "oblique_reference",
    "toner_fates",
]

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "configs" / "packing.yaml"
TONER = ROOT / "configs" / "toner.yaml"

#: Kim 2008 Table 1 materials (Pa, -, kg/m^3).
PARTICLE = {"youngs_modulus": 4.9e9, "poisson_ratio": 0.23, "density": 2500.0}
WALL = {"youngs_modulus": 3.9e9, "poisson_ratio": 0.25, "density": 2500.0}
MU_PP, MU_PW = 0.25, 0.17
R = 0.005  # m, impact sphere radius
V_IMPACT = 2.0  # m/s, approach speed (head-on: relative; oblique: speed of the sphere)
GAP = 1e-6 * R  # m, initial surface gap of the impact set-ups
K_LINEAR = 1e6  # N/m
E_DAMPED = 0.8
#: Exact Hertz contact-time factor: t_c = c (m*^2/(R* E*^2 v))^(1/5) (Johnson 1985, 11.4).
HERTZ_TC_COEFF = (
    2.0 * 0.4 * math.gamma(0.4) * math.sqrt(math.pi) / math.gamma(0.9) * (15.0 / 16.0) ** 0.4
)
PAPER_PACKING_DT = 2.5e-6
PAPER_TONER_DT = 1e-8
CASES = ("head_on", "oblique", "packing", "toner", "field")

HEAD_ON_VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "hertz": ("Hertz, no damping", {"normal": "hertz", "damping": "none", "tangential": False}),
    "hertz_e08": (
        "Hertz, e = 0.8",
        {"normal": "hertz", "damping": "restitution", "restitution": E_DAMPED, "tangential": False},
    ),
    "linear": (
        "linear K = 1e6 N/m",
        {
            "normal": "linear",
            "linear_stiffness": K_LINEAR,
            "damping": "none",
            "tangential": False,
        },
    ),
}
OBLIQUE_CONTACT = {
    "normal": "hertz",
    "damping": "restitution",
    "restitution": E_DAMPED,
    "tangential": True,
    "rotation": True,
}

_START = [time.perf_counter()]


# ----------------------------------------------------------------------------- small helpers


def _log(msg: str) -> None:
    print(f"[report {time.perf_counter() - _START[0]:6.1f} s] {msg}", file=sys.stderr, flush=True)


def _timing(samples: Sequence[float]) -> dict[str, Any]:
    s = [float(x) for x in samples]
    return {"median_s": statistics.median(s), "min_s": min(s), "max_s": max(s), "samples_s": s}


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _fmt_s(t: float) -> str:
    if t < 1e-3:
        return f"{t * 1e6:.0f} us"
    if t < 1.0:
        return f"{t * 1e3:.1f} ms"
    return f"{t:.2f} s"


def _fmt_time(tm: dict[str, Any]) -> str:
    return f"{_fmt_s(tm['median_s'])} ({_fmt_s(tm['min_s'])}-{_fmt_s(tm['max_s'])})"


def _e(x: float | None, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if x == 0:
        return "0"
    return f"{x:.{digits}e}"


def _g(x: float | None, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}g}"


def _pct(x: float) -> str:
    return f"{100 * x:g} %"


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    def esc(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    lines = [esc(header), "|" + "---|" * len(header)]
    lines += [esc(r) for r in rows]
    return "\n".join(lines)


def _largest_dt_per_precision(
    rows: list[dict[str, Any]],
    keys: list[str],
    tol: float,
    what: str,
    detail: Callable[[dict[str, Any], list[str]], str],
) -> list[str]:
    """Per precision: the largest dt fraction whose row meets the tolerance, or the best miss."""
    per = []
    for prec in dict.fromkeys(r["precision"] for r in rows):
        pr = sorted((r for r in rows if r["precision"] == prec), key=lambda r: -r["dt_frac"])
        ok = [r for r in pr if r["meets"]]
        if ok:
            per.append(
                f"{prec}: largest dt tried {what} {_pct(tol)}: {ok[0]['setting']} of the limit "
                f"({detail(ok[0], keys)})"
            )
        else:
            b = min(pr, key=lambda r: _worst(r, keys))
            per.append(
                f"{prec} misses {_pct(tol)} at every dt tried (best {_e(_worst(b, keys))} "
                f"at {b['setting']})"
            )
    return per


def _worst(row: dict[str, Any], keys: Sequence[str]) -> float:
    vals = [row["errors"][k] for k in keys if row["errors"].get(k) is not None]
    return max(vals) if vals else math.nan


def _fastest(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    ok = [r for r in rows if r.get("meets")]
    return min(ok, key=lambda r: r["timing"]["median_s"]) if ok else None


def _order(rows: Sequence[dict[str, Any]], key: str) -> float | None:
    """Observed order p of error ~ dt^p between the two smallest dt of the rows."""
    pts = sorted(
        ((r["dt"], r["errors"].get(key)) for r in rows if r["errors"].get(key)),
        key=lambda t: t[0],
    )
    if len(pts) < 2 or pts[0][1] <= 0 or pts[1][1] <= 0:
        return None
    (d1, e1), (d2, e2) = pts[0], pts[1]
    return math.log(e2 / e1) / math.log(d2 / d1)


def dt_limit(scene: dict[str, Any] | Path, overrides: list[str] | None = None) -> float:
    """Contact stability limit of dt (s) of a scene, as ``Simulation.limit.dt_limit``."""
    s = load_scene(scene, overrides)
    return stability_limit(s, build_particles(s), pair_tables(s)).dt_limit


def impact_scene(
    items: list[dict[str, Any]],
    dt: float,
    precision: str,
    contact: dict[str, Any],
    walls: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """A scene dict of explicit Table 1 particles (material 'particle') and optional walls."""
    return {
        "name": "impact",
        "simulation": {"dt": dt, "steps": 1, "precision": precision},
        "materials": {"particle": dict(PARTICLE), "wall": dict(WALL)},
        "friction": {"particle/particle": MU_PP, "particle/wall": MU_PW},
        "particles": [{"kind": "list", "material": "particle", "items": items}],
        "walls": walls or [],
        "contact": dict(contact),
    }


def _sphere_mass() -> float:
    m, _ = mass_and_inertia(np.array([R]), np.array([PARTICLE["density"]]))
    return float(m[0])


# ----------------------------------------------------------------------------- 1. head-on


def head_on_reference(variant: str) -> dict[str, float | None]:
    """Closed-form t_c (s), delta_max (m) and restitution of the head-on impact variants.

    Hertz (Johnson 1985, 11.4): t_c = HERTZ_TC_COEFF (m*^2/(R* E*^2 v))^(1/5),
    delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5); linear spring: t_c = pi sqrt(m*/K),
    delta_max = v sqrt(m*/K); m* = m/2, R* = r/2, E* of Eq. 28, v the approach speed.
    With damping only the restitution (the target e) is a reference.
    """
    m_star, r_star, v = 0.5 * _sphere_mass(), 0.5 * R, V_IMPACT
    e_star = effective_modulus(
        PARTICLE["youngs_modulus"],
        PARTICLE["poisson_ratio"],
        PARTICLE["youngs_modulus"],
        PARTICLE["poisson_ratio"],
    )
    if variant == "hertz":
        tc = HERTZ_TC_COEFF * (m_star**2 / (r_star * e_star**2 * v)) ** 0.2
        dmax = (15.0 * m_star * v * v / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
        return {"t_c": tc, "delta_max": dmax, "restitution": 1.0}
    if variant == "linear":
        w = math.sqrt(K_LINEAR / m_star)
        return {"t_c": math.pi / w, "delta_max": v / w, "restitution": 1.0}
    return {"t_c": None, "delta_max": None, "restitution": E_DAMPED}


def contact_duration(overlaps: np.ndarray, dt: float) -> float:
    """Time (s) between the zero crossings of the overlap samples, linearly interpolated.

    ``overlaps[k]`` is the overlap after k steps (``overlaps[0]`` the initial, negative gap);
    the same measurement as tests/test_contact_physics.py.
    """
    pos = np.nonzero(overlaps > 0)[0]
    a, b = int(pos[0]), int(pos[-1])
    if a == 0 or b + 1 >= overlaps.size:
        raise ValueError("the overlap history must start and end apart")
    t_in = (a - overlaps[a] / (overlaps[a] - overlaps[a - 1])) * dt
    t_out = (b + overlaps[b] / (overlaps[b] - overlaps[b + 1])) * dt
    return float(t_out - t_in)


def _head_on_items() -> list[dict[str, Any]]:
    h = 0.5 * V_IMPACT
    return [
        {"x": -R - GAP, "y": 0.0, "vx": h, "radius": R},
        {"x": R + GAP, "y": 0.0, "vx": -h, "radius": R},
    ]


def _head_on_initial() -> dict[str, np.ndarray]:
    it = _head_on_items()
    return {
        "x": np.array([p["x"] for p in it]),
        "y": np.zeros(2),
        "vx": np.array([p["vx"] for p in it]),
        "vy": np.zeros(2),
        "omega": np.zeros(2),
    }


def _measure_head_on(sim: Simulation, max_steps: int) -> dict[str, Any]:
    """Step one step per call, recording the overlap; stop once the spheres are apart."""
    x = sim.engine.x.to_numpy().astype(np.float64)
    v = sim.engine.v.to_numpy().astype(np.float64)
    ov = [2 * R - abs(x[1, 0] - x[0, 0])]
    v0 = v[0, 0] - v[1, 0]
    for _ in range(max_steps):
        sim.advance(1)
        x = sim.engine.x.to_numpy().astype(np.float64)
        ov.append(2 * R - abs(x[1, 0] - x[0, 0]))
        if ov[-1] < 0 and max(ov) > 0:
            break
    else:
        raise RuntimeError(f"head-on impact did not end within {max_steps} steps")
    v = sim.engine.v.to_numpy().astype(np.float64)
    dt = sim.scene.simulation.dt
    arr = np.array(ov)
    res = {
        "steps": len(ov) - 1,
        "t_c": contact_duration(arr, dt),
        "delta_max": float(arr.max()),
        "restitution": float(-(v[0, 0] - v[1, 0]) / v0),
        "x_end": sim.engine.x.to_numpy().copy(),
    }
    sim.advance(1)  # apart: the pair's history is cleared (e_n = 0) before any reset
    return res


def _time_impact(
    sim: Simulation, init: dict[str, np.ndarray], steps: int, x_end: np.ndarray, repeats: int
) -> tuple[list[float], bool]:
    """Reset to ``init`` and time ``advance(steps)`` ``repeats`` times; bit-exact check."""
    samples = []
    same = True
    for _ in range(repeats):
        sim.set_state(**init)
        t0 = time.perf_counter()
        sim.advance(steps)
        samples.append(time.perf_counter() - t0)
        same = same and bool(np.array_equal(sim.engine.x.to_numpy(), x_end))
        sim.advance(1)
        if sim.contacts()["i"].size or sim.wall_contacts()["i"].size:
            raise RuntimeError("impact reset: a contact is still active after separation")
    return samples, same


def run_head_on(
    plan: list[tuple[str, str, Sequence[float]]], repeats: int, tol: float
) -> list[dict[str, Any]]:
    """Case 1: every (variant, precision, dt fractions of the limit) of the plan."""
    rows = []
    items = _head_on_items()
    init = _head_on_initial()
    tc_hertz = head_on_reference("hertz")["t_c"]
    assert tc_hertz is not None
    for variant, prec, fracs in sorted(plan, key=lambda p: p[1] != "float64"):
        init_taichi("cpu", prec)
        label, contact = HEAD_ON_VARIANTS[variant]
        ref = head_on_reference(variant)
        lim = dt_limit(impact_scene(items, 1e-12, prec, contact))
        for frac in fracs:
            dt = frac * lim
            sim = Simulation(impact_scene(items, dt, prec, contact))
            assert math.isclose(sim.limit.dt_limit, lim)
            tc_est = ref["t_c"] or tc_hertz
            meas = _measure_head_on(sim, int(10 * tc_est / dt) + 50)
            samples, same = _time_impact(sim, init, meas["steps"], meas["x_end"], repeats)
            errors: dict[str, float | None] = {}
            for k in ("t_c", "delta_max", "restitution"):
                rk = ref[k]
                errors[k] = _rel(meas[k], rk) if rk is not None else None
            row: dict[str, Any] = {
                "variant": variant,
                "variant_label": label,
                "knob": f"{label}, {prec}",
                "setting": f"{frac:g}",
                "precision": prec,
                "dt_frac": frac,
                "dt": dt,
                "dt_limit": lim,
                "steps": meas["steps"],
                "timing": _timing(samples),
                "reproducible": same,
                "values": {k: meas[k] for k in ("t_c", "delta_max", "restitution")},
                "reference": ref,
                "errors": errors,
            }
            row["meets"] = _worst(row, list(errors)) <= tol
            rows.append(row)
            _log(
                f"head-on {label}, {prec}, dt = {frac:g} limit: {meas['steps']} steps, errors "
                + ", ".join(f"{k} {_e(v)}" for k, v in errors.items() if v is not None)
                + f", {_fmt_s(row['timing']['median_s'])}"
            )
            del sim
    return rows


# ----------------------------------------------------------------------------- 2. oblique


def oblique_reference(theta_deg: float, e: float) -> dict[str, float]:
    """Rigid-body Coulomb impact of a sphere sliding throughout (Stronge 2000, ch. 5).

    Tangential restitution of the centre e_t = 1 - mu (1 + e) / tan(theta) and rebound
    angular velocity omega' = -5/2 mu (1 + e) V cos(theta) / R (J = 2/5 m R^2, omega
    counter-clockwise positive; moving in +x onto the floor y = 0 spins clockwise). Valid
    while tan(theta) > 7/2 mu (1 + e) (the contact point never sticks).
    """
    th = math.radians(theta_deg)
    return {
        "e_t": 1.0 - MU_PW * (1.0 + e) / math.tan(th),
        "omega": -2.5 * MU_PW * (1.0 + e) * V_IMPACT * math.cos(th) / R,
        "slides_throughout": math.tan(th) > 3.5 * MU_PW * (1.0 + e),
    }


def _oblique_initial(theta_deg: float) -> dict[str, np.ndarray]:
    th = math.radians(theta_deg)
    return {
        "x": np.zeros(1),
        "y": np.array([R + GAP]),
        "vx": np.array([V_IMPACT * math.sin(th)]),
        "vy": np.array([-V_IMPACT * math.cos(th)]),
        "omega": np.zeros(1),
    }


def _measure_oblique(sim: Simulation, theta_deg: float, max_steps: int) -> dict[str, Any]:
    init = _oblique_initial(theta_deg)
    sim.set_state(**init)
    ov = [-GAP]
    for _ in range(max_steps):
        sim.advance(1)
        ov.append(R - float(sim.engine.x.to_numpy()[0, 1]))
        if ov[-1] < 0 and max(ov) > 0:
            break
    else:
        raise RuntimeError(f"oblique impact did not end within {max_steps} steps")
    st = sim.state()
    res = {
        "steps": len(ov) - 1,
        "t_c": contact_duration(np.array(ov), sim.scene.simulation.dt),
        "e_n": float(st["vy"][0] / -init["vy"][0]),
        "e_t": float(st["vx"][0] / init["vx"][0]),
        "omega": float(st["omega"][0]),
        "x_end": sim.engine.x.to_numpy().copy(),
    }
    sim.advance(1)  # apart: the wall history is cleared
    return res


def run_oblique(
    plan: Sequence[tuple[str, Sequence[float]]],
    angles: Sequence[float],
    repeats: int,
    tol: float,
) -> list[dict[str, Any]]:
    """Case 2: sphere on the floor y = 0 at each angle, precision and its dt fractions."""
    rows = []
    floor = {"kind": "halfplane", "point": [0.0, 0.0], "normal": [0.0, 1.0], "material": "wall"}
    items = [{"x": 0.0, "y": R + GAP, "radius": R}]
    tc_hertz = head_on_reference("hertz")["t_c"]
    assert tc_hertz is not None
    for prec, fracs in plan:
        init_taichi("cpu", prec)
        lim = dt_limit(impact_scene(items, 1e-12, prec, OBLIQUE_CONTACT, [floor]))
        for frac in fracs:
            dt = frac * lim
            sim = Simulation(impact_scene(items, dt, prec, OBLIQUE_CONTACT, [floor]))
            for theta in angles:
                meas = _measure_oblique(sim, theta, int(20 * tc_hertz / dt) + 50)
                init = _oblique_initial(theta)
                samples, same = _time_impact(sim, init, meas["steps"], meas["x_end"], repeats)
                ref_m = oblique_reference(theta, meas["e_n"])
                ref_n = oblique_reference(theta, E_DAMPED)
                errors = {
                    "e_n": _rel(meas["e_n"], E_DAMPED),
                    "e_t": _rel(meas["e_t"], ref_m["e_t"]),
                    "omega": _rel(meas["omega"], ref_m["omega"]),
                    "e_t_nominal": _rel(meas["e_t"], ref_n["e_t"]),
                    "omega_nominal": _rel(meas["omega"], ref_n["omega"]),
                }
                row: dict[str, Any] = {
                    "theta_deg": theta,
                    "knob": f"{theta:g} deg, {prec}",
                    "setting": f"{frac:g}",
                    "precision": prec,
                    "dt_frac": frac,
                    "dt": dt,
                    "dt_limit": lim,
                    "steps": meas["steps"],
                    "timing": _timing(samples),
                    "reproducible": same,
                    "values": {k: meas[k] for k in ("t_c", "e_n", "e_t", "omega")},
                    "reference_measured_e_n": ref_m,
                    "reference_e_0.8": ref_n,
                    "errors": errors,
                }
                row["meets"] = _worst(row, ["e_n", "e_t", "omega"]) <= tol
                rows.append(row)
                _log(
                    f"oblique {theta:g} deg, {prec}, dt = {frac:g} limit: {meas['steps']} steps,"
                    f" e_n {meas['e_n']:.4f}, e_t err {_e(errors['e_t'])}, omega err "
                    f"{_e(errors['omega'])}, {_fmt_s(row['timing']['median_s'])}"
                )
            del sim
    return rows


# ----------------------------------------------------------------------------- 3./4. scenes


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


def _fresh_runtime(precision: str) -> None:
    """Reset Taichi so that the next Simulation is the first of a fresh runtime.

    Compiled kernels are cached on disk keyed by their code, which names the fields by id. A
    second Simulation in the same runtime has new field ids and compiles again (~5 s for the
    scenes); the first Simulation of a fresh runtime always gets the same ids, so it loads
    the kernels that an earlier run of the same setting compiled (~1 s), and its helper
    kernels (field copies) are shared by all settings.
    ``init_taichi`` resets only when the precision (or arch, threads) changes, hence the
    round trip through the other precision (~0.5-1 s).
    """
    init_taichi("cpu", "float32" if precision == "float64" else "float64")
    init_taichi("cpu", precision)


def _engine_fields(sim: Simulation) -> dict[str, Any]:
    """Every Taichi field of the simulation's engine (state, model, contact table, flags)."""
    return {
        k: v for k, v in vars(sim.engine).items() if isinstance(v, (ti.ScalarField, ti.MatrixField))
    }


def _scene_runs(
    path: Path,
    overrides: list[str],
    repeats: int,
    measure: Callable[[Simulation], dict[str, Any]],
    prepare: Callable[[Simulation], None] | None = None,
) -> tuple[dict[str, Any], list[float], int, bool, float]:
    """Time ``repeats`` runs of a scene from its initial state; returns the first measurement.

    One Simulation per setting, built in a freshly reset runtime (see ``_fresh_runtime``);
    every Taichi field of its engine is copied once before the first step. Each run restores
    that copy (and the step counter), so it starts from the exact initial state, calls
    ``advance(1)`` (the first run compiles there; not timed) and times the remaining steps in
    one call. Each later run must reproduce the first run's measurement bit for bit (returned
    as ``same``); should the contact table have grown (a new engine), a fresh Simulation is
    built instead of restoring.
    """
    samples: list[float] = []
    first: dict[str, Any] | None = None
    same = True
    precision = load_scene(path, overrides).simulation.precision

    def build() -> tuple[Simulation, dict[str, np.ndarray]]:
        _fresh_runtime(precision)
        s = Simulation(path, overrides=overrides)
        if prepare is not None:
            prepare(s)
        return s, {k: f.to_numpy() for k, f in _engine_fields(s).items()}

    sim, snap = build()
    engine = sim.engine
    n = sim.scene.simulation.n_steps
    lim = sim.limit.dt_limit
    for r in range(repeats):
        if r > 0:
            if sim.engine is not engine:
                sim, snap = build()
                engine = sim.engine
            else:
                for k, f in _engine_fields(sim).items():
                    f.from_numpy(snap[k])
                sim.step_count = 0
                sim.rebuilds = 0
        sim.advance(1)
        t0 = time.perf_counter()
        sim.advance(n - 1)
        samples.append(time.perf_counter() - t0)
        res = measure(sim)
        if first is None:
            first = res
        else:
            same = same and _same(first, res)
    assert first is not None
    return first, samples, n, same, lim


PACKING_KEYS = ("bed_height_m", "packing_fraction", "mean_coordination", "mean_coordination_bed")


def _packing_measure(sim: Simulation) -> dict[str, Any]:
    m = _bed_metrics(sim, sim.state())
    return {k: float(m[k]) if k in m else math.nan for k in PACKING_KEYS}


def run_packing(
    settings: list[tuple[str, str, float, str]],
    ref_dt: float,
    repeats: int,
    tol: float,
    end_time: float | None,
    sensitivity: int,
) -> dict[str, Any]:
    """Case 3: settings are (knob, label, dt, precision); reference float64 at ref_dt.

    ``sensitivity`` extra float64 runs at the paper's dt with one low particle moved by 1 nm
    before the pour measure how much the chaotic pour amplifies a tiny difference.
    """
    extra = [f"simulation.end_time={end_time!r}"] if end_time else []
    init_taichi("cpu", "float64")
    lim = dt_limit(PACKING)
    ref_ov = [f"simulation.dt={ref_dt!r}", "simulation.precision=float64", *extra]
    ref_vals, ref_samples, ref_n, _, _ = _scene_runs(PACKING, ref_ov, 1, _packing_measure)
    _log(f"packing reference dt = {ref_dt:g} s float64: {ref_n} steps, {ref_vals}")

    def errors_of(vals: dict[str, Any]) -> dict[str, float | None]:
        out: dict[str, float | None] = {}
        for k in PACKING_KEYS:
            a, b = vals[k], ref_vals[k]
            out[k] = None if (math.isnan(a) or math.isnan(b) or b == 0) else _rel(a, b)
        return out

    rows = []
    order = sorted(settings, key=lambda s: s[3] != "float64")
    for knob, label, dt, prec in order:
        init_taichi("cpu", prec)
        ov = [f"simulation.dt={dt!r}", f"simulation.precision={prec}", *extra]
        vals, samples, n, same, _ = _scene_runs(PACKING, ov, repeats, _packing_measure)
        row: dict[str, Any] = {
            "knob": knob,
            "setting": label,
            "precision": prec,
            "dt": dt,
            "dt_frac": dt / lim,
            "steps": n,
            "timing": _timing(samples),
            "deterministic": same,
            "values": vals,
            "errors": errors_of(vals),
        }
        row["meets"] = _worst(row, list(PACKING_KEYS)) <= tol
        rows.append(row)
        _log(
            f"packing {knob} {label}: {n} steps, "
            + ", ".join(f"{k} {_e(v)}" for k, v in row["errors"].items())
            + f", {_fmt_s(row['timing']['median_s'])}"
        )
    base = next(
        (r for r in rows if r["dt"] == PAPER_PACKING_DT and r["precision"] == "float64"), None
    )
    nudges: list[dict[str, Any]] = []
    init_taichi("cpu", "float64")
    ov = [f"simulation.dt={PAPER_PACKING_DT!r}", "simulation.precision=float64", *extra]
    for rank, shift in [(0, 1e-9), (0, -1e-9), (1, 1e-9)][:sensitivity]:

        def nudge(sim: Simulation, rank: int = rank, shift: float = shift) -> None:
            st = sim.state()
            x = st["x"].copy()
            x[int(np.argsort(st["y"])[rank])] += shift  # low particles land first
            sim.set_state(x=x)

        vals, samples, n, _, _ = _scene_runs(PACKING, ov, 1, _packing_measure, nudge)
        diff = None
        if base is not None:
            diff = {
                k: (_rel(vals[k], base["values"][k]) if base["values"][k] else None)
                for k in PACKING_KEYS
            }
        what = f"{'lowest' if rank == 0 else 'second lowest'} particle {shift * 1e9:+g} nm in x"
        nudges.append(
            {
                "what": what,
                "dt": PAPER_PACKING_DT,
                "steps": n,
                "timing": _timing(samples),
                "values": vals,
                "errors": errors_of(vals),
                "difference_to_unperturbed": diff,
            }
        )
        _log(f"packing sensitivity ({what}): difference to unperturbed {diff}")
    floor: dict[str, float] = {}
    for k in PACKING_KEYS:
        d = [
            x["difference_to_unperturbed"][k]
            for x in nudges
            if x["difference_to_unperturbed"] and x["difference_to_unperturbed"][k] is not None
        ]
        if d:
            floor[k] = max(d)
    return {
        "dt_limit": lim,
        "reference": {
            "dt": ref_dt,
            "precision": "float64",
            "steps": ref_n,
            "timing": _timing(ref_samples),
            "values": ref_vals,
        },
        "rows": rows,
        "sensitivity": nudges,
        "sensitivity_floor": floor,
        "end_time": end_time or load_scene(PACKING).simulation.end_time,
        "particles": int(build_particles(load_scene(PACKING)).n),
    }


def toner_fates(sim: Simulation) -> np.ndarray:
    """Per-toner fate: 'developed', 'fog', 'in_flight', 'on_roll' or 'lost'.

    The rules of :func:`taichi_dem.toner.development_summary` (on the OPC = touching the OPC
    wall, directly or through a chain of contacts; developed = on the OPC with the centre in
    the image area |x| < b of Eq. 32), per particle instead of as counts.
    """
    es = sim.scene.forces.electrostatic
    assert es is not None
    st = sim.state()
    n = sim.n
    pc, wc = sim.contacts(), sim.wall_contacts()

    def group(k: int | None) -> np.ndarray:
        if k is None:
            return np.zeros(n, dtype=bool)
        return toner_mod._attached(n, wc["i"][wc["wall"] == k], pc["i"], pc["j"])

    on_opc = group(toner_mod._wall_index(sim, "opc", lowest=True))
    on_roll = group(toner_mod._wall_index(sim, "roll", lowest=False))
    lost = np.zeros(n, dtype=bool)
    for w in sim.scene.all_walls():
        if w.kind == "halfplane" and w.point is not None and w.normal is not None:
            side = (st["x"] - w.point[0]) * w.normal[0] + (st["y"] - w.point[1]) * w.normal[1]
            lost |= side < 0
    two_l = 2.0 * es.half_period
    inside = np.abs(st["x"] - two_l * np.round(st["x"] / two_l)) < es.image_half_width
    fate = np.full(n, "in_flight", dtype="<U9")
    fate[on_roll & ~on_opc] = "on_roll"
    fate[on_opc & inside] = "developed"
    fate[on_opc & ~inside] = "fog"
    fate[lost] = "lost"
    return fate


def _toner_measure(sim: Simulation) -> dict[str, Any]:
    t, x = sim.first_wall_contact()
    k = toner_mod._wall_index(sim, "opc", lowest=True)
    assert k is not None
    fates = toner_fates(sim)
    summ = toner_mod.development_summary(sim)
    for name, key in (
        ("developed", "image_area"),
        ("fog", "fog"),
        ("in_flight", "in_flight"),
        ("on_roll", "on_roll"),
        ("lost", "lost"),
    ):
        if int((fates == name).sum()) != summ[key]["count"]:
            raise RuntimeError(f"toner_fates disagrees with development_summary on {key}")
    return {
        "t_land": t[:, k].copy(),
        "x_land": x[:, k].copy(),
        "fates": fates,
        "x_final": sim.state()["x"],
        "developed": int(summ["image_area"]["count"]),
        "landed": int((t[:, k] >= 0).sum()),
    }


def run_toner(
    settings: list[tuple[str, str, list[str], str]],
    ref_overrides: list[str],
    repeats: int,
    tol: float,
    extra: list[str],
) -> dict[str, Any]:
    """Case 4: settings are (knob, label, overrides, precision) of configs/toner.yaml."""
    init_taichi("cpu", "float64")
    scene = load_scene(TONER, extra)
    es = scene.forces.electrostatic
    assert es is not None
    two_l, gap = 2.0 * es.half_period, es.gap
    lim = dt_limit(TONER)
    ref, ref_samples, ref_n, _, _ = _scene_runs(
        TONER, [*ref_overrides, "simulation.precision=float64", *extra], 1, _toner_measure
    )
    _log(f"toner reference {ref_overrides}: {ref_n} steps, developed {ref['developed']}")
    rows = []
    for knob, label, ov, prec in sorted(settings, key=lambda s: s[3] != "float64"):
        init_taichi("cpu", prec)
        over = [*ov, f"simulation.precision={prec}", *extra]
        res, samples, n, same, _ = _scene_runs(TONER, over, repeats, _toner_measure)
        sc = load_scene(TONER, over)
        both = (res["t_land"] >= 0) & (ref["t_land"] >= 0)
        dx = res["x_land"][both] - ref["x_land"][both]
        dx -= two_l * np.round(dx / two_l)
        dtl = np.abs(res["t_land"][both] - ref["t_land"][both])
        rel_t = dtl / ref["t_land"][both]
        any_ = bool(both.any())
        vals = {
            "max_dx_m": float(np.abs(dx).max()) if any_ else math.nan,
            "mean_dx_m": float(np.abs(dx).mean()) if any_ else math.nan,
            "max_dt_land_s": float(dtl.max()) if any_ else math.nan,
            "max_rel_dt_land": float(rel_t.max()) if any_ else math.nan,
            "developed": res["developed"],
            "developed_diff": res["developed"] - ref["developed"],
            "landed": res["landed"],
            "landed_diff": res["landed"] - ref["landed"],
            "fate_changes": int((res["fates"] != ref["fates"]).sum()),
            "changed_max_edge_distance_m": None,
            "fate_transitions": {},
        }
        changed = res["fates"] != ref["fates"]
        for f_ref, f_new in zip(ref["fates"][changed], res["fates"][changed]):
            key = f"{f_ref} -> {f_new}"
            vals["fate_transitions"][key] = vals["fate_transitions"].get(key, 0) + 1
        if changed.any():
            # how close the toner whose fate changed end to the image edge |x| = b
            xs = np.concatenate([res["x_final"][changed], ref["x_final"][changed]])
            xw = np.abs(xs - two_l * np.round(xs / two_l))
            vals["changed_max_edge_distance_m"] = float(np.abs(xw - es.image_half_width).max())
        errors = {
            "max_dx_over_h": vals["max_dx_m"] / gap,
            "mean_dx_over_h": vals["mean_dx_m"] / gap,
            "max_rel_dt_land": vals["max_rel_dt_land"],
        }
        es_s = sc.forces.electrostatic
        assert es_s is not None
        row: dict[str, Any] = {
            "knob": knob,
            "setting": label,
            "precision": prec,
            "dt": sc.simulation.dt,
            "dt_frac": sc.simulation.dt / lim,
            "n_terms": es_s.n_terms,
            "method": es_s.method,
            "steps": n,
            "timing": _timing(samples),
            "deterministic": same,
            "values": vals,
            "errors": errors,
            "t_land_s": res["t_land"].tolist(),
            "x_land_m": res["x_land"].tolist(),
            "fates": res["fates"].tolist(),
        }
        row["meets"] = bool(
            _worst(row, list(errors)) <= tol
            and vals["developed_diff"] == 0
            and vals["fate_changes"] == 0
            and vals["landed_diff"] == 0
        )
        rows.append(row)
        _log(
            f"toner {knob} {label} {prec}: {n} steps, max|dx| {vals['max_dx_m'] * 1e6:.3g} um, "
            f"max|dt| {vals['max_dt_land_s'] * 1e6:.3g} us, developed {vals['developed']} "
            f"({vals['developed_diff']:+d}), fate changes {vals['fate_changes']}, "
            f"{_fmt_s(row['timing']['median_s'])}"
        )
    return {
        "dt_limit": lim,
        "gap_m": gap,
        "reference": {
            "overrides": ref_overrides,
            "precision": "float64",
            "steps": ref_n,
            "timing": _timing(ref_samples),
            "developed": ref["developed"],
            "landed": ref["landed"],
            "mean_landing_time_s": float(ref["t_land"][ref["t_land"] >= 0].mean()),
            "t_land_s": ref["t_land"].tolist(),
            "x_land_m": ref["x_land"].tolist(),
            "fates": ref["fates"].tolist(),
        },
        "end_time_s": scene.simulation.end_time,
        "rows": rows,
    }


# ----------------------------------------------------------------------------- 5. field


def converged_field(
    x: np.ndarray, y: np.ndarray, v_dev: float, p: FieldParams, tail: float = 1e-17
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 38 in float64 with, per height y, every term until exp(-alpha_n y) < tail.

    The n-th term is bounded by 2 |k_n| exp(-alpha_n y) (k_n = a_n alpha_n / D_n, Eq. 33,
    35-36, independent of the truncation), so the omitted tail is below ~1e-16 of the field.
    At least 110 terms are kept (more than any truncation the report assesses).
    """
    xf, yf = np.ravel(x), np.ravel(y)
    ex, ey = np.empty_like(xf), np.empty_like(xf)
    ys, inv = np.unique(yf, return_inverse=True)
    for k, yy in enumerate(ys):
        n = max(110, math.ceil(-math.log(tail) * p.half_period_m / (math.pi * yy)))
        pk = FieldParams(p.half_period_m, p.image_half_width_m, p.gap_m, p.v_charge_V, n)
        idx = np.nonzero(inv == k)[0]
        ex[idx], ey[idx] = field(xf[idx], yf[idx], v_dev, pk)
    return ex.reshape(np.shape(x)), ey.reshape(np.shape(x))


def _field_kernel(efield: Any, px: Any, py: Any, out: Any) -> Any:
    """A kernel evaluating the field func at every point (as benchmarks/bench.py)."""

    def run(vdev):  # type: ignore[no-untyped-def]
        for i in px:
            out[i] = efield(px[i], py[i], vdev)

    # a real annotation object: this module's postponed annotations would be the string "float"
    run.__annotations__ = {"vdev": float}
    return ti.kernel(run)


def run_field(
    n_terms: Sequence[int],
    methods: Sequence[str],
    precisions: Sequence[str],
    nx: int,
    ny: int,
    repeats: int,
    launches: int,
    tol: float,
) -> dict[str, Any]:
    """Case 5: the Taichi field func on an nx x ny grid against the converged float64 sum."""
    p0 = FieldParams()
    v_dev = -300.0
    r_min = 2.5e-6
    xs = np.linspace(-p0.half_period_m, p0.half_period_m, nx, endpoint=False)
    ys = np.linspace(r_min, p0.gap_m - r_min, ny)
    gx, gy = (a.ravel() for a in np.meshgrid(xs, ys))
    t0 = time.perf_counter()
    rx, ry = converged_field(gx, gy, v_dev, p0)
    ref_s = time.perf_counter() - t0
    emag = np.hypot(rx, ry)
    emax, emean = float(emag.max()), float(emag.mean())
    _log(f"field reference on {gx.size} points: {ref_s:.1f} s, max |E| {emax:.3g} V/m")
    # fewest terms whose float64 truncation error on the lowest row (where |E| and the error
    # peak) is within tol of max |E|: bisection on n
    low = gy == ys[0]
    lo_n, hi_n = max(n_terms), 4000

    def row_err(n: int) -> float:
        fx, fy = field(gx[low], gy[low], v_dev, FieldParams(n_terms=n))
        return float(np.hypot(fx - rx[low], fy - ry[low]).max()) / emax

    terms_for_tol = None
    if row_err(lo_n) > tol and row_err(hi_n) <= tol:
        while hi_n - lo_n > 1:
            mid = (lo_n + hi_n) // 2
            lo_n, hi_n = (lo_n, mid) if row_err(mid) <= tol else (mid, hi_n)
        terms_for_tol = hi_n
    trunc = {}
    for n in n_terms:
        fx, fy = field(gx, gy, v_dev, FieldParams(n_terms=n))
        trunc[n] = float(np.hypot(fx - rx, fy - ry).max()) / emax
    rows = []
    npts = gx.size
    for prec in precisions:
        init_taichi("cpu", prec)
        real = ti.f32 if prec == "float32" else ti.f64
        npr = np.float32 if prec == "float32" else np.float64
        px, py = ti.field(real, npts), ti.field(real, npts)
        out = ti.Vector.field(2, real, npts)
        px.from_numpy(gx.astype(npr))
        py.from_numpy(gy.astype(npr))
        for method in methods:
            for n in n_terms:
                run = _field_kernel(make_taichi_field(FieldParams(n_terms=n), method), px, py, out)
                run(v_dev)
                ti.sync()
                samples = []
                for _ in range(repeats):
                    t1 = time.perf_counter()
                    for _ in range(launches):
                        run(v_dev)
                    ti.sync()
                    samples.append((time.perf_counter() - t1) / launches)
                e = out.to_numpy().astype(np.float64)
                err = np.hypot(e[:, 0] - rx, e[:, 1] - ry)
                vals = {
                    "max_abs_V_per_m": float(err.max()),
                    "mean_abs_V_per_m": float(err.mean()),
                    "ns_per_point": statistics.median(samples) / npts * 1e9,
                    "truncation_alone_max_rel": trunc[n],
                }
                errors = {
                    "max_rel": float(err.max()) / emax,
                    "mean_rel": float(err.mean()) / emean,
                }
                row: dict[str, Any] = {
                    "knob": f"{method}, {prec}",
                    "setting": str(n),
                    "precision": prec,
                    "method": method,
                    "n_terms": n,
                    "timing": _timing(samples),
                    "values": vals,
                    "errors": errors,
                    "meets": errors["max_rel"] <= tol,
                }
                rows.append(row)
                _log(
                    f"field {method} {prec} n = {n}: max err {_e(errors['max_rel'])} of max|E|,"
                    f" {vals['ns_per_point']:.1f} ns/point"
                )
    return {
        "points": npts,
        "grid": {"nx": nx, "ny": ny, "y_min_m": r_min, "y_max_m": p0.gap_m - r_min},
        "v_dev_V": v_dev,
        "max_field_V_per_m": emax,
        "terms_for_tol": terms_for_tol,
        "mean_field_V_per_m": emean,
        "reference_seconds": ref_s,
        "launches_per_repeat": launches,
        "threads": int(ti.lang.impl.current_cfg().cpu_max_num_threads),
        "rows": rows,
    }


# ----------------------------------------------------------------------------- plots


def plot_case(
    path: Path,
    title: str,
    rows: Sequence[dict[str, Any]],
    measures: Sequence[tuple[str, str]],
    tol: float | None,
    floors: dict[str, float] | None = None,
    xlabel: str = "wall time of the stepping, s (median, bars min-max)",
    steps_row: bool = False,
) -> None:
    """Log-log error against wall time, one subplot per measure, one line per knob.

    Points are labelled with their setting; filled markers meet every criterion of the case,
    open ones miss one; zero or undefined errors cannot be drawn on a log axis and are left
    out. ``steps_row`` adds a second row against the number of steps (for cases whose wall
    time is the per-call overhead). Uses the Agg canvas (no pyplot state).
    """
    nrow = 2 if steps_row else 1
    fig = Figure(figsize=(4.4 * len(measures), 4.2 * nrow + 0.6), dpi=120)
    FigureCanvasAgg(fig)
    grid = fig.subplots(nrow, len(measures), squeeze=False)
    knobs = list(dict.fromkeys(r["knob"] for r in rows))
    markers = "osD^v<>ph*"
    handles: dict[str, Any] = {}
    all_t = [r["timing"][k] for r in rows for k in ("min_s", "max_s")]
    t_lo, t_hi = min(all_t), max(all_t)
    if t_hi / t_lo < 10.0:  # show at least a decade so the log axis has a labelled tick
        mid = math.sqrt(t_lo * t_hi)
        t_lo, t_hi = mid / math.sqrt(10.0), mid * math.sqrt(10.0)
    for row_i in range(nrow):
        by_steps = row_i == 1
        for ax, (key, label) in zip(grid[row_i], measures):
            for ki, knob in enumerate(knobs):
                pts = [
                    r
                    for r in rows
                    if r["knob"] == knob
                    and r["errors"].get(key) is not None
                    and np.isfinite(r["errors"][key])
                    and r["errors"][key] > 0
                ]
                if not pts:
                    continue
                err = np.array([r["errors"][key] for r in pts])
                colour = f"C{ki % 10}"
                marker = markers[ki % len(markers)]
                if by_steps:
                    x = np.array([float(r["steps"]) for r in pts])
                    h = ax.plot(x, err, color=colour, lw=1.0, label=knob)[0]
                else:
                    x = np.array([r["timing"]["median_s"] for r in pts])
                    lo = x - np.array([r["timing"]["min_s"] for r in pts])
                    hi = np.array([r["timing"]["max_s"] for r in pts]) - x
                    h = ax.errorbar(
                        x, err, xerr=[lo, hi], color=colour, lw=1.0, capsize=2, label=knob
                    )
                handles.setdefault(knob, h)
                for r, xx, ee in zip(pts, x, err):
                    ax.plot(
                        [xx],
                        [ee],
                        marker=marker,
                        ms=5,
                        color=colour,
                        markerfacecolor=colour if r.get("meets") else "white",
                    )
                    ax.annotate(
                        r["setting"],
                        (xx, ee),
                        textcoords="offset points",
                        xytext=(3, 3),
                        fontsize=6,
                        color=colour,
                    )
            if tol is not None:
                h = ax.axhline(tol, ls="--", color="0.35", lw=0.8)
                handles.setdefault(f"tolerance {tol:g}", h)
            if floors and floors.get(key):
                h = ax.axhline(floors[key], ls=":", color="C3", lw=1.0)
                handles.setdefault("sensitivity floor (1 nm nudge)", h)
            ax.set_xscale("log")
            ax.set_yscale("log")
            if by_steps:
                ax.set_xlabel(
                    "steps per impact (the cost that scales in a large scene)", fontsize=7
                )
            else:
                ax.set_xlim(t_lo / 1.3, t_hi * 1.3)
                ax.xaxis.set_minor_formatter(NullFormatter())
                ax.set_xlabel(xlabel, fontsize=7)
            ax.set_ylabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, which="both", alpha=0.25)
    ncol = min(4, max(1, len(handles)))
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=ncol, fontsize=7)
    nleg = math.ceil(len(handles) / ncol)
    fig.suptitle(
        title + "\nfilled markers: the setting meets every criterion of the case; open: it "
        "misses one",
        fontsize=9,
    )
    fig.tight_layout(rect=(0.0, (0.04 + 0.045 * nleg) / nrow, 1.0, 1.0 - 0.05 / nrow))
    fig.savefig(path)


# ----------------------------------------------------------------------------- markdown


def _meets(r: dict[str, Any]) -> str:
    return "yes" if r.get("meets") else "no"


def _overhead_dominated(rows: Sequence[dict[str, Any]]) -> bool:
    """True when the measured times grow far less than the step counts (per-call overhead)."""
    t = [r["timing"]["median_s"] for r in rows]
    n = [r["steps"] for r in rows]
    return max(n) > min(n) and max(t) / min(t) < (max(n) / min(n)) / 3


def _impact_pick(rows: Sequence[dict[str, Any]], all_rows: Sequence[dict[str, Any]]) -> str:
    """The cheapest setting within tolerance: fewest steps when the overhead dominates."""
    ok = [r for r in rows if r["meets"]]
    if not ok:
        return ""
    if _overhead_dominated(all_rows):
        b = min(ok, key=lambda r: (r["steps"], r["timing"]["median_s"]))
        return (
            f" Cheapest setting within tolerance: {b['precision']} at dt = {b['setting']} of the "
            f"limit ({b['steps']} steps, {_fmt_s(b['timing']['median_s'])}; chosen by step count "
            "because the measured times are the per-call overhead, see below)."
        )
    b = min(ok, key=lambda r: r["timing"]["median_s"])
    return (
        f" Fastest measured setting within tolerance: {b['precision']} at dt = {b['setting']} "
        f"of the limit ({_fmt_s(b['timing']['median_s'])}, {b['steps']} steps)."
    )


def _head_on_md(rows: list[dict[str, Any]], tol: float) -> tuple[str, str]:
    header = [
        "variant",
        "precision",
        "dt / limit",
        "dt (s)",
        "steps",
        "stepping time, median (min-max)",
        "t_c err",
        "delta_max err",
        "rebound e",
        "rebound err",
        f"all <= {_pct(tol)}",
    ]
    body = [
        [
            r["variant_label"],
            r["precision"],
            r["setting"],
            _g(r["dt"], 3),
            str(r["steps"]),
            _fmt_time(r["timing"]),
            _e(r["errors"]["t_c"]),
            _e(r["errors"]["delta_max"]),
            f"{r['values']['restitution']:.5f}",
            _e(r["errors"]["restitution"]),
            _meets(r),
        ]
        for r in rows
    ]
    parts = []
    for var in dict.fromkeys(r["variant"] for r in rows):
        vr = [r for r in rows if r["variant"] == var]
        keys = [k for k in ("t_c", "delta_max", "restitution") if vr[0]["errors"][k] is not None]
        s = f"*{vr[0]['variant_label']}* ({', '.join(keys)}): "
        per = _largest_dt_per_precision(
            vr,
            keys,
            tol,
            "within",
            lambda r, k: f"{r['steps']} steps per impact, worst error {_e(_worst(r, k))}",
        )
        s += "; ".join(per) + "."
        f64 = [r for r in vr if r["precision"] == "float64"]
        p = _order(f64, keys[0])
        if p is not None:
            s += f" The float64 {keys[0]} error falls as dt^{p:.1f} between the two smallest dt."
        f32 = [r for r in vr if r["precision"] == "float32"]
        if f64 and f32:
            a = min(f64, key=lambda r: r["dt"])
            b = min(f32, key=lambda r: r["dt"])
            wa, wb = _worst(a, keys), _worst(b, keys)
            if wb > 3 * wa:
                s += (
                    f" At the smallest dt float32 is {wb / wa:.0f}x worse than float64 "
                    f"({_e(wb)} against {_e(wa)}): rounding, not dt, limits it there."
                )
            else:
                s += f" At the smallest dt float32 and float64 agree ({_e(wb)}, {_e(wa)})."
        s += _impact_pick(vr, rows)
        parts.append(s)
    tmin = min(r["timing"]["median_s"] for r in rows)
    tmax = max(r["timing"]["median_s"] for r in rows)
    smin = min(r["steps"] for r in rows)
    smax = max(r["steps"] for r in rows)
    note = f"Stepping one impact takes {_fmt_s(tmin)} to {_fmt_s(tmax)} for {smin} to {smax} steps"
    if smax > smin and tmax / tmin < (smax / smin) / 3:
        note += (
            ": the time is mostly the fixed cost of one `advance` call (kernel launch and flag "
            "read-back), so a smaller dt costs little for two particles; in a large scene the "
            "cost grows with the number of steps, so read the steps column as the cost there."
        )
    else:
        note += "."
    if not all(r["reproducible"] for r in rows):
        note += " Warning: a reset run did not reproduce the measured end state bit for bit."
    else:
        note += " Every timed (reset) run reproduced the measured end state bit for bit."
    return _md_table(header, body), " ".join(parts) + " " + note


def _oblique_md(rows: list[dict[str, Any]], tol: float) -> tuple[str, str]:
    header = [
        "theta",
        "precision",
        "dt / limit",
        "dt (s)",
        "steps",
        "stepping time, median (min-max)",
        "e_n",
        "e_n err vs 0.8",
        "e_t",
        "e_t err (measured e_n)",
        "e_t err (e = 0.8)",
        "omega' (rad/s)",
        "omega' err (measured e_n)",
        "omega' err (e = 0.8)",
        f"e_n, e_t, omega' <= {_pct(tol)}",
    ]
    body = []
    for r in rows:
        v, e = r["values"], r["errors"]
        body.append(
            [
                f"{r['theta_deg']:g} deg",
                r["precision"],
                r["setting"],
                _g(r["dt"], 3),
                str(r["steps"]),
                _fmt_time(r["timing"]),
                f"{v['e_n']:.5f}",
                _e(e["e_n"]),
                f"{v['e_t']:.5f}",
                _e(e["e_t"]),
                _e(e["e_t_nominal"]),
                f"{v['omega']:.3f}",
                _e(e["omega"]),
                _e(e["omega_nominal"]),
                _meets(r),
            ]
        )
    parts = []
    keys = ["e_n", "e_t", "omega"]
    for th in dict.fromkeys(r["theta_deg"] for r in rows):
        tr = [r for r in rows if r["theta_deg"] == th]
        ref = tr[0]["reference_e_0.8"]
        s = (
            f"*{th:g} deg* (rigid-body e_t = {ref['e_t']:.4f}, omega' = {ref['omega']:.2f} "
            f"rad/s at e = 0.8): "
        )
        per = _largest_dt_per_precision(
            tr, keys, tol, "with e_n, e_t and omega' within", lambda r, k: f"{r['steps']} steps"
        )
        s += "; ".join(per) + "."
        ens = [r["values"]["e_n"] for r in tr]
        s += (
            f" The measured e_n ranges over {min(ens):.4f}-{max(ens):.4f} (the dashpot is "
            "tuned for the continuous Hertz contact)."
        )
        fine = min((r for r in tr if r["precision"] == "float64"), key=lambda r: r["dt"])
        s += (
            f" At the smallest float64 dt the friction errors are {_e(fine['errors']['e_t'])} "
            f"(e_t) and {_e(fine['errors']['omega'])} (omega') with the measured e_n, "
            f"{_e(fine['errors']['e_t_nominal'])} and {_e(fine['errors']['omega_nominal'])} "
            "with e = 0.8."
        )
        s += _impact_pick(tr, rows)
        parts.append(s)
    tmin = min(r["timing"]["median_s"] for r in rows)
    tmax = max(r["timing"]["median_s"] for r in rows)
    if _overhead_dominated(rows):
        parts.append(
            f"One impact takes {_fmt_s(tmin)} to {_fmt_s(tmax)} whatever the dt: the fixed cost "
            "of one `advance` call for a single particle, so the steps column is the cost that "
            "matters in a real scene."
        )
    signs = all(r["values"]["omega"] < 0 for r in rows)
    parts.append(
        "Sign check: every rebound spin is "
        + ("clockwise (omega' < 0), as the rigid-body solution says." if signs else "not < 0!")
    )
    return _md_table(header, body), " ".join(parts)


def _packing_md(res: dict[str, Any], tol: float) -> tuple[str, str]:
    header = [
        "knob",
        "setting",
        "precision",
        "dt (s)",
        "dt / limit",
        "steps",
        "stepping time, median (min-max)",
        "bed height (m)",
        "err",
        "packing fraction",
        "err",
        "mean coordination",
        "err",
        "coordination in bed",
        "err",
        f"all <= {_pct(tol)}",
    ]

    def cells(r: dict[str, Any], errs: bool = True) -> list[str]:
        out = []
        for k in PACKING_KEYS:
            out.append(_g(r["values"][k], 5))
            out.append(_e(r["errors"][k]) if errs else "-")
        return out

    ref = res["reference"]
    lim = res["dt_limit"]
    body = [
        [
            "reference",
            "dt / 10",
            "float64",
            _g(ref["dt"], 3),
            _g(ref["dt"] / lim, 3),
            str(ref["steps"]),
            _fmt_time(ref["timing"]),
            *cells(ref, errs=False),
            "-",
        ]
    ]
    for r in res["rows"]:
        body.append(
            [
                r["knob"],
                r["setting"],
                r["precision"],
                _g(r["dt"], 3),
                _g(r["dt_frac"], 3),
                str(r["steps"]),
                _fmt_time(r["timing"]),
                *cells(r),
                _meets(r),
            ]
        )
    for k, sens in enumerate(res["sensitivity"]):
        body.append(
            [
                "sensitivity",
                f"paper dt, nudge {k + 1}: {sens['what']}",
                "float64",
                _g(sens["dt"], 3),
                _g(sens["dt"] / lim, 3),
                str(sens["steps"]),
                _fmt_time(sens["timing"]),
                *cells(sens),
                "-",
            ]
        )
    rows = res["rows"]
    keys = list(PACKING_KEYS)
    n = res["particles"]
    s = (
        f"The pour is chaotic: {n} particles falling and colliding amplify any difference "
        "(dt, rounding, a nudge), so the errors below measure sensitivity as much as "
        "truncation."
    )
    floor = res["sensitivity_floor"]
    names = {
        "bed_height_m": "bed height",
        "packing_fraction": "packing fraction",
        "mean_coordination": "mean coordination",
        "mean_coordination_bed": "coordination in the bed",
    }
    if floor:
        s += (
            f" Moving one low particle by 1 nm before the pour ({len(res['sensitivity'])} "
            "run(s) at the paper's dt in float64) changes the metrics by up to "
            + ", ".join(f"{_e(v)} ({names[k]})" for k, v in floor.items())
            + " relative to the unperturbed run: the floor below which a difference says "
            "nothing about dt or precision."
        )
        above = [names[k] for k, v in floor.items() if v > tol]
        if above:
            s += (
                f" For {', '.join(above)} that floor is above the {_pct(tol)} tolerance, so "
                "meeting the tolerance there is partly luck."
            )
    zref = res["reference"]["values"]["mean_coordination"]
    if zref and not math.isnan(zref):
        s += (
            f" One contact more or less changes the mean coordination by 2/{n} = {2 / n:.2g}, "
            f"i.e. {_e(2 / n / zref)} of its {zref:.3g}: the coordination errors come in steps "
            "of that size."
        )
    ok = [r for r in rows if r["meets"]]
    s += f" Settings within {_pct(tol)} on all four metrics: {len(ok)} of {len(rows)}."
    fast = _fastest(rows)
    if fast is not None:
        s += (
            f" The fastest of them is {fast['knob']} {fast['setting']} "
            f"({fast['precision']}, {_fmt_s(fast['timing']['median_s'])})"
        )
        if floor and any(v > tol for v in floor.values()):
            s += ", but with the nudge floor above the tolerance that is luck, not accuracy."
        else:
            s += "."
    else:
        b = min(rows, key=lambda r: _worst(r, keys))
        s += (
            f" The closest is {b['knob']} {b['setting']} ({b['precision']}), worst error "
            f"{_e(_worst(b, keys))}."
        )
    hp = [
        r for r in rows if r["errors"]["bed_height_m"] is not None and r["errors"]["bed_height_m"]
    ]
    if hp:
        hmax = max(r["errors"]["bed_height_m"] for r in hp)
        s += f" Bed height stays within {100 * hmax:.2g} % of the reference for every setting."
    if floor:
        below = [
            r
            for r in rows
            if all(r["errors"][k] is not None and r["errors"][k] <= v for k, v in floor.items())
        ]
        s += (
            f" {len(below)} of {len(rows)} settings differ from the reference by no more than a"
            " 1 nm nudge does on every metric"
            + (": " + ", ".join(f"{r['knob']} {r['setting']}" for r in below) if below else "")
            + "."
        )
    if not all(r["deterministic"] for r in rows):
        s += " Warning: repeated runs of one setting did not give identical metrics."
    else:
        s += " Repeated runs of each setting gave identical metrics (the engine is deterministic)."
    return _md_table(header, body), s


def _share_paper_row(rows: list[dict[str, Any]]) -> None:
    """Show the paper's run (float64, 1e-8 s, 50 terms, recurrence) in the n_terms line too."""
    knob = "n_terms, recurrence, float64"
    paper = next(
        (r for r in rows if r["knob"] == "dt, float64" and r["setting"] == "paper 1e-8"), None
    )
    line = [i for i, r in enumerate(rows) if r["knob"] == knob]
    if paper is None or not line or any(rows[i]["n_terms"] == 50 for i in line):
        return
    cp = dict(paper, knob=knob, setting="50", same_run_as="dt, float64, paper 1e-8")
    after = [i for i in line if rows[i]["n_terms"] > 50]
    rows.insert(after[0] if after else line[-1] + 1, cp)


def _toner_md(res: dict[str, Any], tol: float) -> tuple[str, str]:
    header = [
        "knob",
        "setting",
        "precision",
        "dt (s)",
        "n_terms",
        "method",
        "steps",
        "stepping time, median (min-max)",
        "landed",
        "developed",
        "developed diff",
        "fate changes",
        "max |dx| (um)",
        "mean |dx| (um)",
        "max |dt_land| (us)",
        "max |dt_land| / t_land",
        "meets",
    ]
    ref = res["reference"]
    ref_es = load_scene(TONER, ref["overrides"]).forces.electrostatic
    assert ref_es is not None
    ref_dt = load_scene(TONER, ref["overrides"]).simulation.dt
    body = [
        [
            "reference",
            "-",
            "float64",
            _g(ref_dt, 3),
            str(ref_es.n_terms),
            ref_es.method,
            str(ref["steps"]),
            _fmt_time(ref["timing"]),
            str(ref["landed"]),
            str(ref["developed"]),
            "-",
            "-",
            "-",
            "-",
            "-",
            "-",
            "-",
        ]
    ]
    for r in res["rows"]:
        v = r["values"]
        body.append(
            [
                r["knob"],
                r["setting"] + (" (same run as paper 1e-8)" if "same_run_as" in r else ""),
                r["precision"],
                _g(r["dt"], 3),
                str(r["n_terms"]),
                r["method"],
                str(r["steps"]),
                _fmt_time(r["timing"]),
                str(v["landed"]),
                str(v["developed"]),
                f"{v['developed_diff']:+d}",
                str(v["fate_changes"]),
                _g(v["max_dx_m"] * 1e6, 3),
                _g(v["mean_dx_m"] * 1e6, 3),
                _g(v["max_dt_land_s"] * 1e6, 3),
                _e(v["max_rel_dt_land"]),
                _meets(r),
            ]
        )
    rows = [r for r in res["rows"] if "same_run_as" not in r]
    gap_um = res["gap_m"] * 1e6
    ok = [r for r in rows if r["meets"]]
    s = (
        f"Tolerance here: max |dx| <= {_pct(tol)} of the gap h ({tol * gap_um:.3g} um), "
        f"landing times within {_pct(tol)}, and the same landed and developed counts and "
        f"fates as the reference. {len(ok)} of {len(rows)} settings meet it."
    )
    fast = _fastest(rows)
    if fast is not None:
        s += (
            f" The fastest is {fast['knob']} = {fast['setting']} ({fast['precision']}, "
            f"{fast['n_terms']} terms, {fast['method']}, "
            f"{_fmt_s(fast['timing']['median_s'])})."
        )
    changed = [r for r in rows if r["values"]["fate_changes"]]
    if changed:
        s += (
            " Fates change (reference -> setting) for "
            + "; ".join(
                f"{r['knob']} = {r['setting']}: "
                + ", ".join(f"{c} x {k}" for k, c in r["values"]["fate_transitions"].items())
                for r in changed
            )
            + "."
        )
        edge = max(r["values"]["changed_max_edge_distance_m"] for r in changed)
        if edge < 1e-6:
            s += (
                f" Every toner whose fate changed ends within {edge * 1e6:.3g} um of the image "
                "edge |x| = b, where a shift that small decides between developed and not."
            )
    else:
        s += " No setting changes the fate of any toner."
    worst = max(rows, key=lambda r: r["values"]["max_dx_m"])
    s += (
        f" The largest landing-x difference is {worst['values']['max_dx_m'] * 1e6:.3g} um "
        f"({worst['knob']} = {worst['setting']}, {worst['precision']})."
    )
    terms = [r for r in res["rows"] if r["knob"].startswith("n_terms")]
    if terms:
        by_method: dict[str, list[dict[str, Any]]] = {}
        for r in terms:
            by_method.setdefault(r["method"], []).append(r)
        for m, mr in by_method.items():
            good = sorted((r for r in mr if r["meets"]), key=lambda r: r["n_terms"])
            if good:
                s += f" With {m} evaluation {good[0]['n_terms']} terms suffice."
        d = {(r["method"], r["n_terms"]): r for r in terms}
        common = sorted({n for (_, n) in d if ("direct", n) in d and ("recurrence", n) in d})
        if common:
            n = common[-1]
            td = d[("direct", n)]["timing"]["median_s"]
            tr = d[("recurrence", n)]["timing"]["median_s"]
            s += (
                f" At {n} terms the whole run takes {_fmt_s(td)} with direct and "
                f"{_fmt_s(tr)} with recurrence evaluation."
            )
    if not all(r["deterministic"] for r in rows):
        s += " Warning: repeated runs of one setting did not give identical landings."
    return _md_table(header, body), s


def _field_md(res: dict[str, Any], tol: float) -> tuple[str, str]:
    header = [
        "precision",
        "method",
        "n_terms",
        f"time per launch ({res['points']:,} points), median (min-max)",
        "ns / point",
        "max |dE| (V/m)",
        "mean |dE| (V/m)",
        "max |dE| / max |E|",
        "mean |dE| / mean |E|",
        "truncation alone: max / max |E|",
        f"max <= {_pct(tol)}",
    ]
    rows = res["rows"]
    body = [
        [
            r["precision"],
            r["method"],
            str(r["n_terms"]),
            _fmt_time(r["timing"]),
            f"{r['values']['ns_per_point']:.1f}",
            _g(r["values"]["max_abs_V_per_m"], 3),
            _g(r["values"]["mean_abs_V_per_m"], 3),
            _e(r["errors"]["max_rel"]),
            _e(r["errors"]["mean_rel"]),
            _e(r["values"]["truncation_alone_max_rel"]),
            _meets(r),
        ]
        for r in rows
    ]
    s = (
        f"Errors are measured on {res['points']:,} grid points with y in "
        f"[{res['grid']['y_min_m'] * 1e6:g}, {res['grid']['y_max_m'] * 1e6:g}] um (max |E| "
        f"{res['max_field_V_per_m']:.3g} V/m, near the image edges on the OPC)."
    )
    fast = _fastest(rows)
    if fast is not None:
        s += (
            f" The fastest setting with max error <= {_pct(tol)} is {fast['method']}, "
            f"{fast['precision']}, {fast['n_terms']} terms ({fast['values']['ns_per_point']:.1f}"
            " ns per point)."
        )
    else:
        b = min(rows, key=lambda r: r["errors"]["max_rel"])
        at_n = [r["errors"]["max_rel"] for r in rows if r["n_terms"] == b["n_terms"]]
        every = max(at_n) <= 1.01 * min(at_n)
        s += (
            f" No setting reaches {_pct(tol)} in the max error: the best is "
            f"{_e(b['errors']['max_rel'])} at {b['n_terms']} terms ("
            + ("every method and precision" if every else f"{b['method']}, {b['precision']}")
            + f"), of which truncation alone is {_e(b['values']['truncation_alone_max_rel'])}:"
            " near the OPC the series converges like exp(-n pi y / L)."
        )
        if res.get("terms_for_tol"):
            s += (
                f" The float64 sum needs about {res['terms_for_tol']} terms for a max error of "
                f"{_pct(tol)} at y = {res['grid']['y_min_m'] * 1e6:g} um."
            )
    mean_ok = sorted(
        (r for r in rows if r["errors"]["mean_rel"] <= tol), key=lambda r: r["n_terms"]
    )
    if mean_ok:
        s += (
            f" The mean error is within {_pct(tol)} from {mean_ok[0]['n_terms']} terms "
            f"({mean_ok[0]['method']}, {mean_ok[0]['precision']})."
        )
    d = {(r["precision"], r["method"], r["n_terms"]): r for r in rows}
    ratios = [
        d[(p, "direct", n)]["timing"]["median_s"] / d[(p, "recurrence", n)]["timing"]["median_s"]
        for (p, m, n) in d
        if m == "direct" and (p, "recurrence", n) in d
    ]
    if ratios:
        s += (
            f" Recurrence evaluation is {min(ratios):.1f}x to {max(ratios):.1f}x faster than "
            "direct evaluation for the same terms."
        )
    pr = [r for r in rows if r["precision"] == "float32"]
    if pr:
        big = max(pr, key=lambda r: r["n_terms"])
        s += (
            f" In float32 the max error at {big['n_terms']} terms is "
            f"{_e(big['errors']['max_rel'])}, against "
            f"{_e(big['values']['truncation_alone_max_rel'])} from truncation alone."
        )
    s += (
        f" Timings use {res['threads']} CPU thread(s), {res['launches_per_repeat']} launches "
        "per repeat."
    )
    return _md_table(header, body), s


# ----------------------------------------------------------------------------- plans and main


def _plan(quick: bool) -> dict[str, Any]:
    if quick:
        return {
            "head_on": [
                ("hertz", "float64", (0.5, 0.1, 0.02)),
                ("hertz", "float32", (0.02,)),
                ("hertz_e08", "float64", (0.02,)),
            ],
            "oblique": {"plan": [("float64", (0.1,))], "angles": (60.0, 75.0)},
            "packing": {"dt": {"float64": ("paper",)}, "end_time": 0.1, "sens": 1},
            "toner": {
                "dt": {"float64": ("paper",)},
                "n_terms": {"recurrence": (10,)},
                "end_time": 1e-4,
            },
            "field": {
                "n_terms": (10, 50),
                "methods": ("direct", "recurrence"),
                "precisions": ("float64",),
                "nx": 200,
                "ny": 100,
                "launches": 3,
            },
        }
    fr = (0.5, 0.2, 0.1, 0.05, 0.02)
    fr32 = (0.5, 0.02)  # float32 at the ends of the dt range (time budget; see the report)
    both = ("float64", "float32")
    # scenes: dt as fractions of the limit or the paper's dt; float32 without 0.2 (budget)
    dt_sets = {"float64": (0.5, "paper", 0.2, 0.1), "float32": (0.5, "paper", 0.1)}
    return {
        "head_on": [(v, "float64", fr) for v in HEAD_ON_VARIANTS]
        + [(v, "float32", fr32) for v in HEAD_ON_VARIANTS],
        "oblique": {"plan": [("float64", fr), ("float32", fr32)], "angles": (60.0, 75.0)},
        "packing": {"dt": dt_sets, "end_time": None, "sens": 3},
        "toner": {
            "dt": dt_sets,
            # direct evaluation at 100 terms costs ~10 s a run; case 5 times it
            "n_terms": {"direct": (10, 25, 50), "recurrence": (10, 25, 50, 100)},
            "end_time": None,
        },
        "field": {
            "n_terms": (10, 25, 50, 100),
            "methods": ("direct", "recurrence"),
            "precisions": both,
            "nx": 400,
            "ny": 250,
            "launches": 5,
        },
    }


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m taichi_dem.report",
        description="Speed against error of dt, precision and field settings; writes "
        "report.md, report.json and log-log plots.",
    )
    p.add_argument("--out", default="renders/report", help="output folder (renders/report)")
    p.add_argument(
        "--repeats", type=int, default=None, help="timed runs per setting (3; --quick: 1)"
    )
    p.add_argument("--quick", action="store_true", help="fewer knobs and shorter runs (~1 min)")
    p.add_argument("--tol", type=float, default=0.01, help="relative tolerance (0.01)")
    p.add_argument(
        "--only", default=",".join(CASES), help=f"comma-separated cases ({','.join(CASES)})"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the report (see the module docstring); returns the exit status."""
    args = build_parser().parse_args(argv)
    _START[0] = time.perf_counter()
    repeats = args.repeats if args.repeats is not None else (1 if args.quick else 3)
    if repeats < 1:
        raise SystemExit("--repeats must be >= 1")
    only = [c.strip() for c in args.only.split(",") if c.strip()]
    unknown = sorted(set(only) - set(CASES))
    if unknown:
        raise SystemExit(f"--only: unknown case(s) {unknown}; valid: {', '.join(CASES)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tol = float(args.tol)
    plan = _plan(args.quick)
    data: dict[str, Any] = {
        "meta": {
            "command": "python -m taichi_dem.report " + " ".join(argv or sys.argv[1:]),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "quick": bool(args.quick),
            "repeats": repeats,
            "tolerance": tol,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}",
            "python": platform.python_version(),
            "taichi": ".".join(map(str, ti.__version__)),
        },
        "cases": {},
    }
    md: list[str] = []
    plots: dict[str, str] = {}
    try:
        if "head_on" in only:
            _log("case 1: head-on impacts")
            rows = run_head_on(plan["head_on"], repeats, tol)
            data["cases"]["head_on"] = {
                "rows": rows,
                "hertz_tc_coeff": HERTZ_TC_COEFF,
                "radius_m": R,
                "approach_speed_m_s": V_IMPACT,
            }
            plots["head_on"] = "impact_head_on.png"
            plot_case(
                out / plots["head_on"],
                "Head-on impact, r = 5 mm, 2 m/s: error against wall time (labels: dt / limit)",
                rows,
                [
                    ("t_c", "contact time, relative error"),
                    ("delta_max", "max overlap, relative error"),
                    ("restitution", "rebound speed ratio, relative error"),
                ],
                tol,
                steps_row=True,
            )
            table, text = _head_on_md(rows, tol)
            md += [
                "## 1. Head-on impact of two equal spheres",
                "",
                f"Two Table 1 particles (r = {R * 1e3:g} mm, rho = 2500 kg/m^3, E = 4.9 GPa, "
                f"nu = 0.23), approach speed {V_IMPACT:g} m/s, no tangential force, initial gap "
                "1e-6 r. References: Hertz impact theory (Johnson 1985, 11.4) "
                f"t_c = {HERTZ_TC_COEFF:.4f} (m*^2/(R* E*^2 v))^(1/5) (the exact factor; the "
                "usual 2.87 is 0.06 % high and would put a floor under the error), "
                "delta_max = (15 m* v^2/(16 E* sqrt(R*)))^(2/5), rebound speed v; with "
                "damping the target e = 0.8; linear K = 1e6 N/m: t_c = pi sqrt(m*/K), "
                "delta_max = v sqrt(m*/K). Measured one step per call (overlap zero crossings "
                "interpolated linearly, largest overlap of the step samples, rebound from the "
                "velocities after separation); the time is one `advance(steps)` call for the "
                "whole impact from a reset. float32 runs at the largest and smallest dt only "
                "(every dt is compiled anew, which dominates the report's run time).",
                "",
                table,
                "",
                f"![head-on impact]({plots['head_on']})",
                "",
                "**What this means.** " + text,
                "",
            ]
        if "oblique" in only:
            _log("case 2: oblique impacts")
            o = plan["oblique"]
            rows = run_oblique(o["plan"], o["angles"], repeats, tol)
            slide = {
                f"{a:g}": oblique_reference(a, E_DAMPED)["slides_throughout"] for a in o["angles"]
            }
            data["cases"]["oblique"] = {"rows": rows, "slides_throughout": slide}
            plots["oblique"] = "impact_oblique.png"
            plot_case(
                out / plots["oblique"],
                "Oblique impact on a floor, mu = 0.17, e = 0.8 (labels: dt / limit)",
                rows,
                [
                    ("e_n", "normal restitution vs 0.8, relative error"),
                    ("e_t", "tangential restitution, relative error"),
                    ("omega", "rebound spin, relative error"),
                ],
                tol,
                steps_row=True,
            )
            table, text = _oblique_md(rows, tol)
            md += [
                "## 2. Oblique impact on a floor with friction",
                "",
                f"A Table 1 particle (r = {R * 1e3:g} mm) hits the floor y = 0 (Table 1 wall "
                f"material) at {V_IMPACT:g} m/s, mu = {MU_PW}, Hertz contact with the dashpot "
                "for e = 0.8, tangential spring and rotation on, no gravity. Incidence angles "
                "from the wall normal; sliding throughout needs tan(theta) > 7/2 mu (1+e) = "
                f"{3.5 * MU_PW * 1.8:.3f} (theta > "
                f"{math.degrees(math.atan(3.5 * MU_PW * 1.8)):.1f} deg): "
                + ", ".join(f"{k} deg {'yes' if v else 'NO'}" for k, v in slide.items())
                + ". Reference: rigid-body Coulomb impulse e_t = 1 - mu (1+e)/tan(theta), "
                "omega' = -5/2 mu (1+e) V cos(theta)/R (omega counter-clockwise positive), "
                "with the measured e_n and with e = 0.8. The tolerance column uses e_n vs 0.8 "
                "and e_t, omega' with the measured e_n. float32 runs at the largest and smallest "
                "dt only (time budget).",
                "",
                table,
                "",
                f"![oblique impact]({plots['oblique']})",
                "",
                "**What this means.** " + text,
                "",
            ]
        if "packing" in only:
            _log("case 3: packing scene")
            pk = plan["packing"]
            lim = dt_limit(PACKING)
            settings = [
                (f"dt, {p}", "paper 2.5e-6", PAPER_PACKING_DT, p)
                if f == "paper"
                else (f"dt, {p}", f"{f:g} limit", f * lim, p)
                for p, fs in pk["dt"].items()
                for f in fs
            ]
            settings.sort(key=lambda s: (s[3] != "float64", -s[2]))
            res = run_packing(
                settings, PAPER_PACKING_DT / 10, repeats, tol, pk["end_time"], pk["sens"]
            )
            data["cases"]["packing"] = res
            plots["packing"] = "packing.png"
            floors = {k: v for k, v in res["sensitivity_floor"].items() if v}
            plot_case(
                out / plots["packing"],
                "Packing scene against float64 at dt = 2.5e-7 s (labels: dt setting)",
                res["rows"],
                [
                    ("bed_height_m", "bed height, relative error"),
                    ("packing_fraction", "packing fraction, relative error"),
                    ("mean_coordination", "mean coordination, relative error"),
                ],
                tol,
                floors,
            )
            table, text = _packing_md(res, tol)
            md += [
                "## 3. Packing scene",
                "",
                f"configs/packing.yaml ({res['particles']} particles, pour to t = "
                f"{res['end_time']:g} s, stability limit {res['dt_limit']:.4g} s) against "
                f"float64 at dt = {res['reference']['dt']:g} s (a tenth of the paper's "
                "2.5e-6 s). Metrics of `taichi_dem.runner._bed_metrics` at the end: bed height, "
                "area packing fraction, mean coordination (all particles) and mean coordination "
                "of the particles in contact. Errors are relative to the reference.",
                "",
                table,
                "",
                f"![packing]({plots['packing']})",
                "",
                "**What this means.** " + text,
                "",
            ]
        if "toner" in only:
            _log("case 4: toner scene")
            tp = plan["toner"]
            lim = dt_limit(TONER)
            extra = []
            if tp["end_time"]:
                extra = [
                    "forces.electrostatic.periods=null",
                    f"simulation.end_time={tp['end_time']!r}",
                ]
            tsettings = []
            for p, fs in tp["dt"].items():
                dts = sorted(
                    (PAPER_TONER_DT if f == "paper" else f * lim for f in fs), reverse=True
                )
                for d in dts:
                    lab = "paper 1e-8" if d == PAPER_TONER_DT else f"{d / lim:.2g} limit"
                    tsettings.append((f"dt, {p}", lab, [f"simulation.dt={d!r}"], p))
            for m, terms in tp["n_terms"].items():
                for n in terms:
                    if m == "recurrence" and n == 50 and "paper" in tp["dt"].get("float64", ()):
                        continue  # the paper's setting, already in the dt line
                    tsettings.append(
                        (
                            f"n_terms, {m}, float64",
                            str(n),
                            [
                                f"forces.electrostatic.n_terms={n}",
                                f"forces.electrostatic.method={m}",
                            ],
                            "float64",
                        )
                    )
            ref_ov = [f"simulation.dt={PAPER_TONER_DT / 10!r}", "forces.electrostatic.n_terms=200"]
            res = run_toner(tsettings, ref_ov, repeats, tol, extra)
            _share_paper_row(res["rows"])
            data["cases"]["toner"] = res
            plots["toner"] = "toner.png"
            plot_case(
                out / plots["toner"],
                "Toner scene against float64, dt = 1e-9 s, 200 terms (labels: setting)",
                res["rows"],
                [
                    ("max_dx_over_h", "max |x_land - x_ref| / h"),
                    ("mean_dx_over_h", "mean |x_land - x_ref| / h"),
                    ("max_rel_dt_land", "max |t_land - t_ref| / t_ref"),
                ],
                tol,
            )
            table, text = _toner_md(res, tol)
            md += [
                "## 4. Toner scene",
                "",
                f"configs/toner.yaml (45 toner, to t = {res['end_time_s'] * 1e6:g} us, stability "
                f"limit {res['dt_limit']:.4g} s) against float64, dt = 1e-9 s, 200 terms "
                "(recurrence). Per toner: the first landing on the OPC (time and x of "
                "`sim.first_wall_contact()`, x compared as the periodic minimum image) over "
                "the toner that landed in both runs; developed = on the OPC in the image area "
                "at the end (`taichi_dem.toner.development_summary`); a fate is developed, fog, "
                "on the roll, in flight or lost. The n_terms lines run at the paper's dt "
                "(1e-8 s) in float64; the paper's setting (50 terms, recurrence) is one run "
                "shown in both lines. Direct evaluation is run up to 50 terms (at 100 terms one "
                "run takes ~10 s; case 5 times the field func alone).",
                "",
                table,
                "",
                f"![toner]({plots['toner']})",
                "",
                "**What this means.** " + text,
                "",
            ]
        if "field" in only:
            _log("case 5: development field")
            fp = plan["field"]
            res = run_field(
                fp["n_terms"],
                fp["methods"],
                fp["precisions"],
                fp["nx"],
                fp["ny"],
                repeats,
                fp["launches"],
                tol,
            )
            data["cases"]["field"] = res
            plots["field"] = "field.png"
            plot_case(
                out / plots["field"],
                "Field of Eq. 38 against the converged sum (labels: n_terms)",
                res["rows"],
                [
                    ("max_rel", "max |E - E_ref| / max |E_ref|"),
                    ("mean_rel", "mean |E - E_ref| / mean |E_ref|"),
                ],
                tol,
                xlabel="wall time per launch, s (median, bars min-max)",
            )
            table, text = _field_md(res, tol)
            md += [
                "## 5. Development field alone",
                "",
                f"The Taichi field func (Eq. 38, `make_taichi_field`) on a {fp['nx']} x "
                f"{fp['ny']} grid over one period, V_dev = {res['v_dev_V']:g} V, against the "
                "float64 numpy sum with, per height, every term until exp(-alpha_n y) < 1e-17 "
                "(`converged_field`). The truncation column is the float64 numpy sum with the "
                "same number of terms: the part of the error no precision or method can remove.",
                "",
                table,
                "",
                f"![field]({plots['field']})",
                "",
                "**What this means.** " + text,
                "",
            ]
    except Exception as exc:  # write what was measured before failing, then re-raise
        _log(f"failed: {type(exc).__name__}: {exc}")
        md += [f"**The report stopped early: {type(exc).__name__}: {exc}**", ""]
        data["error"] = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        init_taichi("cpu", "float64")
        total = time.perf_counter() - _START[0]
        data["total_runtime_s"] = total
        meta = data["meta"]
        head = [
            "# Speed against error",
            "",
            f"`{meta['command'].strip()}` on {meta['machine']}, Python {meta['python']}, "
            f"Taichi {meta['taichi']}, {meta['date']}; {'quick' if args.quick else 'full'} "
            f"set, {repeats} timed run(s) per setting, tolerance {_pct(tol)}; total runtime "
            f"{total:.0f} s.",
            "",
            "Wall time is the stepping only: the median of the timed runs with (min-max). "
            "Impacts: one Simulation per setting, compiled by the step-by-step measurement "
            "run, reset to its initial state with `set_state` (exact once the bodies are apart) "
            "and timed as one `advance(steps)` call for the whole impact. Scenes: one "
            "Simulation per setting (built in a freshly reset Taichi runtime, so that a rerun "
            "of the report loads its kernels from Taichi's offline cache); every Taichi field "
            "of its engine is copied before the first step and restored before each timed run, "
            "which must reproduce the first run bit for bit (checked); `advance(1)` first "
            "(the first run compiles there; not timed), then the remaining steps in one "
            "`advance` call. Field: the kernel's first "
            "launch compiles, then launches are timed. dt fractions are of the scene's "
            "contact stability limit `sim.limit.dt_limit`. Other processes share this machine, "
            "so the timings are noisy.",
            "",
        ]
        (out / "report.md").write_text("\n".join(head + md))
        (out / "report.json").write_text(json.dumps(_clean(data), indent=1, allow_nan=False))
        _log(f"written {out / 'report.md'}, report.json and {len(plots)} plot(s); {total:.0f} s")
    return 0


def _clean(o: Any) -> Any:
    """JSON-ready copy: numpy to Python, NaN and inf to null."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    if isinstance(o, np.generic):
        return _clean(o.item())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, Path):
        return str(o)
    return o


if __name__ == "__main__":
    sys.exit(main())
