"""Speed benchmarks of taichi_dem: Markdown tables printed, written to renders/bench/ (bench.md,
bench.json) and, with --readme, into the generated blocks of README.md and
docs/performance/README.md (benchmarks/readme_table.py).

    PYTHONPATH=$PWD python benchmarks/bench.py --quick          # a few minutes
    PYTHONPATH=$PWD python benchmarks/bench.py                  # the full table
    PYTHONPATH=$PWD python benchmarks/bench.py --only beds lammps --readme

Tables (``--only`` picks some; the others are kept from the previous bench.json):

- ``cli``: the packing and toner scenes end to end through ``python -m taichi_dem SCENE
  --out DIR``, split as their ``summary.json`` reports it (startup, setup, compile,
  stepping, output, total), warm offline cache;
- ``api``: the same scenes stepped through the API (setup, compile, stepping apart);
- ``beds``: settled beds (``make_beds.py``, cached outside git) of 1e3-1e6 particles: fused
  layout on 1 thread, parallel on 1 and 2 threads, float64 and float32;
- ``compile``: setup and compile of a first and a second Simulation of the same structure in
  fresh processes, offline cache warm (and off, in the full run);
- ``field``: the 50-term development field, direct and recurrence, ns per particle per step
  and the differences, with the field magnitude measured;
- ``lammps``: LAMMPS (``pip install "lammps[mpi]"``, see benchmarks/lammps/README.md) on the
  same float64 beds, 1 and 2 ranks, both pair styles, and the ratio table ours / LAMMPS per
  core; skipped with a note when LAMMPS is not installed.

Every row is the median of at least 3 repeats with min-max (wall clock,
taichi_dem.timing). Timings on a shared machine are noisy: each table records the load
average at its start and end.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_beds as B  # noqa: E402
import bench_scenes as S  # noqa: E402
import taichi as ti  # noqa: E402
from bench_table import Table, render_document  # noqa: E402
from compile_probe import CASES  # noqa: E402
from make_beds import cache_dir  # noqa: E402
from readme_table import ORDER, rewrite_targets  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
GROUPS = ("cli", "api", "beds", "compile", "field", "lammps")


def machine() -> dict[str, Any]:
    """CPU model, logical CPUs, memory, Taichi and Python versions."""
    cpu = platform.processor() or platform.machine()
    mem = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "memory_gib": mem,
        "taichi": ".".join(map(str, ti.__version__)),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def commit() -> tuple[str, bool]:
    """Short commit of the repository and whether tracked files have local changes."""
    try:
        head = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
        return head, bool(dirty)
    except (OSError, subprocess.CalledProcessError):
        return "?", False


class Runner:
    """Runs table makers, stamping each table with its run (date, load, commit, seconds)."""

    def __init__(self, quick: bool, copy_gbs: float) -> None:
        self.quick = quick
        self.copy_gbs = copy_gbs
        self.head, self.dirty = commit()
        self.tables: dict[str, Table] = {}

    def run(self, make: Any, *args: Any) -> Any:
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        made = make(*args)
        info = {
            "date": time.strftime("%Y-%m-%d %H:%M"),
            "commit": self.head,
            "dirty": self.dirty,
            "quick": self.quick,
            "load_start": load0,
            "load_end": os.getloadavg()[0],
            "copy_GBps": self.copy_gbs,
            "seconds": time.perf_counter() - t0,
            "command": " ".join(sys.argv),
        }
        for t in made if isinstance(made, tuple) else (made,):
            t.run.update(info)
            self.tables[t.key] = t
        return made


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="beds of 1e3 and 1e4, shorter windows")
    ap.add_argument("--only", nargs="+", choices=GROUPS, default=None, help="these tables only")
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="bed sizes (particles)")
    ap.add_argument("--precisions", nargs="+", default=["float64", "float32"],
                    choices=["float64", "float32"])  # fmt: skip
    ap.add_argument("--repeats", type=int, default=3, help="repeats per row (>= 3)")
    ap.add_argument(
        "--window", type=float, default=None,
        help="particle-steps per timed bed window (default 1e7, quick 5e6; at least 20 steps)",
    )  # fmt: skip
    ap.add_argument("--cache", type=Path, default=None, help=f"bed cache ({cache_dir()})")
    ap.add_argument("--lmp", default=None, help="LAMMPS executable (default: lmp on PATH, "
                    "else ~/venv-lammps/bin/lmp)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=ROOT / "renders" / "bench")
    ap.add_argument(
        "--readme",
        action="store_true",
        help="rewrite the bench blocks of README.md and docs/performance/README.md",
    )
    ap.add_argument(
        "--no-make", action="store_true", help="beds missing from the cache: rows saying so"
    )
    a = ap.parse_args()
    if a.repeats < 3:
        ap.error(f"--repeats {a.repeats}: every row is a median of at least 3 repeats")
    sizes = a.sizes or ([1000, 10_000] if a.quick else [1000, 10_000, 100_000, 1_000_000])
    if any(n < 2 for n in sizes):
        ap.error(f"--sizes {sizes}: a bed needs at least 2 particles")
    only = set(a.only or GROUPS)
    cache = a.cache or cache_dir()
    # particle-steps per timed window (ours and LAMMPS), at least 20 steps
    target = a.window or (5e6 if a.quick else 1e7)
    t_start = time.perf_counter()
    gbs_median, gbs = B.copy_bandwidth()
    print(
        f"# taichi_dem benchmarks ({'quick' if a.quick else 'full'}), "
        f"{time.strftime('%Y-%m-%d %H:%M')}, load average {os.getloadavg()}, one-thread "
        f"numpy copy of 512 MiB: {gbs:.1f} GB/s copied, best of 10 (median "
        f"{gbs_median:.1f}); the best is the bandwidth reference of the tables",
        flush=True,
    )
    r = Runner(a.quick, gbs)
    if "cli" in only:
        r.run(S.cli_table, a.repeats)
    if "api" in only:
        r.run(S.api_table, a.repeats)
    if "beds" in only:
        r.run(B.bed_table, sizes, a.precisions, a.repeats, target, cache, gbs, not a.no_make)
    if "compile" in only:
        cases = ("packing", "bed_10000_parallel") if a.quick else CASES
        r.run(S.compile_table, a.repeats, cases, not a.quick)
    if "field" in only:
        npts, launches = (20_000, 5) if a.quick else (100_000, 10)
        r.run(S.field_table, a.repeats, npts, launches, (1, 2))
    if "lammps" in only:
        lammps(r, a, sizes, cache, target)
    mach = machine()
    doc = write(r.tables, a.out, mach)
    this_run = {"machine": mach, "tables": {k: t.as_dict() for k, t in r.tables.items()}}
    print("\n\n# The tables of this run\n\n" + render_document(this_run, ORDER, level=2))
    print(f"\nwrote {a.out / 'bench.md'} and bench.json ({time.perf_counter() - t_start:.0f} s)")
    if a.readme:
        for page in rewrite_targets(doc):
            print(f"rewrote the benchmark block of {page}")


def lammps(r: Runner, a: argparse.Namespace, sizes: list[int], cache: Path, target: float) -> None:
    """LAMMPS on the float64 beds and the ratio table, or a printed note when not installed."""
    lmp = B.find_lmp(a.lmp)
    if lmp is None:
        print(
            '\nLAMMPS not found (no lmp on PATH or in ~/venv-lammps): pip install "lammps[mpi]" '
            "(benchmarks/lammps/README.md) or pass --lmp PATH; LAMMPS tables skipped.",
            flush=True,
        )
        return
    beds = [B.cached_bed(n, "float64", cache, not a.no_make) for n in sizes]
    beds = [b for b in beds if "error" not in b]
    ours: list[dict[str, Any]] = []
    if "beds" in r.tables:
        ours = r.tables["beds"].data
    else:
        old = a.out / "bench.json"
        if old.is_file():
            ours = json.loads(old.read_text()).get("tables", {}).get("beds", {}).get("data", [])
            print(f"(ratios against the bed table of {old})", flush=True)
    r.run(B.lammps_tables, beds, a.repeats, lmp, ours, target, "beds" in r.tables)


def write(tables: dict[str, Table], out: Path, mach: dict[str, Any]) -> dict[str, Any]:
    """Merge the new tables into out/bench.json (tables not run this time are kept) and write
    bench.json and bench.md; returns the document."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench.json"
    doc: dict[str, Any] = {"tables": {}}
    if path.is_file():
        try:
            doc = json.loads(path.read_text())
        except json.JSONDecodeError:
            print(f"({path} unreadable: starting a new one)", flush=True)
    doc["machine"] = mach
    doc.setdefault("tables", {}).update({k: t.as_dict() for k, t in tables.items()})
    path.write_text(json.dumps(doc, indent=1, default=float))
    md = "# taichi_dem benchmarks\n\n" + render_document(doc, ORDER, level=2) + "\n"
    (out / "bench.md").write_text(md)
    return doc


if __name__ == "__main__":
    main()
