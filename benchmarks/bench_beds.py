"""Benchmark tables of settled beds: ours per layout, thread count and precision, and LAMMPS on
the same beds (``benchmarks/lammps/run_lammps.py``) with the ratio of the two per core.

Every bed row loads the cached settled bed (:mod:`make_beds`, made on first use), takes one
step (the compile, timed apart), runs an untimed warm-up, then times ``repeats`` windows, each
starting from the settled bed exactly (``load_state``): particle-steps per second, the contacts
per particle at the end of the window (pairs + walls over N, ``diagnostics()``), the neighbour
rebuilds inside it and the kinetic over the potential energy at its end.
"""

from __future__ import annotations

import gc
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from bench_table import Table, rate, sci, spread
from make_beds import KE_FRACTION, cached_bed, ke_fraction, load_bed
from traffic import bytes_per_particle_step, ceiling

from taichi_dem import Simulation
from taichi_dem.timing import repeat

HERE = Path(__file__).resolve().parent
#: (layout, threads) of every bed row
CONFIGS = (("fused", 1), ("parallel", 1), ("parallel", 2))
LAMMPS_STYLES = ("gran/hertz/history", "granular")


def ndarray_bytes(a: Any) -> int:
    """Bytes of a Taichi ndarray from its shape and element type."""
    count = int(np.prod(a.shape)) if a.shape else 1
    comps = getattr(a, "n", 1) * getattr(a, "m", 1) if hasattr(a, "n") else 1
    wide = str(a.dtype) in ("f64", "i64", "u64")
    return count * comps * (8 if wide else 4)


def state_bytes(sim: Simulation) -> dict[str, int]:
    """Bytes of the State, Model and Scratch arrays of a simulation."""
    return {
        "state": sum(ndarray_bytes(a) for a in sim.st.arrays.values()),
        "model": sum(ndarray_bytes(a) for a in sim.model.dev.values()),
        "scratch": sum(ndarray_bytes(a) for a in sim.scratch.arrays.values()),
    }


def window_steps(n: int, target: float) -> int:
    """Steps of a timed window of about target particle-steps (at least 20)."""
    return max(20, int(round(target / n)))


def bed_row(
    n: int,
    precision: str,
    mode: str,
    threads: int,
    repeats: int,
    target: float,
    cache: Path,
    arch: str = "cpu",
) -> dict[str, Any]:
    """Time one configuration on the cached bed (on arch: 'cpu', 'cuda', ...); returns the
    row's data."""
    t0 = time.perf_counter()
    sim = load_bed(n, precision, mode, threads, cache, arch=arch)
    load_s = time.perf_counter() - t0
    start = sim.save_state()
    t0 = time.perf_counter()
    sim.advance(1)
    first_s = time.perf_counter() - t0
    steps = window_steps(n, target)
    sim.load_state(start)
    sim.advance(max(1, steps // 5))  # warm-up, untimed
    seen: list[dict[str, float]] = []

    def after() -> None:
        d = sim.diagnostics()
        seen.append(
            {
                "rebuilds": sim.rebuilds - start["rebuilds"],
                "growths": sim.growths - start["growths"],
                "contacts_per_particle": d["contacts"] / n,
                "coordination": (2 * d["pair_contacts"] + d["wall_contacts"]) / n,
                "ke_over_pe": ke_fraction(sim),
            }
        )

    tm = repeat(
        lambda: sim.advance(steps), repeats, setup=lambda: sim.load_state(start), after=after
    )
    out = {
        "particles": n,
        "precision": precision,
        "mode": sim.mode,
        "threads": threads,
        "steps": steps,
        "stepping": tm.as_dict(),
        "rate_median": n * steps / tm.median_s,
        "load_s": load_s,
        "setup_s": sim.setup_seconds,
        "first_step_s": first_s,
        "windows": seen,
        "bytes": state_bytes(sim),
        "traffic": bytes_per_particle_step(sim),
        "capacity": dict(vars(sim.st.capacity)),
    }
    out["_timing"] = tm
    return out


def bed_table(
    sizes: list[int],
    precisions: list[str],
    repeats: int,
    target: float,
    cache: Path,
    copy_gbs: float,
    make: bool = True,
) -> tuple[Table, Table, Table]:
    """(b) Settled beds: every size x precision x (layout, threads); with the thread-scaling
    and the float32 tables drawn from the same rows."""
    t = Table(
        "beds",
        "Settled beds (Table 1 materials, Hertz, friction, rotation; at rest)",
        ["particles", "precision", "layout", "threads", "steps", "particle-steps/s (M)",
         "ns per particle-step", "contacts/particle", "Z", "rebuilds", "KE/PE end",
         "traffic B/particle-step", "of copy ceiling", "load s", "setup s",
         "first step (compile) s"],
    ).start()  # fmt: skip
    beds = []
    for prec in precisions:
        for n in sizes:
            info = cached_bed(n, prec, cache, make)
            beds.append({k: v for k, v in info.items() if k != "history"})
    results: dict[tuple[int, str, str, int], dict[str, Any]] = {}
    for prec in precisions:  # runtime (precision, threads) outermost: fewer Taichi restarts
        for mode, threads in sorted(CONFIGS, key=lambda c: c[1]):
            for n in sizes:
                info = next(b for b in beds if b["particles"] == n and b["precision"] == prec)
                key = (n, prec, mode, threads)
                if "error" in info:
                    results[key] = {"particles": n, "precision": prec, "mode": mode,
                                    "threads": threads, "error": info["error"]}  # fmt: skip
                    t.add(_error_cells(key, info["error"], len(t.columns)))
                    continue
                r = bed_row(n, prec, mode, threads, repeats, target, cache)
                gc.collect()  # free the bed's arrays before the next one
                results[key] = r
                t.add(_bed_cells(r, copy_gbs), {})
    # the final table in size, precision, layout order
    t.rows, t.data = [], []
    order = sorted(results, key=lambda k: (k[0], precisions.index(k[1]), CONFIGS.index(k[2:])))
    for key in order:
        r = results[key]
        if "error" in r:
            t.rows.append(_error_cells(key, r["error"], len(t.columns)))
            t.data.append(r)
            continue
        t.rows.append(_bed_cells(r, copy_gbs))
        t.data.append({k: v for k, v in r.items() if k != "_timing"})
    t.run["beds"] = beds
    bed_notes(t, copy_gbs)
    return t, scaling_table(results, sizes, precisions), float32_table(results, beds, sizes)


def _error_cells(key: tuple[int, str, str, int], error: str, ncols: int) -> list[str]:
    return [f"{key[0]:,}", key[1], key[2], str(key[3]), *["-"] * (ncols - 5), error[:80]]


def _bed_cells(r: dict[str, Any], copy_gbs: float) -> list[str]:
    tm = r["_timing"]
    n, w = r["particles"], r["windows"]
    tb = r["traffic"]["total"]
    reb = sorted({x["rebuilds"] for x in w})
    return [
        f"{n:,}", r["precision"], r["mode"], str(r["threads"]), str(r["steps"]),
        rate(n * r["steps"], tm), spread(tm, 1e9 / (n * r["steps"]), 1),
        _span([x["contacts_per_particle"] for x in w]), _span([x["coordination"] for x in w]),
        "/".join(map(str, reb)), sci(max(x["ke_over_pe"] for x in w)),
        f"{tb:.0f}", f"{r['rate_median'] / ceiling(tb, copy_gbs):.0%}",
        f"{r['load_s']:.2f}", f"{r['setup_s']:.2f}", f"{r['first_step_s']:.2f}",
    ]  # fmt: skip


def _span(values: list[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.3f}" if f"{lo:.3f}" == f"{hi:.3f}" else f"{lo:.3f}-{hi:.3f}"


def bed_notes(t: Table, copy_gbs: float) -> None:
    """Notes under the bed table: how the beds were made, what the columns mean."""
    beds = t.run.get("beds", [])
    lines = []
    for b in beds:
        if "error" in b:
            lines.append(f"{b['particles']:,} {b['precision']}: {b['error']}")
            continue
        z = (2 * b["pair_contacts"] + b["wall_contacts"]) / b["particles"]
        lines.append(
            f"{b['particles']:,} {b['precision']}: KE/PE {b['ke_over_pe']:.1e}"
            f"{'' if b['reached'] else ' (target NOT reached)'}, contacts/particle "
            f"{b['contacts_per_particle']:.3f} (Z {z:.3f}), largest overlap "
            f"{b['max_overlap_ratio']:.4f} of the smaller radius, {b['width_m']:.2f} m wide, "
            f"{b['height_m']:.2f} m tall, {b['total_steps']:,} steps in all, made in "
            f"{b['settle_seconds']:.0f} s; {b['how']}"
        )
    t.note(
        f"Beds (`benchmarks/make_beds.py`, cached in `~/.cache/taichi_dem/beds` or "
        f"`$TDEM_BED_CACHE`): settled until the kinetic energy (translation + rotation) is "
        f"below {KE_FRACTION:g} of the potential energy sum m g y at two checks in a row (or a "
        "step limit). As made:\n\n" + "\n".join(f"- {x}" for x in lines)
    )
    rows = [r for r in t.data if "traffic" in r]
    tr = ""
    if rows:
        r = max(rows, key=lambda x: (x["particles"], x["precision"] == "float64"))
        x = r["traffic"]
        tr = (
            f" At {r['particles']:,} {r['precision']}: {x['pair_loop']:.0f} B in the pair "
            f"loop ({x['listed_pairs_per_particle']:.2f} listed pairs per particle, "
            f"{x['bytes_per_listed_slot']:.0f} B each) + {x['integration_loop']:.0f} B in "
            f"the integration loop; ceiling {ceiling(x['total'], copy_gbs) / 1e6:.0f} M "
            "particle-steps/s per thread."
        )
    t.note(
        "Each row: one step first (`first step (compile) s`: the compile of the structure, "
        "near zero when this process already compiled it for an earlier row), an untimed "
        "warm-up of a fifth of the window, then the repeats, each from the settled bed "
        "exactly; median (min-max). `contacts/particle`: (pair contacts + wall contacts) / N, "
        "each contact counted once; `Z`: the coordination number (2 pair contacts + wall "
        "contacts) / N, the mean number of contacts a particle takes part in (what the "
        "packing scene's `mean_coordination` reports); both at the end of each window. "
        "`rebuilds`: neighbour-table builds inside the window; `KE/PE end`: the largest "
        "over the windows; `load s`: reading the checkpoint, building the Simulation and "
        "loading the state; `setup s`: building the Simulation (part of load). `traffic`: "
        "the bytes a step must stream per particle, estimated from the arrays the pair and "
        "integration loops read and write (`benchmarks/traffic.py`: every array once per "
        "loop, partners in cache, rebuilds left out), and `of copy ceiling`: the row's rate "
        "over the rate at which that traffic would fill this machine's measured one-thread "
        f"numpy copy (best of 10: {copy_gbs:.1f} GB/s copied = {2 * copy_gbs:.1f} GB/s read "
        "+ written; for 2 threads still against one thread's bandwidth)." + tr
    )


def scaling_table(
    results: dict[tuple[int, str, str, int], dict[str, Any]], sizes: list[int], precs: list[str]
) -> Table:
    """Two threads against one: the parallel layout's ratio and against the fused layout."""
    t = Table(
        "scaling",
        "Threads: the parallel layout on 2 threads against 1 (same rows as above)",
        ["particles", "precision", "fused 1 thread (M/s)", "parallel 1 thread (M/s)",
         "parallel 2 threads (M/s)", "parallel 2 / parallel 1", "parallel 2 / fused 1",
         "target"],
        live=False,
    )  # fmt: skip
    for n in sizes:
        for prec in precs:
            rates = [results.get((n, prec, m, k), {}).get("rate_median") for m, k in CONFIGS]
            f1, p1, p2 = rates
            t.add(
                [f"{n:,}", prec, *[f"{x / 1e6:.3g}" if x else "-" for x in rates],
                 q(p2, p1), q(p2, f1), ">= 1.8 (1e5, 1e6)" if n >= 100_000 else ""],
                {"particles": n, "precision": prec, "fused_1": f1, "parallel_1": p1,
                 "parallel_2": p2},
            )  # fmt: skip
    t.note(
        "Ratios of the median particle-steps/s of the bed table. The issue's target: 2 "
        "threads at least 1.8 x one thread at 1e5 and 1e6 particles."
    )
    return t


def float32_table(
    results: dict[tuple[int, str, str, int], dict[str, Any]],
    beds: list[dict[str, Any]],
    sizes: list[int],
) -> Table:
    """float32 against float64 on the same bed: contacts kept, overlap, speed."""
    t = Table(
        "float32",
        "float32 against float64 on the same bed (local lattice frames)",
        ["particles", "Z float64 bed", "Z float32 bed", "change", "largest overlap / r "
         "float64", "float32", "KE/PE float32 bed", "fused 1 thread float32 / float64",
         "parallel 2 threads float32 / float64"],
        live=False,
    )  # fmt: skip
    info = {(b["particles"], b.get("precision")): b for b in beds}
    for n in sizes:
        b64, b32 = info.get((n, "float64")), info.get((n, "float32"))
        if not b64 or not b32 or "error" in b64 or "error" in b32:
            continue

        def z(b: dict[str, Any]) -> float:
            return (2 * b["pair_contacts"] + b["wall_contacts"]) / b["particles"]

        sp = [
            q(
                results.get((n, "float32", m, k), {}).get("rate_median"),
                results.get((n, "float64", m, k), {}).get("rate_median"),
            )
            for m, k in (("fused", 1), ("parallel", 2))
        ]
        t.add(
            [f"{n:,}", f"{z(b64):.3f}", f"{z(b32):.3f}", f"{z(b32) / z(b64) - 1:+.2%}",
             f"{b64['max_overlap_ratio']:.4f}", f"{b32['max_overlap_ratio']:.4f}",
             f"{b32['ke_over_pe']:.1e}{'' if b32['reached'] else ' (NOT settled)'}", *sp],
            {"particles": n, "z64": z(b64), "z32": z(b32),
             "overlap64": b64["max_overlap_ratio"], "overlap32": b32["max_overlap_ratio"],
             "ke_over_pe32": b32["ke_over_pe"], "reached32": b32["reached"]},
        )  # fmt: skip
    t.note(
        "The float32 bed is the float64 bed loaded into float32 (positions split into a "
        "lattice point and a float32 offset) and settled again in float32 (make_beds.py); "
        "`Z`: coordination (2 pairs + walls) / N of each bed as made. Speed ratios: median "
        "particle-steps/s of the bed table."
    )
    return t


def find_lmp(given: str | None) -> str | None:
    """The LAMMPS executable: given, lmp on PATH, or ~/venv-lammps/bin/lmp; None if none."""
    for c in (given, shutil.which("lmp"), str(Path.home() / "venv-lammps/bin/lmp")):
        if c and Path(c).exists():
            return c
    return None


def lammps_steps(n: int, target: float) -> dict[str, int]:
    """Timed window (about target particle-steps, at least 20 steps), warm-up and diagnostic
    run (a fifth of the window each, at least 20) of LAMMPS on a bed of n particles."""
    steps = max(20, int(round(target / n)))
    return {"steps": steps, "warmup": max(20, steps // 5), "diag": max(20, steps // 5)}


def run_lammps(
    file: str, repeats: int, lmp: str, steps: dict[str, int], extra: Sequence[str] = ()
) -> dict[str, Any]:
    """benchmarks/lammps/run_lammps.py on one bed file with the step counts of
    :func:`lammps_steps` and extra options (``--styles``, ``--ranks``, ``--workdir``); its
    JSON document."""
    tmp = Path(tempfile.mkdtemp(prefix="tdem_lammps_"))
    out = tmp / "lammps.json"
    cmd = [sys.executable, str(HERE / "lammps" / "run_lammps.py"), file,
           "--repeats", str(repeats), "--json", str(out), "--lmp", lmp]  # fmt: skip
    for k, v in steps.items():
        cmd += [f"--{k}", str(v)]
    cmd += list(extra)
    print(f"\n(running LAMMPS: {' '.join(cmd)})", flush=True)
    try:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"run_lammps.py exited {proc.returncode}: {proc.stdout[-800:]}")
        return json.loads(out.read_text())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def lammps_tables(
    beds: list[dict[str, Any]],
    repeats: int,
    lmp: str,
    ours: list[dict[str, Any]],
    target: float,
    same_run: bool = True,
) -> tuple[Table, Table]:
    """(e) LAMMPS on the float64 beds (1 and 2 ranks, both pair styles) and the ratio table
    against our float64 rows of the same beds. target: particle-steps of a timed window."""
    with_file = [b for b in beds if b.get("lammps_bed")]
    parts = [
        run_lammps(b["lammps_bed"], repeats, lmp, lammps_steps(b["particles"], target))
        for b in with_file
    ]
    doc = {**parts[0], "beds": [x for p in parts for x in p["beds"]]}
    version = doc["beds"][0]["lammps_version"]
    t = Table(
        "lammps",
        f"LAMMPS ({version}) on the same beds",
        ["particles", "pair style", "ranks", "steps", "particle-steps/s (M)", "vs 1 rank",
         "contacts/particle (bed as loaded)", "Z", "neighbour builds", "KE/sum(m g r) end",
         "CPU use %"],
    ).start()  # fmt: skip
    lrows = [r for b in doc["beds"] for r in b["rows"]]
    for r in lrows:
        base = next(
            b for b in lrows
            if b["particles"] == r["particles"] and b["style"] == r["style"] and b["ranks"] == 1
        )  # fmt: skip
        use = [c for c in r["cpu_use_pct"] if c is not None]
        t.add(
            [f"{r['particles']:,}", r["style"], r["ranks"], r["steps"],
             f"{r['rate_median'] / 1e6:.3g} ({r['rate_min'] / 1e6:.3g}-{r['rate_max'] / 1e6:.3g})",
             f"{r['rate_median'] / base['rate_median']:.2f}",
             f"{r['contacts_per_particle']:.3f} ({r['bed_contacts_per_particle']:.3f})",
             f"{2 * r['pair_contacts_per_particle'] + r['wall_contacts_per_particle']:.3f}",
             "/".join(map(str, sorted(set(r["neigh_builds"])))), f"{r['ke_ratio_end']:.1e}",
             f"{min(use):.0f}-{max(use):.0f}" if use else "-"],
            {k: v for k, v in r.items() if k != "params"},
        )  # fmt: skip
    t.note(
        "`benchmarks/lammps/run_lammps.py` in this invocation on the float64 beds above (same "
        "positions, exported by make_beds.py; LAMMPS starts them at rest without tangential "
        "history): warm-up, then the timed window's own 'Loop time' (setup excluded; about "
        f"{target:.0e} particle-steps, at least 20 steps, as our windows), "
        f"{repeats} repeats interleaved, median (min-max); one OpenMP thread per MPI rank. "
        "Mapping of the contact law and the bed format: benchmarks/lammps/README.md."
    )
    r = Table(
        "ratio",
        "Ours against LAMMPS per core (same bed, float64, "
        + ("same invocation)" if same_run else "our rows from an EARLIER bench.json)"),
        ["particles", "LAMMPS pair style", "ours fused 1 thread / LAMMPS 1 rank",
         "ours parallel 1 thread / LAMMPS 1 rank",
         "ours parallel 2 threads / LAMMPS 2 ranks (per thread / per core)",
         "ours best on 2 cores / LAMMPS 2 ranks"],
    ).start()  # fmt: skip
    ours64 = {(o["particles"], o["mode"], o["threads"]): o["rate_median"]
              for o in ours if o.get("precision") == "float64" and "rate_median" in o}  # fmt: skip
    for n in sorted({x["particles"] for x in lrows}):
        for style in LAMMPS_STYLES:
            lam = {x["ranks"]: x["rate_median"] for x in lrows
                   if x["particles"] == n and x["style"] == style}  # fmt: skip
            if not lam:
                continue
            f1, p1, p2 = (ours64.get((n, m, k)) for m, k in CONFIGS)
            best = max([x for x in (f1, p1, p2) if x], default=None)
            r.add(
                [f"{n:,}", style, q(f1, lam.get(1)), q(p1, lam.get(1)), q(p2, lam.get(2)),
                 q(best, lam.get(2))],
                {"particles": n, "style": style, "lammps": lam,
                 "ours": {"fused_1": f1, "parallel_1": p1, "parallel_2": p2}},
            )  # fmt: skip
    lost = [x["contacts_per_particle"] / x["bed_contacts_per_particle"] - 1 for x in lrows]
    lost_lo, lost_hi = min(lost), max(lost)
    r.note(
        "Ratios of median particle-steps/s with equal cores (1 thread against 1 rank, 2 "
        "threads against 2 ranks); the last column takes our fastest configuration of the "
        "bed table (the fused layout uses one of the two cores). Above 1: ours is faster. "
        "The issue's target: per thread at least 2 x LAMMPS gran/hertz/history per core "
        "(parallel 2 threads / 2 ranks >= 2). Differences below ~20 % are noise on a shared "
        "machine. LAMMPS loads the bed without tangential history and relaxes from it: its "
        f"contacts per particle differ from the bed's by {lost_lo:+.1%} to {lost_hi:+.1%} "
        "(table above), so the two codes step nearly, not exactly, the same contacts."
    )
    return t, r


def q(a: float | None, b: float | None) -> str:
    """a / b with 2 decimals, '-' where either is missing."""
    return f"{a / b:.2f}" if a and b else "-"


def copy_bandwidth(mib: int = 512, repeats: int = 10) -> tuple[float, float]:
    """GB/s copied by one numpy copy of a float64 array of mib MiB (one thread), median and
    the largest of repeats."""
    src = np.ones(mib * 2**20 // 8)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    t = repeat(lambda: np.copyto(dst, src), repeats)
    return src.nbytes / t.median_s / 1e9, src.nbytes / t.min_s / 1e9


def cores() -> int:
    return os.cpu_count() or 1
