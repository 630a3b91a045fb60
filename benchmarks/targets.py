"""Issue 28's targets in one run: our engine against LAMMPS on identical settled beds, its
thread scaling, fixed cost per step, bandwidth ceiling, float32, and the scenes end to end.

    . /work/venv/bin/activate && export PYTHONPATH=$PWD
    TDEM_BED_CACHE=/work/beds python benchmarks/targets.py              # everything (quiet machine)
    python benchmarks/targets.py --sizes 10000 --repeats 3 --window 2e6   # develop on 1e4 only
    python benchmarks/targets.py --only e2e                            # one part
    python benchmarks/targets.py --readme     # also rewrite the targets block of the perf page
    python benchmarks/targets.py --write-packing149 /tmp/p149          # LAMMPS packing by hand

Prints Markdown tables and writes them to ``renders/bench/targets.json`` and ``targets.md``
(``--out``; never committed). Every timed figure is the median of ``--repeats`` (>= 3)
windows with its min-max; loading, building and compiling (the first step) are timed apart
from stepping. Parts (``--only`` picks some; all by default):

``beds``
    For every bed size (``--sizes``, default 1e4, 1e5, 1e6; float64; the settled beds of
    ``make_beds.py``, cached in ``$TDEM_BED_CACHE`` and made when missing): ours in the
    fused layout on 1 thread, the parallel layout on 1, 2 and all threads (1, 2, 4, ... up to
    the cores), then LAMMPS ``gran/hertz/history`` on the same positions with 1, 2, ... ranks
    (``lammps/run_lammps.py``, repeats interleaved), one bed after the other so that the rows
    compared are measured minutes apart. Tables:

    - ``beds``: M particle-steps/s of each configuration, contacts per particle and listed
      neighbours per particle in both codes (ours: pair slots of the table, each pair once;
      LAMMPS: ``Ave neighs/atom`` of its half list on 1 rank);
    - ``ratios``: the issue's ratio columns, each with its target and ``pass`` / ``MISS``:
      fused 1T / LAMMPS 1 rank (>= 2.5), parallel 2T / LAMMPS 2 ranks (>= 2), parallel 2T /
      fused 1T and best 2-thread / best 1-thread (>= 1.8 below 1e6 particles, >= 1.5 from
      1e6), best 2-thread / LAMMPS 2 ranks (>= 2);
    - ``scaling``: the parallel layout on 1 to all threads against LAMMPS on as many ranks;
    - ``copy`` and ``ceiling``: the bandwidth ceiling. ``copy``: GB/s of a numpy copy of 512 MiB
      in 1, 2, ... processes at once (median and best of 10, summed over the processes).
      ``ceiling``: every row of ours with its traffic in bytes per particle-step
      (``traffic.py``), the particle-steps/s at which that traffic would fill the best copy
      bandwidth of as many processes as the row has threads (bytes read + written = 2 x bytes
      copied), and the fraction of that ceiling the row reached; with its load, setup and
      compile seconds and table rebuilds.

``float32``
    float32 against float64 on the same beds (the float32 bed is the float64 bed rounded and
    settled again, ``make_beds.py``): fused 1T and parallel 2T in both precisions, the speed
    ratio (target >= 1.3) and the contacts kept (coordination of the float32 bed against the
    float64 bed's, as made and at the end of the timed windows). float64 rows of the ``beds``
    part are reused when it ran in this invocation, else measured here.

``fixed``
    The parallel layout's fixed cost per step: seconds per step on 2 threads (and on all
    cores where more) on tiny beds (``--tiny-sizes``, default 100, 300, 1,000 particles;
    windows of ``--tiny-steps`` steps), fitted by least squares as t = a + b N over the sizes:
    the intercept a is the cost of a step with no particles (target < 50 us), b the cost per
    particle. The smallest bed's own time per step is an upper bound on a.

``layout``
    The measured rule of ``simulation.mode: auto``: at every tiny and bed size, fused on 1
    thread against parallel on all cores (rows of the other parts reused), which is faster,
    what ``auto`` picks there, and the size where the two cross (interpolated in log N).

``e2e``
    End to end: ``python -m taichi_dem configs/packing.yaml --out TMP --quiet`` (its default
    outputs: 111 PNG frames and the MP4, 551 time-series rows, the final state and
    checkpoint), split as its ``summary.json`` reports it (startup, setup, compile, stepping,
    output), against LAMMPS on ``lammps/in.packing149`` (the same 149 particles at the same
    positions from our generator, written as a data file; same radii, materials, friction, dt,
    steps, gravity and vessel walls; a text snapshot of every particle every 2,000 steps,
    111 in all, a thermo row every 400 steps and a restart file at the end) with 1 and 2
    ranks, all measured in turns after one untimed run of each (warm Taichi offline cache,
    warm file cache). LAMMPS runs its own binary (not the pip wrapper's Python start), 1 rank
    without mpiexec. Target: our process time at most half of LAMMPS's best. The toner scene
    (``configs/toner.yaml``, default outputs) likewise, target under 2 s as a whole process.

The machine (CPU model, cores, memory), the date, the commit and the load average before and
after each part are printed above the tables and kept in the JSON; the load average under
each table says how quiet the machine was (other users share it: compare within one run).

On a machine with more cores every thread count 1, 2, 4, ... up to the cores (``--cores``
to cap it) gets a bed row, a scaling row and a LAMMPS rank count. ``--arch cuda`` (or another
GPU backend) adds a row of the parallel layout on the GPU to each bed (in the bed and scaling
tables, with the GPU target of >= 1e9 particle-steps/s from 1e6 particles); everything else
runs on the CPUs as without it. Neither has been run on such a machine yet.
"""

from __future__ import annotations

import argparse
import gc
import json
import multiprocessing as mp
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE / "lammps"))

import numpy as np  # noqa: E402
from bench_table import Table, spread  # noqa: E402
from lammps_bed import Bed, gran_hertz_history_params, write_data  # noqa: E402
from readme_table import render_targets, rewrite_targets_block  # noqa: E402
from run_lammps import LOOP_RE, parse_log  # noqa: E402
from traffic import ceiling  # noqa: E402

from taichi_dem.timing import Timing  # noqa: E402

PARTS = ("beds", "float32", "fixed", "layout", "e2e")
DEFAULT_SIZES = (10_000, 100_000, 1_000_000)
DEFAULT_TINY = (100, 300, 1_000)
LAMMPS_STYLE = "gran/hertz/history"
PACKING = ROOT / "configs" / "packing.yaml"
TONER = ROOT / "configs" / "toner.yaml"
IN_PACKING = HERE / "lammps" / "in.packing149"
STYLE_FILE = HERE / "lammps" / "pair_gran_hertz_history.lmp"
#: a float32 bed keeps its contacts when its coordination is within this fraction of the
#: float64 bed's (our reading of the issue's "keeps its contacts", which gives no number)
CONTACTS_KEPT = 0.01


# ----------------------------------------------------------------------------- targets


@dataclass(frozen=True)
class Target:
    """A bound a figure must meet: op one of '>=', '<=', '<'."""

    op: str
    bound: float

    def passes(self, x: float) -> bool:
        if self.op == ">=":
            return x >= self.bound
        if self.op == "<=":
            return x <= self.bound
        if self.op == "<":
            return x < self.bound
        raise ValueError(f"Target.op {self.op!r}; valid: '>=', '<=', '<'")

    def __str__(self) -> str:
        return f"{self.op} {self.bound:g}"


FUSED_VS_LAMMPS1 = Target(">=", 2.5)
TWO_VS_LAMMPS2 = Target(">=", 2.0)
FLOAT32_SPEEDUP = Target(">=", 1.3)
FIXED_COST_US = Target("<", 50.0)
PACKING_VS_LAMMPS = Target("<=", 0.5)
TONER_S = Target("<", 2.0)
GPU_RATE = Target(">=", 1e9)  # particle-steps/s, from GPU_FROM particles
GPU_FROM = 1_000_000


def two_thread_target(n: int) -> Target:
    """2 threads against the best single thread: >= 1.8 at 1e4 and 1e5, >= 1.5 at 1e6 (the
    issue's sizes; 1.8 below a million particles, 1.5 from there)."""
    return Target(">=", 1.5 if n >= 1_000_000 else 1.8)


def verdict(x: float | None, target: Target, fmt: str = "{:.2f}") -> str:
    """'2.33 pass' / '0.43 MISS', '-' where the figure is missing."""
    if x is None or not np.isfinite(x):
        return "-"
    return f"{fmt.format(x)} {'pass' if target.passes(x) else 'MISS'}"


def ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a and b else None


def thread_counts(cores: int) -> list[int]:
    """1, 2, 4, ... below the cores, and the cores: the thread (and rank) counts of the
    scaling table."""
    out, k = [], 1
    while k < cores:
        out.append(k)
        k *= 2
    return sorted({*out, max(1, cores)} | ({2} if cores >= 2 else set()))


def fit_line(xs: list[float], ys: list[float]) -> tuple[float, float]:
    """Least-squares line y = a + b x through the points: (a, b)."""
    if len(xs) < 2 or len(set(xs)) < 2:
        raise ValueError(f"fit_line: need two or more distinct x, got {xs}")
    b, a = np.polyfit(np.asarray(xs, float), np.asarray(ys, float), 1)
    return float(a), float(b)


def ave_neighs(log_text: str) -> list[float]:
    """LAMMPS's 'Ave neighs/atom = X' of every run of a log, in order."""
    return [float(m) for m in re.findall(r"Ave neighs/atom\s*=\s*(\S+)", log_text)]


def m_rate(rate: float | None, lo: float | None = None, hi: float | None = None) -> str:
    """Particle-steps/s in millions, 3 figures, with (min-max) when given."""
    if not rate:
        return "-"
    s = _m(rate)
    return f"{s} ({_m(lo)}-{_m(hi)})" if lo and hi else s


def _m(x: float | None) -> str:
    if not x:
        return "-"
    v = x / 1e6
    return f"{v:.3g}" if v < 100 else f"{v:.0f}"


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- bandwidth


def _copy_worker(mib: int, repeats: int, barrier: Any, out: Any) -> None:
    src = np.ones(mib * 2**20 // 8)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    times = []
    for _ in range(repeats):
        barrier.wait()
        t0 = time.perf_counter()
        np.copyto(dst, src)
        times.append(time.perf_counter() - t0)
    out.put((src.nbytes, times))


def copy_bandwidth_procs(procs: int, repeats: int = 10, mib: int = 512) -> dict[str, float]:
    """GB/s copied by ``procs`` processes copying a float64 array of mib MiB each at the same
    moment (a barrier before every copy): per repeat the bytes of all the processes over the
    slowest one's time; the median and the best of the repeats."""
    ctx = mp.get_context("spawn")
    barrier, out = ctx.Barrier(procs), ctx.Queue()
    ps = [ctx.Process(target=_copy_worker, args=(mib, repeats, barrier, out)) for _ in range(procs)]
    for p in ps:
        p.start()
    res = [out.get() for _ in ps]
    for p in ps:
        p.join()
    nbytes = sum(r[0] for r in res)
    per = [nbytes / max(r[1][k] for r in res) / 1e9 for k in range(repeats)]
    return {"processes": procs, "median_GBps": float(np.median(per)), "best_GBps": max(per)}


def copy_table(counts: list[int], best: dict[int, float]) -> Table:
    """The copy bandwidth of 1, 2, ... processes; best (GB/s copied, by processes) filled."""
    t = Table(
        "copy",
        "Memory bandwidth: numpy copies in 1, 2, ... processes at once",
        [
            "processes",
            "GB/s copied, median (best of 10)",
            "GB/s read + written (best)",
            "vs 1 process (best)",
        ],
        live=False,
    )
    for k in counts:
        r = copy_bandwidth_procs(k)
        best[k] = r["best_GBps"]
        t.add(
            [
                k,
                f"{r['median_GBps']:.1f} ({r['best_GBps']:.1f})",
                f"{2 * r['best_GBps']:.1f}",
                f"{r['best_GBps'] / best[counts[0]]:.2f}",
            ],
            r,
        )
        say(f"copy bandwidth, {k} process(es): {r['best_GBps']:.1f} GB/s (best)")
    t.note(
        "Each process copies its own 512 MiB float64 array (np.copyto, one thread); before "
        "every one of 10 copies the processes meet at a barrier, and the copy's figure is all "
        "the bytes copied over the slowest process's time. The best is the ceiling's "
        "reference (bytes read + written = 2 x copied)."
    )
    return t


def ceiling_for(bytes_ps: float, threads: int | None, best: dict[int, float]) -> float | None:
    """Particle-steps/s at which bytes_ps fills the copy bandwidth of as many processes as
    threads (the largest measured count not above it); None without a measurement or for a
    GPU row (threads None: the CPU's copies say nothing of its memory)."""
    ks = [k for k in best if threads is not None and k <= threads]
    return ceiling(bytes_ps, best[max(ks)]) if ks else None


# ----------------------------------------------------------------------------- our bed rows

Key = tuple[int, str, str, int | None]  # particles, precision, layout, threads (None: GPU)


class Ours:
    """Our bed rows of this invocation, measured once each (``bench_beds.bed_row``)."""

    def __init__(self, repeats: int, window: float, cache: Path, arch: str, make: bool):
        self.repeats = repeats
        self.window = window  # particle-steps per timed window
        self.cache = cache
        self.arch = arch
        self.make = make  # make missing beds
        self.rows: dict[Key, dict[str, Any]] = {}
        self.beds: dict[tuple[int, str], dict[str, Any]] = {}

    def bed(self, n: int, precision: str) -> dict[str, Any]:
        """The cached bed's info (made when missing and allowed)."""
        from make_beds import cached_bed

        key = (n, precision)
        if key not in self.beds:
            info = cached_bed(n, precision, self.cache, self.make)
            self.beds[key] = {k: v for k, v in info.items() if k != "history"}
        return self.beds[key]

    def row(
        self, n: int, precision: str, layout: str, threads: int | None, window: float | None = None
    ) -> dict[str, Any]:
        """The row of one configuration (measured on first use; an 'error' row when the bed
        is missing or failed)."""
        import bench_beds as B

        key = (n, precision, layout, threads)
        if key in self.rows:
            return self.rows[key]
        info = self.bed(n, precision)
        if "error" in info:
            self.rows[key] = {
                "particles": n,
                "precision": precision,
                "mode": layout,
                "threads": threads,
                "error": info["error"],
            }
            return self.rows[key]
        arch = "cpu" if threads else self.arch  # threads None: the GPU row
        r = B.bed_row(
            n, precision, layout, threads or 1, self.repeats, window or self.window, self.cache,
            arch=arch,
        )  # fmt: skip
        tm: Timing = r.pop("_timing")
        r["rate_min"] = n * r["steps"] / tm.max_s
        r["rate_max"] = n * r["steps"] / tm.min_s
        r["threads"] = threads
        gc.collect()
        say(
            f"ours {n:,} {precision} {layout} {threads or self.arch} thread(s): "
            f"{m_rate(r['rate_median'], r['rate_min'], r['rate_max'])} M particle-steps/s"
        )
        self.rows[key] = r
        return r

    def rate(self, n: int, precision: str, layout: str, threads: int | None) -> float | None:
        return self.rows.get((n, precision, layout, threads), {}).get("rate_median")


def cpu_configs(cores: int) -> list[tuple[str, int]]:
    """(layout, threads) of the bed rows on CPUs: fused 1, parallel 1, 2, ... all cores."""
    return [("fused", 1), *[("parallel", k) for k in thread_counts(cores)]]


def crossover(points: list[tuple[int, float]]) -> float | None:
    """The particle count where the ratio parallel / fused crosses 1, interpolated in log N
    between the measured sizes on either side of the first crossing from below (points:
    (N, ratio) in increasing N); None when it never crosses."""
    for (n0, r0), (n1, r1) in zip(points, points[1:]):
        if r0 < 1.0 <= r1:
            f = np.log(r0) / (np.log(r0) - np.log(r1))
            return float(np.exp(np.log(n0) + f * (np.log(n1) - np.log(n0))))
    return None


def layout_part(ours: Ours, sizes: list[int], tiny_steps: int, cores: int) -> Table:
    """Which layout is faster at each size on all cores, against what ``mode: auto`` picks."""
    from taichi_dem.simulation import PARALLEL_FROM, auto_layout

    t = Table(
        "layout",
        f"mode: auto against the measured rule ({cores} threads)",
        [
            "particles",
            "fused 1T (M/s)",
            f"parallel {cores}T (M/s)",
            "parallel / fused",
            "faster",
            "auto picks",
            "agree",
        ],
        live=False,
    )
    points: list[tuple[int, float]] = []
    for n in sorted(sizes):
        window = float(n * tiny_steps) if n * tiny_steps < ours.window else None
        rows = [ours.row(n, "float64", "fused", 1, window=window)]
        rows.append(ours.row(n, "float64", "parallel", cores, window=window))
        f, p = (r.get("rate_median") for r in rows)
        q = ratio(p, f)
        pick = auto_layout("cpu", n, cores)
        faster = None if q is None else ("parallel" if q > 1.0 else "fused")
        if q is not None:
            points.append((n, q))
        t.add(
            [
                f"{n:,}",
                _rate_cell(rows[0]),
                _rate_cell(rows[1]),
                _fmt(q, "{:.2f}"),
                faster or "-",
                pick,
                "-" if faster is None else ("yes" if faster == pick else "NO"),
            ],
            {"particles": n, "fused": f, "parallel": p, "ratio": q, "faster": faster,
             "auto": pick},
        )  # fmt: skip
    x = crossover(points)
    for d in t.data:
        d.update(crossover=x, parallel_from=PARALLEL_FROM)
    t.note(
        f"The measured rule: on {cores} threads the parallel layout is faster from about "
        + (f"{x:,.0f} particles" if x is not None else "(no crossing among these sizes)")
        + f" (log-interpolated where parallel / fused crosses 1); `mode: auto` picks parallel "
        f"from {PARALLEL_FROM:,} particles on 2+ threads (taichi_dem/config/scene.py "
        "PARALLEL_FROM). Rows reuse the bed and tiny-bed rows of this run where measured; "
        "the parallel layout's spinning workers lose most of their lead when another "
        "process takes a core, so the rule is for a machine the run has to itself."
    )
    return t


# ----------------------------------------------------------------------------- LAMMPS beds


def lammps_bed_rows(
    bed_file: str, n: int, repeats: int, lmp: str, window: float, ranks: list[int]
) -> dict[int, dict[str, Any]]:
    """LAMMPS gran/hertz/history on a bed file with each rank count: its row per ranks, with
    the listed neighbours per atom of the timed run (1 rank: each pair once)."""
    import bench_beds as B

    work = Path(tempfile.mkdtemp(prefix="tdem_targets_lammps_"))
    try:
        extra = ["--styles", LAMMPS_STYLE, "--ranks", *map(str, ranks), "--workdir", str(work)]
        doc = B.run_lammps(bed_file, repeats, lmp, B.lammps_steps(n, window), extra)
        out: dict[int, dict[str, Any]] = {}
        for r in doc["beds"][0]["rows"]:
            logs = sorted(work.glob(f"*_{r['ranks']}r_*.log"))
            neighs = [ave_neighs(p.read_text()) for p in logs]
            timed = [x[1] for x in neighs if len(x) >= 2]
            row = {k: v for k, v in r.items() if k != "params"}
            row["neighs_per_atom"] = float(np.median(timed)) if timed else None
            row["lammps_version"] = doc["beds"][0]["lammps_version"]
            out[r["ranks"]] = row
            say(
                f"LAMMPS {n:,} {r['ranks']} rank(s): "
                f"{m_rate(r['rate_median'], r['rate_min'], r['rate_max'])} M particle-steps/s"
            )
        return out
    finally:
        shutil.rmtree(work, ignore_errors=True)


# ----------------------------------------------------------------------------- bed tables


def beds_part(
    ours: Ours, sizes: list[int], lmp: str | None, cores: int, counts: list[int]
) -> dict[int, dict[int, dict[str, Any]]]:
    """Measure our float64 rows and LAMMPS's, bed after bed; LAMMPS rows by size and ranks."""
    lam: dict[int, dict[int, dict[str, Any]]] = {}
    for n in sizes:
        info = ours.bed(n, "float64")
        for layout, k in cpu_configs(cores):
            ours.row(n, "float64", layout, k)
        if ours.arch != "cpu":
            ours.row(n, "float64", "parallel", None)
        if lmp and "lammps_bed" in info:
            lam[n] = lammps_bed_rows(info["lammps_bed"], n, ours.repeats, lmp, ours.window, counts)
    return lam


def beds_table(ours: Ours, lam: dict, sizes: list[int], cores: int) -> Table:
    extra = [k for k in thread_counts(cores) if k > 2]
    gpu = ours.arch != "cpu"
    cols = [
        "particles",
        "fused 1T",
        "parallel 1T",
        "parallel 2T",
        *[f"parallel {k}T" for k in extra],
        *([f"parallel {ours.arch}"] if gpu else []),
        "LAMMPS 1 rank",
        "LAMMPS 2 ranks",
        *[f"LAMMPS {k} ranks" for k in extra],
        "contacts/particle ours / LAMMPS",
        "listed neighbours/particle ours / LAMMPS",
    ]
    t = Table(
        "beds", "Settled beds, float64: M particle-steps/s, median (min-max)", cols, live=False
    )
    for n in sizes:
        cells: list[str] = [f"{n:,}"]
        cfgs: list[tuple[str, int | None]] = [("fused", 1), ("parallel", 1), ("parallel", 2)]
        cfgs += [("parallel", k) for k in extra]
        if gpu:
            cfgs.append(("parallel", None))
        rows = [ours.rows.get((n, "float64", m, k), {}) for m, k in cfgs]
        cells += [_rate_cell(r) for r in rows]
        lr = lam.get(n, {})
        cells += [_rate_cell(lr.get(k, {})) for k in (1, 2, *extra)]
        ref = next((r for r in rows if "rate_median" in r), {})
        l1 = lr.get(1, {})
        ours_c = _fmt(_window_mean(ref, "contacts_per_particle"), "{:.3f}")
        ours_l = _fmt(ref.get("traffic", {}).get("listed_pairs_per_particle"), "{:.2f}")
        cells += [
            f"{ours_c} / {_fmt(l1.get('contacts_per_particle'), '{:.3f}')}",
            f"{ours_l} / {_fmt(l1.get('neighs_per_atom'), '{:.2f}')}",
        ]
        t.add(
            cells,
            {
                "particles": n,
                "ours": [r.get("rate_median") for r in rows],
                "lammps": {k: x.get("rate_median") for k, x in lr.items()},
            },
        )
    version = next((r["lammps_version"] for x in lam.values() for r in x.values()), None)
    t.note(
        "Ours: `bench_beds.bed_row` on the cached settled bed (loaded exactly, one step to "
        "compile, an untimed warm-up of a fifth of the window, then the timed windows, each "
        f"from the settled bed); LAMMPS ({version or 'not run'}) `{LAMMPS_STYLE}` on the same "
        "positions (`lammps/run_lammps.py`: warm-up, the timed window's own loop time, "
        "repeats interleaved; it starts at rest without tangential history). Windows of about "
        f"{ours.window:.0e} particle-steps (at least 20 steps) in both. Contacts per particle: "
        "(pair + wall contacts) / N, ours at the end of the windows (mean), LAMMPS's from "
        "`compute contact/atom` on 1 rank. Listed neighbours per particle: ours the pair slots "
        "of the table (each pair once), LAMMPS's `Ave neighs/atom` of the timed run on 1 rank "
        "(half list, each pair once)."
    )
    return t


def _rate_cell(r: dict[str, Any]) -> str:
    if "error" in r:
        return f"- ({str(r['error'])[:60]})"
    return m_rate(r.get("rate_median"), r.get("rate_min"), r.get("rate_max"))


def _window_mean(r: dict[str, Any], key: str) -> float | None:
    w = r.get("windows") or []
    return float(np.mean([x[key] for x in w])) if w else None


def _fmt(x: float | None, fmt: str) -> str:
    return "-" if x is None else fmt.format(x)


def ratios_table(ours: Ours, lam: dict, sizes: list[int]) -> Table:
    t = Table(
        "ratios",
        "The issue's ratios (medians of the bed table), each against its target",
        [
            "particles",
            f"fused 1T / LAMMPS 1 rank ({FUSED_VS_LAMMPS1})",
            f"parallel 2T / LAMMPS 2 ranks ({TWO_VS_LAMMPS2})",
            "parallel 2T / fused 1T (>= 1.8; 1e6: >= 1.5)",
            "best 2-thread / best 1-thread (>= 1.8; 1e6: >= 1.5)",
            f"best 2-thread / LAMMPS 2 ranks ({TWO_VS_LAMMPS2})",
        ],
        live=False,
    )
    for n in sizes:
        f1 = ours.rate(n, "float64", "fused", 1)
        p1 = ours.rate(n, "float64", "parallel", 1)
        p2 = ours.rate(n, "float64", "parallel", 2)
        ones = [
            x
            for (m, p, _, k), r in ours.rows.items()
            if m == n and p == "float64" and k == 1 and (x := r.get("rate_median"))
        ]
        twos = [
            x
            for (m, p, _, k), r in ours.rows.items()
            if m == n and p == "float64" and k == 2 and (x := r.get("rate_median"))
        ]
        b1, b2 = max(ones, default=None), max(twos, default=None)
        l1 = lam.get(n, {}).get(1, {}).get("rate_median")
        l2 = lam.get(n, {}).get(2, {}).get("rate_median")
        tt = two_thread_target(n)
        vals = {
            "fused1_lammps1": ratio(f1, l1),
            "parallel2_lammps2": ratio(p2, l2),
            "parallel2_fused1": ratio(p2, f1),
            "best2_best1": ratio(b2, b1),
            "best2_lammps2": ratio(b2, l2),
        }
        t.add(
            [
                f"{n:,}",
                verdict(vals["fused1_lammps1"], FUSED_VS_LAMMPS1),
                verdict(vals["parallel2_lammps2"], TWO_VS_LAMMPS2),
                verdict(vals["parallel2_fused1"], tt),
                verdict(vals["best2_best1"], tt),
                verdict(vals["best2_lammps2"], TWO_VS_LAMMPS2),
            ],
            {
                "particles": n,
                **vals,
                "rates": {
                    "fused_1": f1,
                    "parallel_1": p1,
                    "parallel_2": p2,
                    "best_1": b1,
                    "best_2": b2,
                    "lammps_1": l1,
                    "lammps_2": l2,
                },
                "two_thread_target": tt.bound,
            },
        )
    t.note(
        "Ratios of median particle-steps/s of the bed table, measured in this invocation. "
        "Best 1-thread: the faster of fused and parallel on 1 thread; best 2-thread: the "
        "fastest configuration on 2 threads (the parallel layout). Targets (issue 28): one "
        "fused thread >= 2.5 x one LAMMPS core; the best 2-thread figure >= 2 x LAMMPS on 2 "
        "ranks; 2 threads >= 1.8 x the best single thread at 1e4 and 1e5, >= 1.5 x at 1e6. "
        "Noise between runs on this machine is 10-20 %."
    )
    return t


def scaling_table(ours: Ours, lam: dict, sizes: list[int], counts: list[int]) -> Table:
    t = Table(
        "scaling",
        "Thread scaling: the parallel layout on 1 to all threads, LAMMPS on as many ranks",
        [
            "particles",
            "threads / ranks",
            "ours parallel (M/s)",
            "ours vs 1 thread",
            "LAMMPS (M/s)",
            "LAMMPS vs 1 rank",
            "ours / LAMMPS",
        ],
        live=False,
    )
    for n in sizes:
        o1 = ours.rate(n, "float64", "parallel", 1)
        l1 = lam.get(n, {}).get(1, {}).get("rate_median")
        for k in counts:
            o = ours.rows.get((n, "float64", "parallel", k), {})
            lr = lam.get(n, {}).get(k, {})
            ok, lk = o.get("rate_median"), lr.get("rate_median")
            t.add(
                [
                    f"{n:,}",
                    k,
                    _rate_cell(o),
                    _fmt(ratio(ok, o1), "{:.2f}"),
                    _rate_cell(lr),
                    _fmt(ratio(lk, l1), "{:.2f}"),
                    _fmt(ratio(ok, lk), "{:.2f}"),
                ],
                {"particles": n, "threads": k, "ours": ok, "lammps": lk},
            )
        if ours.arch != "cpu":
            g = ours.rows.get((n, "float64", "parallel", None), {})
            t.add(
                [
                    f"{n:,}",
                    ours.arch,
                    _rate_cell(g),
                    _fmt(ratio(g.get("rate_median"), o1), "{:.2f}"),
                    "-",
                    "-",
                    "-",
                ],
                {"particles": n, "gpu": g.get("rate_median")},
            )
    t.note(
        f"The same rows as the bed table; counts 1, 2, 4, ... and all {max(counts)} cores of "
        "this machine. LAMMPS: one MPI rank per core, one OpenMP thread per rank."
    )
    if ours.arch != "cpu":
        t.note(
            f"GPU target: >= {GPU_RATE.bound:.0e} particle-steps/s from {GPU_FROM:,} "
            "particles: "
            + "; ".join(
                f"{n:,}: {verdict(ours.rate(n, 'float64', 'parallel', None), GPU_RATE, '{:.3g}')}"
                for n in sizes
                if n >= GPU_FROM
            )
        )
    return t


def ceiling_table(ours: Ours, best: dict[int, float]) -> Table:
    t = Table(
        "ceiling",
        "Every row of ours: stepping, setup and compile apart, traffic and bandwidth ceiling",
        [
            "particles",
            "precision",
            "layout",
            "threads",
            "steps",
            "M particle-steps/s",
            "load s",
            "setup s",
            "first step (compile) s",
            "rebuilds",
            "B/particle-step",
            "ceiling (M/s)",
            "of ceiling",
        ],
        live=False,
    )
    for key in sorted(ours.rows, key=lambda k: (k[0], k[1], k[2], k[3] or 0)):
        r = ours.rows[key]
        if "rate_median" not in r:
            continue
        tb = r["traffic"]["total"]
        cap = ceiling_for(tb, key[3], best)
        reb = sorted({x["rebuilds"] for x in r["windows"]})
        t.add(
            [
                f"{key[0]:,}",
                key[1],
                key[2],
                key[3] or ours.arch,
                r["steps"],
                m_rate(r["rate_median"], r["rate_min"], r["rate_max"]),
                f"{r['load_s']:.2f}",
                f"{r['setup_s']:.2f}",
                f"{r['first_step_s']:.2f}",
                "/".join(map(str, reb)),
                f"{tb:.0f}",
                _m(cap),
                _fmt(ratio(r["rate_median"], cap), "{:.0%}"),
            ],
            {"key": list(key), "rate": r["rate_median"], "bytes": tb, "ceiling": cap},
        )
    t.note(
        "`load s`: reading the bed, building the Simulation and loading the state; `setup s`: "
        "building the Simulation (part of load); `first step`: the compile (near zero when "
        "this process compiled the structure for an earlier row). `B/particle-step`: the "
        "bytes a step streams per particle (`traffic.py`: every array once per loop, partners "
        "in cache); `ceiling`: the rate at which that traffic fills the best copy bandwidth of "
        "as many processes as the row has threads (copy table); `of ceiling`: the row's median "
        "over it."
    )
    return t


def float32_part(ours: Ours, sizes: list[int]) -> Table:
    t = Table(
        "float32",
        "float32 against float64 on the same beds",
        [
            "particles",
            "Z float64 bed",
            "Z float32 bed",
            "change",
            "contacts kept",
            "contacts/particle end f64 / f32",
            f"fused 1T f32 / f64 ({FLOAT32_SPEEDUP})",
            f"parallel 2T f32 / f64 ({FLOAT32_SPEEDUP})",
        ],
        live=False,
    )
    for n in sizes:
        b64, b32 = ours.bed(n, "float64"), ours.bed(n, "float32")
        for layout, k in (("fused", 1), ("parallel", 2)):
            ours.row(n, "float32", layout, k)
            ours.row(n, "float64", layout, k)
        if "error" in b64 or "error" in b32:
            t.add([f"{n:,}", *["-"] * 7], {"particles": n, "error": b32.get("error")})
            continue
        z64, z32 = _z(b64), _z(b32)
        change = z32 / z64 - 1
        sp = [
            ratio(ours.rate(n, "float32", m, k), ours.rate(n, "float64", m, k))
            for m, k in (("fused", 1), ("parallel", 2))
        ]
        c64 = _window_mean(ours.rows[(n, "float64", "fused", 1)], "contacts_per_particle")
        c32 = _window_mean(ours.rows[(n, "float32", "fused", 1)], "contacts_per_particle")
        t.add(
            [
                f"{n:,}",
                f"{z64:.3f}",
                f"{z32:.3f}",
                f"{change:+.2%}",
                "yes" if abs(change) <= CONTACTS_KEPT else "NO",
                f"{_fmt(c64, '{:.3f}')} / {_fmt(c32, '{:.3f}')}",
                verdict(sp[0], FLOAT32_SPEEDUP),
                verdict(sp[1], FLOAT32_SPEEDUP),
            ],
            {
                "particles": n,
                "z64": z64,
                "z32": z32,
                "change": change,
                "fused_1": sp[0],
                "parallel_2": sp[1],
                "contacts_end64": c64,
                "contacts_end32": c32,
                "reached32": b32.get("reached"),
                "ke_over_pe32": b32.get("ke_over_pe"),
            },
        )
    t.note(
        "`Z`: coordination (2 pair contacts + wall contacts) / N of each bed as made "
        "(make_beds.py: the float32 bed is the float64 bed rounded, positions in local lattice "
        f"frames, settled again in float32). Contacts kept: |change| <= {CONTACTS_KEPT:.0%} "
        "(our reading; the issue gives no number). `contacts/particle end`: (pairs + walls) / N "
        "at the end of the fused rows' windows. Speed: median particle-steps/s of rows measured "
        "in this invocation (target: float32 >= 1.3 x float64)."
    )
    return t


def _z(b: dict[str, Any]) -> float:
    return (2 * b["pair_contacts"] + b["wall_contacts"]) / b["particles"]


def fixed_part(ours: Ours, tiny: list[int], steps: int, cores: int) -> Table:
    """Seconds per step of the parallel layout on tiny beds, 2 threads (and all cores)."""
    counts = sorted({2, cores}) if cores >= 2 else [1]
    t = Table(
        "fixed",
        "The parallel layout's fixed cost per step (tiny beds)",
        [
            "threads",
            *[f"{n:,} particles: us/step" for n in tiny],
            "fit t = a + b N: a (us/step)",
            "b (ns per particle)",
            f"target a ({FIXED_COST_US} us)",
        ],
        live=False,
    )
    used: set[int] = set()  # window steps (a row measured earlier in the run keeps its own)
    for k in counts:
        per: list[Timing | None] = []
        for n in tiny:
            r = ours.row(n, "float64", "parallel", k, window=float(n * steps))
            st = r.get("stepping")
            per.append(Timing.of([x / r["steps"] for x in st["samples_s"]]) if st else None)
            used |= {r["steps"]} if st else set()
        got = [(n, p) for n, p in zip(tiny, per) if p is not None]
        a = b = lo = hi = None
        if len(got) >= 2:
            a, b = fit_line([n for n, _ in got], [p.median_s for _, p in got])
            lo = fit_line([n for n, _ in got], [p.min_s for _, p in got])[0]
            hi = fit_line([n for n, _ in got], [p.max_s for _, p in got])[0]
        t.add(
            [
                k,
                *[spread(p, 1e6, 1) if p else "-" for p in per],
                f"{a * 1e6:.1f} ({lo * 1e6:.1f} from the min, {hi * 1e6:.1f} from the max)"
                if a is not None and lo is not None and hi is not None
                else "-",
                _fmt(b * 1e9 if b is not None else None, "{:.1f}"),
                verdict(a * 1e6 if a is not None else None, FIXED_COST_US, "{:.1f}"),
            ],
            {
                "threads": k,
                "sizes": tiny,
                "steps": steps,
                "s_per_step": [p.as_dict() if p else None for p in per],
                "a_s": a,
                "b_s": b,
                "a_min_s": lo,
                "a_max_s": hi,
            },
        )
    t.note(
        f"Settled float64 beds of {', '.join(f'{n:,}' for n in tiny)} particles "
        f"(make_beds.py), windows of {'/'.join(map(str, sorted(used))) or steps} steps "
        "(median (min-max) of the repeats, per step). The fixed cost is the intercept a of "
        "the least-squares line through the medians of time per step against N (also "
        "through the minima and the maxima): the time of a step with no particles, what "
        "every step pays whatever N (launches, barriers, the phases' schedule). The smallest "
        "bed's time per step bounds it from above."
    )
    return t


# ----------------------------------------------------------------------------- end to end


def lammps_launch(lmp: str, ranks: int) -> tuple[list[str], dict[str, str]]:
    """The command prefix and environment that run LAMMPS on ranks ranks: the real binary
    behind the pip wheel's Python wrapper (with the MPI library path the wrapper would set),
    without mpiexec on one rank."""
    binary, env = lmp, dict(os.environ, OMP_NUM_THREADS="1")
    head = Path(lmp).read_bytes()[:4096]
    if head.startswith(b"#!") and b"lammps.executable" in head:
        py = head.split(b"\n", 1)[0][2:].decode().strip()
        code = (
            "import os, lammps.executable as e; print(os.path.join(e.ROOT_DIR, 'lmp')); "
            "print(os.environ.get('LD_LIBRARY_PATH', ''))"
        )
        out = subprocess.run([py, "-c", code], capture_output=True, text=True, check=True)
        binary, ld = out.stdout.splitlines()[:2]
        env["LD_LIBRARY_PATH"] = ld
    if ranks == 1:
        return [binary], env
    mpiexec = Path(lmp).parent / "mpiexec"
    mpi = str(mpiexec) if mpiexec.exists() else shutil.which("mpiexec") or "mpiexec"
    return [mpi, "-n", str(ranks), binary], env


def packing_bed(config: Path = PACKING) -> tuple[Bed, dict[str, Any]]:
    """The packing scene's particles from our generator as a LAMMPS bed (x shifted so that
    the vessel is 0 < x < width) and the run's settings (steps, output periods, skin)."""
    from taichi_dem.config import load_scene
    from taichi_dem.generate import build_particles

    s = load_scene(config)
    p = build_particles(s)
    if s.vessel is None or s.walls or len(set(p.material.tolist())) != 1:
        raise SystemExit(f"{config}: in.packing149 needs one particle material and a vessel")
    v = s.vessel
    pm = s.materials[list(s.materials)[int(p.material[0])]]
    wm = s.materials[v.material]
    g = s.forces.gravity or [0.0, 0.0]
    if g[0] != 0.0 or g[1] >= 0.0 or v.floor != 0.0:
        raise SystemExit(f"{config}: in.packing149 needs gravity along -y and the floor at 0")
    if np.any(p.vx) or np.any(p.vy) or np.any(p.omega):
        raise SystemExit(f"{config}: in.packing149 starts at rest; the scene's particles move")
    bed = Bed(
        path=str(config),
        x=p.x - v.xmin,
        y=p.y - v.floor,
        radius=p.radius,
        width=v.xmax - v.xmin,
        E_particle=pm.youngs_modulus,
        nu_particle=pm.poisson_ratio,
        density_particle=pm.density,
        E_wall=wm.youngs_modulus,
        nu_wall=wm.poisson_ratio,
        density_wall=wm.density,
        mu_pp=s.friction["particle/particle"],
        mu_pw=s.friction["particle/wall"],
        dt=s.simulation.dt,
        gravity=float(g[1]),
    )
    steps = s.simulation.n_steps
    settings = {
        "nsteps": steps,
        "frame_every": max(1, steps // s.output.frames),
        "thermo_every": max(1, steps // s.output.timeseries_samples),
        "skin": s.contact.skin * float(p.radius.max()),
    }
    return bed, settings


def packing149_command(work: Path, lmp: str, ranks: int) -> tuple[list[str], dict[str, str]]:
    """Write the data file into work; the LAMMPS command line and environment."""
    bed, settings = packing_bed()
    data = work / "packing149.data"
    write_data(bed, data)
    values, _ = gran_hertz_history_params(bed)
    var = {
        "data": str(data),
        "style_file": str(STYLE_FILE),
        "dt": repr(bed.dt),
        "gmag": repr(-bed.gravity),
        "width": repr(bed.width),
        "dump": str(work / "packing149.dump"),
        "restart": str(work / "packing149.restart"),
        **{k: repr(float(x)) for k, x in values.items()},
        **{k: str(x) for k, x in settings.items()},
    }
    pre, env = lammps_launch(lmp, ranks)
    cmd = [
        *pre,
        "-in",
        str(IN_PACKING),
        "-log",
        str(work / "log.lammps"),
        "-screen",
        "none",
        "-nocite",
    ]
    for k, x in var.items():
        cmd += ["-var", k, x]
    return cmd, env


def lammps_split(log_text: str) -> dict[str, float]:
    """Loop and Output seconds of the one run of a LAMMPS log."""
    runs = parse_log(log_text)["runs"]
    if len(runs) != 1:
        raise RuntimeError(f"LAMMPS log: expected one run, found {len(runs)}")
    return {
        "loop_s": runs[0]["loop_s"],
        "output_s": runs[0].get("sections_s", {}).get("Output", 0.0),
        "steps": runs[0]["steps"],
    }


def run_packing149(lmp: str, ranks: int, work: Path) -> dict[str, Any]:
    """One LAMMPS process on in.packing149: process seconds, loop, output, snapshots."""
    for f in work.glob("packing149.*"):
        f.unlink()
    cmd, env = packing149_command(work, lmp, ranks)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    log = work / "log.lammps"
    text = log.read_text() if log.exists() else ""
    if proc.returncode != 0 or "ERROR" in text or not LOOP_RE.search(text):
        err = [x for x in text.splitlines() if "ERROR" in x] or [proc.stderr.strip()[-400:]]
        raise RuntimeError(f"LAMMPS in.packing149 ({ranks} ranks) failed: {err[0]}")
    snaps = (work / "packing149.dump").read_text().count("ITEM: TIMESTEP")
    return {"process_s": wall, **lammps_split(text), "snapshots": snaps, "ranks": ranks}


def e2e_part(repeats: int, lmp: str | None, ranks: list[int]) -> Table:
    import bench_scenes as S

    tmp = Path(tempfile.mkdtemp(prefix="tdem_targets_e2e_"))
    work = tmp / "lammps"
    work.mkdir()
    ours: dict[str, list[tuple[dict[str, Any], float]]] = {"packing": [], "toner": []}
    lam: dict[int, list[dict[str, Any]]] = {k: [] for k in ranks} if lmp else {}
    try:
        jobs: list[tuple[str, Any]] = [("packing", None), ("toner", None)]
        jobs += [(f"lammps{k}", k) for k in lam]
        for job, k in jobs:  # untimed: warm the offline and file caches
            if k:
                run_packing149(lmp, k, work)  # type: ignore[arg-type]
            else:
                S._cli_run(job, tmp / "warm")
        for rep in range(repeats):
            order = jobs[rep % len(jobs) :] + jobs[: rep % len(jobs)]
            for job, k in order:
                if k:
                    lam[k].append(run_packing149(lmp, k, work))  # type: ignore[arg-type]
                    say(f"LAMMPS in.packing149, {k} rank(s): {lam[k][-1]['process_s']:.2f} s")
                else:
                    ours[job].append(S._cli_run(job, tmp / f"{job}{rep}"))
                    say(f"ours {job}: {ours[job][-1][1]:.2f} s (process)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return e2e_table(ours, lam)


def e2e_table(
    ours: dict[str, list[tuple[dict[str, Any], float]]], lam: dict[int, list[dict[str, Any]]]
) -> Table:
    split = ("startup", "setup", "compile", "stepping", "output")
    t = Table(
        "e2e",
        "End to end with default outputs: process seconds, median (min-max)",
        ["run", "particles", "steps", "process s", *[f"{k} s" for k in split], "target", "verdict"],
        live=False,
    )
    best_l = min(
        (Timing.of([r["process_s"] for r in rs]).median_s for rs in lam.values() if rs),
        default=None,
    )
    for scene, runs in ours.items():
        if not runs:
            continue
        s0 = runs[0][0]
        proc = Timing.of([w for _, w in runs])
        parts = {k: Timing.of([r[0]["wall_time_s"][k] for r in runs]) for k in split}
        if scene == "packing":
            q = ratio(proc.median_s, best_l)
            target, ver = (
                f"<= {PACKING_VS_LAMMPS.bound:g} x LAMMPS best",
                (f"{q:.2f} x: {'pass' if PACKING_VS_LAMMPS.passes(q) else 'MISS'}" if q else "-"),
            )
        else:
            target, ver = f"{TONER_S} s", verdict(proc.median_s, TONER_S)
        t.add(
            [
                f"ours {scene} (`python -m taichi_dem configs/{scene}.yaml`)",
                s0["particles"],
                f"{s0['steps']:,}",
                spread(proc),
                *[spread(parts[k]) for k in split],
                target,
                ver,
            ],
            {
                "run": f"ours_{scene}",
                "process_s": proc.as_dict(),
                "wall_time_s": {k: v.as_dict() for k, v in parts.items()},
                "mode": s0["mode"],
                "particle_steps_per_s": [r[0]["particle_steps_per_s"] for r in runs],
                "neighbour_rebuilds": [r[0]["neighbour_rebuilds"] for r in runs],
                "frames": s0.get("frames"),
                "ratio_to_lammps_best": ratio(proc.median_s, best_l)
                if scene == "packing"
                else None,
            },
        )
    for k, rs in lam.items():
        if not rs:
            continue
        proc = Timing.of([r["process_s"] for r in rs])
        loop = Timing.of([r["loop_s"] - r["output_s"] for r in rs])
        out = Timing.of([r["output_s"] for r in rs])
        other = Timing.of([r["process_s"] - r["loop_s"] for r in rs])
        t.add(
            [
                f"LAMMPS in.packing149, {k} rank{'s' if k > 1 else ''}",
                149,
                f"{rs[0]['steps']:,}",
                spread(proc),
                "-",
                spread(other),
                "-",
                spread(loop),
                spread(out),
                "reference" if proc.median_s == best_l else "",
                "",
            ],
            {"run": f"lammps_{k}", "process_s": proc.as_dict(), "runs": rs},
        )
    snaps = sorted({r["snapshots"] for rs in lam.values() for r in rs})
    t.note(
        "Ours: the whole `python -m taichi_dem SCENE --out TMP --quiet` process (interpreter "
        "start and exit included), split as its summary.json reports it (`startup`: the command "
        "line before the Simulation, `setup`: building it, `compile`: the first step, warm "
        "offline cache, `output`: frames, video, time series, state files); threads: the "
        "default. LAMMPS: the whole process (`lmp` binary, 1 rank without mpiexec, more with "
        "it), its `setup s` the process time outside the run's loop (start, input, data file, "
        f"setup, the restart file), `stepping` the loop less its `Output` section, `output` that "
        f"section (snapshots: {snaps or '-'}, thermo rows). One untimed run of each first, then "
        "the repeats in turns. Ours also draws 111 PNG frames and encodes the MP4, which "
        "LAMMPS's text snapshots do not."
    )
    return t


# ----------------------------------------------------------------------------- the run


def machine_line(mach: dict[str, Any], run: dict[str, Any]) -> str:
    return (
        f"Machine: {mach.get('cpu', '?')}, {mach.get('cpus', '?')} logical CPUs, "
        f"{mach.get('memory_gib', '?')} GiB; Taichi {mach.get('taichi', '?')}, Python "
        f"{mach.get('python', '?')}; {run.get('date', '?')}; commit {run.get('commit', '?')}"
        f"{' (+ local changes)' if run.get('dirty') else ''}; load average (1, 5, 15 min) "
        f"before {_loads(run.get('load_before'))}, after {_loads(run.get('load_after'))}; "
        f"{run.get('seconds', 0):.0f} s; `{run.get('command', '')}`"
    )


def _loads(x: Any) -> str:
    return "/".join(f"{v:.2f}" for v in x) if x else "?"


def stamp(t: Table, load0: float, t0: float, run: dict[str, Any]) -> Table:
    t.run.update(
        {
            "date": time.strftime("%Y-%m-%d %H:%M"),
            "commit": run["commit"],
            "dirty": run["dirty"],
            "quick": run["quick"],
            "load_start": load0,
            "load_end": os.getloadavg()[0],
            "seconds": time.perf_counter() - t0,
        }
    )
    return t


def write_packing149(folder: Path, lmp: str | None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    cmd, env = packing149_command(folder, lmp or "lmp", 1)
    ld = env.get("LD_LIBRARY_PATH")
    print(f"wrote {folder / 'packing149.data'}; run (in {folder}):\n")
    print((f"LD_LIBRARY_PATH={ld} " if ld else "") + " ".join(cmd))


def parse_args() -> argparse.Namespace:
    """The command line, checked (a figure is a median of 3 or more, beds of 2 or more
    particles, two or more tiny sizes for the fit)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=list(DEFAULT_SIZES),
        help="bed sizes, particles (default 1e4 1e5 1e6)",
    )
    ap.add_argument(
        "--tiny-sizes",
        type=int,
        nargs="+",
        default=list(DEFAULT_TINY),
        help="beds of the fixed-cost fit (default 100 300 1000)",
    )
    ap.add_argument("--tiny-steps", type=int, default=2000, help="steps per tiny window")
    ap.add_argument("--repeats", type=int, default=3, help="timed windows per row (>= 3)")
    ap.add_argument(
        "--window",
        type=float,
        default=1e7,
        help="particle-steps per bed window, ours and LAMMPS (at least 20 steps)",
    )
    ap.add_argument("--only", nargs="+", choices=PARTS, default=None, help="these parts only")
    ap.add_argument("--arch", default="cpu", help="our bed rows on this backend (cpu, cuda)")
    ap.add_argument("--cores", type=int, default=None, help="threads of 'all cores'")
    ap.add_argument("--cache", type=Path, default=None, help="bed cache ($TDEM_BED_CACHE)")
    ap.add_argument("--lmp", default=None, help="LAMMPS executable (default: lmp on PATH)")
    ap.add_argument("--no-make", action="store_true", help="missing beds: rows saying so")
    ap.add_argument("--out", type=Path, default=ROOT / "renders" / "bench")
    ap.add_argument(
        "--readme",
        action="store_true",
        help="rewrite the targets block of docs/performance/README.md",
    )
    ap.add_argument(
        "--write-packing149",
        type=Path,
        default=None,
        metavar="DIR",
        help="write in.packing149's data file into DIR, print its command, exit",
    )
    a = ap.parse_args()
    if a.write_packing149:
        return a
    if a.repeats < 3:
        ap.error(f"--repeats {a.repeats}: every figure is a median of at least 3 repeats")
    if any(n < 2 for n in [*a.sizes, *a.tiny_sizes]):
        ap.error("--sizes/--tiny-sizes: a bed needs at least 2 particles")
    if len(set(a.tiny_sizes)) < 2:
        ap.error(f"--tiny-sizes {a.tiny_sizes}: the fit needs two or more sizes")
    return a


def main() -> None:
    a = parse_args()
    import bench_beds as B
    from bench import commit, machine
    from make_beds import cache_dir

    lmp = B.find_lmp(a.lmp)
    if a.write_packing149:
        write_packing149(a.write_packing149, lmp)
        return
    parts = set(a.only or PARTS)
    cores = a.cores or os.cpu_count() or 1
    counts = thread_counts(cores)
    cache = a.cache or cache_dir()
    head, dirty = commit()
    quick = (
        a.sizes != list(DEFAULT_SIZES)
        or a.window < 1e7
        or a.only is not None
        or a.tiny_sizes != list(DEFAULT_TINY)
    )
    run: dict[str, Any] = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "commit": head,
        "dirty": dirty,
        "quick": quick,
        "load_before": os.getloadavg(),
        "command": " ".join(["python benchmarks/targets.py", *sys.argv[1:]]),
        "cache": str(cache),
        "lmp": lmp,
    }
    mach = machine()
    say(machine_line(mach, run))
    if lmp is None:
        say('LAMMPS not found (pip install "lammps[mpi]" or --lmp PATH): its columns stay empty')
    t_start = time.perf_counter()
    tables: dict[str, Table] = {}
    ours = Ours(a.repeats, a.window, cache, a.arch, not a.no_make)
    best: dict[int, float] = {}
    lam: dict[int, dict[int, dict[str, Any]]] = {}

    def part(name: str, make: Any) -> None:
        """Run one part, stamping its tables; a part that fails is reported, the rest run."""
        l0, t0 = os.getloadavg()[0], time.perf_counter()
        try:
            made = make()
        except Exception as exc:  # report it, keep what the other parts measured
            say(f"part {name} failed: {type(exc).__name__}: {exc}")
            run.setdefault("errors", []).append(f"{name}: {type(exc).__name__}: {exc}")
            return
        for t in made:
            tables[t.key] = stamp(t, l0, t0, run)

    def beds() -> list[Table]:
        lam.update(beds_part(ours, a.sizes, lmp, cores, counts))
        return [beds_table(ours, lam, a.sizes, cores), ratios_table(ours, lam, a.sizes),
                scaling_table(ours, lam, a.sizes, counts)]  # fmt: skip

    if parts & {"beds", "float32"}:
        part("copy", lambda: [copy_table(counts, best)])
    if "beds" in parts:
        part("beds", beds)
    if "float32" in parts:
        part("float32", lambda: [float32_part(ours, a.sizes)])
    if "fixed" in parts:
        part("fixed", lambda: [fixed_part(ours, a.tiny_sizes, a.tiny_steps, cores)])
    if "layout" in parts:
        lay = sorted({*a.tiny_sizes, *a.sizes})
        part("layout", lambda: [layout_part(ours, lay, a.tiny_steps, cores)])
    if ours.rows and best:
        tables["ceiling"] = stamp(ceiling_table(ours, best), run["load_before"][0], t_start, run)
    if "e2e" in parts:
        part("e2e", lambda: [e2e_part(a.repeats, lmp, [1, 2] if cores >= 2 else [1])])
    run["load_after"] = os.getloadavg()
    run["seconds"] = time.perf_counter() - t_start
    doc = {
        "rows": [{"key": list(k), **r} for k, r in ours.rows.items()],
        "lammps_beds": lam,
        "machine": mach,
        "run": run,
        "beds": {f"{n}_{p}": b for (n, p), b in ours.beds.items()},
        "tables": {k: t.as_dict() for k, t in tables.items()},
    }
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "targets.json").write_text(json.dumps(doc, indent=1, default=float))
    md = render_targets(doc, level=2)
    (a.out / "targets.md").write_text("# taichi_dem: the targets of issue 28\n\n" + md + "\n")
    print(md)
    print(f"\nwrote {a.out / 'targets.json'} and targets.md ({run['seconds']:.0f} s)")
    if a.readme:
        for page in rewrite_targets_block(doc):
            print(f"rewrote the targets block of {page}")


if __name__ == "__main__":
    main()
