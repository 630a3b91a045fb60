"""The engine against an earlier version of itself: set-up and compile of a first and a second
Simulation of the same structure, and stepping speed of the packing scene and a dense bed.

    python benchmarks/before_after.py --baseline ../wt-baseline          # an older checkout
    python benchmarks/before_after.py --baseline ../wt-baseline --bed 100000 --repeats 3
    python benchmarks/before_after.py --baseline ../wt-baseline --ieee   # + a third column

Each tree runs in its own process (``PYTHONPATH=<tree>``, this script with ``--worker``), one
repeat per process, the trees interleaved (before, after, before, ...) so that both see the
same load of the machine, in the same invocation, with the same workloads:

- ``first``: set-up (``Simulation(configs/packing.yaml)``) and compile (its first step),
  with Taichi's offline cache warm (an untimed warm-up process of each tree runs first); then
  ``second``: a second Simulation of the same structure with another dt (0.90-0.91x, drawn
  at random so that no cache holds kernels for it), set-up and first step.
- ``packing``: stepping the paper's packing scene (149 particles, 220,000 steps in one
  ``advance`` call, no output), fused layout, one thread; median of ``--repeats`` processes
  (set-up and compile excluded) with min-max; ``first`` and ``second`` are from the first.
- ``bed``: the hexagonal bed of :func:`taichi_dem.beds.bed_particles` (Table 1 materials,
  Hertz, friction, rotation, gravity) of ``--bed`` particles in float64, fused (1 thread) and
  parallel (all threads): ``--warmup`` steps, then ``--steps`` timed, median of ``--repeats``
  with min-max; contacts per particle (pairs and wall contacts / N) at the end.

``--ieee`` adds a column: the older tree once more with Taichi's ``fast_math`` off (``ti.init``
wrapped in the worker, the tree unchanged). An engine that bakes dt and the material constants
into its kernels gains from fast math (it folds and reassociates around those constants); this
one reads them at run time and runs IEEE arithmetic, so the column separates that part of a
difference from the rest.

Timing is wall clock on a shared machine: compare within one run (10-20 % noise).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import time
from pathlib import Path

from trees import bed_simulation, cell, run_worker, step_rates

HERE = Path(__file__).resolve()
ROOT = HERE.parent.parent


def _force_ieee() -> None:
    """Make every ti.init of this process run with fast_math off (the --ieee column)."""
    import taichi as ti

    init = ti.init

    def ieee_init(*a, **k):  # type: ignore[no-untyped-def]
        k["fast_math"] = False
        return init(*a, **k)

    ti.init = ieee_init


def _worker(args: argparse.Namespace) -> dict:
    if os.environ.get("TDEM_BENCH_IEEE") == "1":
        _force_ieee()
    from taichi_dem import Simulation

    packing = str(ROOT / "configs" / "packing.yaml")
    out: dict = {}
    t0 = time.perf_counter()
    sim = Simulation(packing, threads=1)
    t1 = time.perf_counter()
    sim.advance(1)
    t2 = time.perf_counter()
    # another dt, new to Taichi's offline cache (an engine that bakes dt into its kernels
    # compiles them again; one that reads it at run time compiles nothing)
    dt = sim.scene.simulation.dt * (0.9 + 0.01 * random.random())
    second = Simulation(packing, overrides=[f"simulation.dt={dt!r}"], threads=1)
    t3 = time.perf_counter()
    second.advance(1)
    t4 = time.perf_counter()
    out["first"] = {"setup_s": t1 - t0, "compile_s": t2 - t1}
    out["second"] = {"setup_s": t3 - t2, "compile_s": t4 - t3}
    del second
    if args.quick_only:
        return out
    rates = []
    for _ in range(args.repeats):
        s = Simulation(packing, threads=1)
        s.advance(1)
        t = time.perf_counter()
        s.advance(219_999)
        rates.append(s.n * 219_999 / (time.perf_counter() - t))
    out["packing"] = {"n": s.n, "rates": rates}
    if args.bed:
        for mode, threads in (("fused", 1), ("parallel", None)):
            b = bed_simulation(args.bed, mode, threads)
            b.advance(args.warmup)
            r = step_rates(b, args.steps, args.repeats)
            d = b.diagnostics()
            out[f"bed_{mode}"] = {
                "n": b.n,
                "rates": r,
                "contacts_per_particle": d["contacts"] / b.n,
            }
            del b
    return out


def _run_tree(
    tree: Path, args: argparse.Namespace, quick_only: bool = False, ieee: bool = False
) -> dict:
    argv = ["--repeats", "1", "--bed", str(args.bed), "--warmup", str(args.warmup)]
    argv += ["--steps", str(args.steps)] + (["--quick-only"] if quick_only else [])
    return run_worker(HERE, tree, argv, {"TDEM_BENCH_IEEE": "1" if ieee else "0"})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--baseline", type=Path, help="the older checkout to compare with")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--bed", type=int, default=100_000, help="bed particles (0: no bed rows)")
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument(
        "--ieee", action="store_true", help="add the baseline with fast_math off as a column"
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--quick-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(_worker(args)))
        return
    if args.baseline is None or not (args.baseline / "taichi_dem").is_dir():
        raise SystemExit(f"--baseline: {args.baseline} is not a taichi_dem checkout")
    # name -> (tree, fast math forced off)
    trees = {"before": (args.baseline.resolve(), False)}
    if args.ieee:
        trees["before, IEEE"] = (args.baseline.resolve(), True)
    trees["after"] = (ROOT, False)
    for tree, ieee in trees.values():
        _run_tree(tree, args, quick_only=True, ieee=ieee)  # warms Taichi's offline cache
    # repeats interleaved (before, after, before, ...): all trees see the same machine load
    res: dict = {}
    for rep in range(args.repeats):
        for name, (tree, ieee) in trees.items():
            one = _run_tree(tree, args, ieee=ieee)
            if rep == 0:
                res[name] = one
                continue
            for key, row in one.items():
                if "rates" in row:
                    res[name][key]["rates"] += row["rates"]
    names = list(trees)
    print(f"# engine before ({trees['before'][0]}) and after ({trees['after'][0]})\n")
    print("| | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for key in ("first", "second"):
        for part in ("setup_s", "compile_s"):
            cells = " | ".join(f"{res[nm][key][part]:.2f}" for nm in names)
            print(f"| {key} Simulation {part[:-2]} s | {cells} |")
    rows = [("packing", "packing scene, fused, 1 thread")]
    if args.bed:
        rows += [("bed_fused", f"bed {args.bed:,}, fused, 1 thread")]
        rows += [("bed_parallel", f"bed {args.bed:,}, parallel, all threads")]
    for key, label in rows:
        base = statistics.median(res["before"][key]["rates"])
        cells = []
        for nm in names:
            rates = res[nm][key]["rates"]
            ratio = "" if nm == "before" else f" (x{statistics.median(rates) / base:.2f})"
            cells.append(cell(rates) + ratio)
        extra = ""
        if "contacts_per_particle" in res["after"][key]:
            cpp = " / ".join(f"{res[nm][key]['contacts_per_particle']:.2f}" for nm in names)
            extra = f" (contacts/particle {cpp})"
        print(f"| {label}: M particle-steps/s{extra} | " + " | ".join(cells) + " |")
    print(f"\nmedian of {args.repeats} (min-max); bed: {args.warmup} steps, then {args.steps} "
          "timed per repeat")  # fmt: skip


if __name__ == "__main__":
    main()
