"""Benchmark tables of the paper's scenes, of compiling, and of the development field kernel.

- :func:`cli_table`: the packing and toner scenes end to end through the command line
  (``python -m taichi_dem SCENE --out DIR``), split as ``summary.json`` reports it;
- :func:`api_table`: the same scenes stepped through the API (no output);
- :func:`compile_table`: the first and a second Simulation in fresh processes
  (``compile_probe.py``), with Taichi's offline cache warm and off;
- :func:`field_table`: the 50-term field of Eqs. 32-38 at random points in the gap, direct and
  recurrence evaluation, ns per particle per step and their difference.
"""

import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import taichi as ti
from bench_table import Table, rate, spread, values_spread

from taichi_dem import Simulation
from taichi_dem.electrostatics import FieldParams, Waveform, _field_coefficients
from taichi_dem.field_kernels import field_points_kernel
from taichi_dem.runtime import init_taichi
from taichi_dem.timing import Timing, repeat

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
SCENES = ("packing", "toner")
SPLIT = ("startup", "setup", "compile", "stepping", "output", "total")
#: the issue's end-to-end targets (s): packing at most LAMMPS's 2.74 s on this machine (quoted
#: from issue 9, not measured here), toner under 2 s warm
TARGET_S = {"packing": 2.74, "toner": 2.0}


def _env(**extra: str) -> dict[str, str]:
    """This environment with the repository first on PYTHONPATH (its taichi_dem is imported)."""
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{path}" if path else str(ROOT), **extra}


def _cli_run(scene: str, out: Path) -> tuple[dict[str, Any], float]:
    """One run of the command line; (summary.json, wall seconds of the whole process)."""
    cmd = [sys.executable, "-m", "taichi_dem", str(ROOT / "configs" / f"{scene}.yaml")]
    cmd += ["--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-800:]}")
    summary = json.loads((out / "summary.json").read_text())
    shutil.rmtree(out)
    return summary, wall


def cli_table(repeats: int) -> Table:
    """(a) End to end through the CLI, one warm-up run first (warms Taichi's offline cache)."""
    t = Table(
        "cli",
        "Scenes end to end through the command line (default outputs, warm offline cache)",
        ["scene", "particles", "steps", *[f"{k} s" for k in SPLIT], "process s",
         "target s", "process / target", "stepping particle-steps/s (M)"],
    ).start()  # fmt: skip
    tmp = Path(tempfile.mkdtemp(prefix="tdem_bench_"))
    try:
        for scene in SCENES:
            _cli_run(scene, tmp / "warm")
            runs = [_cli_run(scene, tmp / f"run{k}") for k in range(repeats)]
            s0 = runs[0][0]
            split = {k: Timing.of([r[0]["wall_time_s"][k] for r in runs]) for k in SPLIT}
            proc = Timing.of([r[1] for r in runs])
            steps = s0["steps"]
            t.add(
                [scene, s0["particles"], f"{steps:,}", *[spread(split[k]) for k in SPLIT],
                 spread(proc), f"{TARGET_S[scene]:g}", f"{proc.median_s / TARGET_S[scene]:.2f}",
                 rate(s0["particles"] * (steps - 1), split["stepping"])],
                {"scene": scene, "particles": s0["particles"], "steps": steps,
                 "mode": s0["mode"], "precision": s0["precision"],
                 "wall_time_s": {k: split[k].as_dict() for k in SPLIT},
                 "process_s": proc.as_dict(),
                 "summary_particle_steps_per_s": [r[0]["particle_steps_per_s"] for r in runs],
                 "neighbour_rebuilds": [r[0]["neighbour_rebuilds"] for r in runs]},
            )  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    t.note(
        "Each cell: median (min-max) of the runs, from each run's `summary.json` (`startup`: "
        "the CLI before the Simulation, `setup`: building it, `compile`: the first step, "
        "`output`: frames, video, time series, state files; `total` = startup + setup + the "
        "run). `process s`: the whole `python -m taichi_dem ... --quiet` process (interpreter "
        "start and exit included). One untimed run of each scene comes first (offline cache "
        "warm); threads: Taichi's default (all cores). `target s`: the issue's targets, "
        "packing at most LAMMPS's 2.74 s (the issue's figure for LAMMPS on this machine, "
        "quoted, not remeasured), toner under 2 s warm; `process / target` compares the "
        "median process time."
    )
    return t


def _api_row(t: Table, scene: str, repeats: int) -> None:
    init_taichi("cpu", "float64", None)
    sim = Simulation(ROOT / "configs" / f"{scene}.yaml")
    setup = sim.setup_seconds
    t0 = time.perf_counter()
    sim.advance(1)
    compile_s = time.perf_counter() - t0
    start = sim.save_state()
    steps = sim.scene.simulation.n_steps - 1
    seen: list[tuple[int, float]] = []

    def record() -> None:
        seen.append((sim.rebuilds - start["rebuilds"], sim.diagnostics()["contacts"] / sim.n))

    tm = repeat(
        lambda: sim.advance(steps), repeats, setup=lambda: sim.load_state(start), after=record
    )
    reb = sorted({r for r, _ in seen})
    t.add(
        [scene, sim.n, sim.mode, f"{steps:,}", f"{setup:.2f}", f"{compile_s:.2f}",
         spread(tm), rate(sim.n * steps, tm), f"{seen[0][1]:.3f}", "/".join(map(str, reb))],
        {"scene": scene, "particles": sim.n, "mode": sim.mode, "steps": steps,
         "setup_s": setup, "compile_s": compile_s, "stepping": tm.as_dict(),
         "rebuilds": [r for r, _ in seen], "contacts_per_particle": [c for _, c in seen]},
    )  # fmt: skip


def api_table(repeats: int) -> Table:
    """(a) Stepping only: the whole scene after its first step, through Simulation.advance."""
    t = Table(
        "api",
        "Scenes stepped through the API (no output, warm offline cache)",
        ["scene", "particles", "layout", "steps", "setup s", "compile s", "stepping s",
         "particle-steps/s (M)", "contacts/particle (end)", "rebuilds"],
    ).start()  # fmt: skip
    for scene in SCENES:
        _api_row(t, scene, repeats)
    t.note(
        "`steps`: the scene's steps after the first (which compiles, `compile s`); each "
        "repeat restarts from the state after that first step and runs them in one "
        "`advance` call. `rebuilds`: neighbour-table builds in the timed steps (the scenes "
        "start from scattered particles, so they move and rebuild). Threads: Taichi's default."
    )
    return t


def _probe(case: str, cold: bool) -> dict[str, Any]:
    env = _env(TI_OFFLINE_CACHE="0") if cold else _env()
    cmd = [sys.executable, str(HERE / "compile_probe.py"), case]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-800:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compile_table(repeats: int, cases: tuple[str, ...], cold: bool) -> Table:
    """(c) First against second Simulation of the same structure, each in a fresh process."""
    cols = ["case", "offline cache", "import s", "1st construct s", "1st compile s",
            "2nd (other dt or voltage) construct s", "2nd compile s",
            "after clear_cache(): construct s",
            "compile s"]  # fmt: skip
    t = Table("compile", "First and second Simulation: setup and compile", cols).start()
    keys = ("import_s", "first_construct_s", "first_compile_s", "second_construct_s",
            "second_compile_s", "cleared_construct_s", "cleared_compile_s")  # fmt: skip
    for case in cases:
        for off in (False, True) if cold else (False,):
            if not off:
                _probe(case, False)  # warm the offline cache
            runs = [_probe(case, off) for _ in range(repeats)]
            cells = [values_spread([r[k] for r in runs], "{:.3f}") for k in keys]
            label = f"{case} ({runs[0]['particles']:,} particles, {runs[0]['mode']})"
            t.add(
                [label, "off (TI_OFFLINE_CACHE=0)" if off else "warm", *cells],
                {"case": case, "offline_cache": not off, "runs": runs},
            )
    t.note(
        "Fresh process per sample (`benchmarks/compile_probe.py`), median (min-max) of the "
        "samples. `construct`: `Simulation(...)` (scene, particles, model, arrays; the first "
        "one also starts Taichi); `compile`: its first `advance(1)`. The second Simulation of "
        "the same scene with another runtime value (`compile_probe.SECOND`: packing and bed "
        "dt 2e-6 s, toner v_high 1000 V) reuses the compiled engine; after "
        "`taichi_dem.engine.clear_cache()` "
        "the kernels are built again (from the offline cache when it is on)."
    )
    return t


def _time_field(args: tuple, rec: bool, launches: int, repeats: int) -> Timing:
    """Seconds of batches of launches of field_points_kernel (after one that compiles)."""
    field_points_kernel(*args, rec)
    ti.sync()

    def batch() -> None:
        for _ in range(launches):
            field_points_kernel(*args, rec)

    return repeat(batch, repeats, sync=ti.sync)


def field_table(repeats: int, npts: int, launches: int, threads: tuple[int, ...]) -> Table:
    """(d) The development field kernel: ns per particle per step, direct and recurrence."""
    p, w = FieldParams(), Waveform()
    v_dev = w.v_high_V
    rng = np.random.default_rng(0)
    xs = rng.uniform(-p.half_period_m, p.half_period_m, npts)
    ys = rng.uniform(2.5e-6, p.gap_m - 2.5e-6, npts)  # toner centres: r >= 2.5 um
    t = Table(
        "field",
        f"Development field kernel ({p.n_terms} terms, Eqs. 32-38)",
        ["method", "precision", "threads", "ns per particle per step",
         "max abs difference to direct (same precision), V/m",
         "max abs difference to direct float64 / max abs E"],
    ).start()  # fmt: skip
    ref: np.ndarray | None = None
    emax = math.nan
    for prec in ("float64", "float32"):
        real = np.float32 if prec == "float32" else np.float64
        for th in threads:
            init_taichi("cpu", prec, th)
            tr = ti.f32 if prec == "float32" else ti.f64
            ax, ay = ti.ndarray(tr, npts), ti.ndarray(tr, npts)
            ax.from_numpy(xs.astype(real))
            ay.from_numpy(ys.astype(real))
            coeff = ti.ndarray(tr, p.n_terms)
            coeff.from_numpy(_field_coefficients(p).astype(real))
            out = ti.ndarray(tr, (npts, 2))
            args = (ax, ay, out, coeff, int(p.n_terms), math.pi / p.half_period_m,
                    float(p.gap_m), float(p.a0_V), float(v_dev))  # fmt: skip
            res = {}
            for method in ("direct", "recurrence"):
                rec = method == "recurrence"
                tm = _time_field(args, rec, launches, repeats).per(launches * npts)
                res[method] = (tm, out.to_numpy().astype(np.float64))
            if ref is None:
                ref = res["direct"][1]
                emax = float(np.hypot(ref[:, 0], ref[:, 1]).max())
            for method, (tm, e) in res.items():
                same = np.abs(e - res["direct"][1]).max()
                to64 = np.abs(e - ref).max() / emax
                t.add(
                    [method, prec, th, spread(tm, 1e9, 0),
                     "0" if method == "direct" else f"{same:.3g}", f"{to64:.2g}"],
                    {"method": method, "precision": prec, "threads": th,
                     "s_per_point": tm.as_dict(), "max_abs_diff_same_precision_V_per_m": same,
                     "max_abs_diff_to_f64_direct_over_max_E": to64},
                )  # fmt: skip
    e_rms = float(np.sqrt((ref**2).sum(1).mean())) if ref is not None else math.nan
    t.note(
        f"{npts:,} random points, x in [-L, L), y in [2.5 um, h - 2.5 um] (L = h = "
        f"{p.gap_m * 1e6:.0f} um, V_ch = {p.v_charge_V:g} V, V_dev = {v_dev:g} V); measured "
        f"field there: max |E| = {emax:.3g} V/m, rms |E| = {e_rms:.3g} V/m (float64 direct). "
        f"Median (min-max) of {repeats} batches of {launches} launches; one launch evaluates "
        "every point once (one particle-step of the field force)."
    )
    t.run.update({"max_abs_E_V_per_m": emax, "rms_E_V_per_m": e_rms, "points": npts})
    return t
