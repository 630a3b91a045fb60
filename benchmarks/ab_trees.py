"""Interleaved A/B of the stepping speed of two or more source trees (checkouts) of the engine.

    python benchmarks/ab_trees.py --rounds 3 --kind packing ../wt-baseline .
    python benchmarks/ab_trees.py --kind bed100000 --steps 100 ../wt-baseline .
    python benchmarks/ab_trees.py --kind packsettled --steps 60000 --repeats 3 A B C

Each round runs every tree once, in order, each in its own process (``PYTHONPATH=<tree>``,
this script with ``--worker``), so that all trees see the same load of the machine. A worker
builds the scene, steps the warm-up (untimed: set-up, compile, and for ``packsettled`` the
pour), then times ``--repeats`` calls of ``advance(--steps)``. Kinds (both the current and
the pre-rewrite API):

- ``packing``: configs/packing.yaml from its start (``--steps 220000``: the whole scene);
- ``packsettled``: the same after 160,000 steps of warm-up (the settled bed);
- ``bedN``: the hexagonal bed of :func:`taichi_dem.beds.bed_particles` of N particles
  (200 steps of warm-up), ``--mode`` fused or parallel, ``--threads``.

Prints per tree the median particle-steps/s of all repeats with min-max and the ratio to the
first tree. Timing is wall clock on a shared machine: compare within one run.

``--lockstep`` (for machines whose speed swings within seconds, as the shared ones here do:
one tree's rate moved 12-19 M/s from one 100-step segment of the 1e5 bed to the next) keeps
one process per tree for the whole run and takes ``--rounds x --repeats`` timed segments of
``--steps`` steps in turn, A B, B A, A B, ... (:func:`trees.lockstep`): compared segments ran
seconds apart, at the same point of the run (a bed that is still settling changes its load
as it goes). It prints each tree's median rate and, per tree after the first, the median and
range of its per-segment ratios to the first tree.

    python benchmarks/ab_trees.py --lockstep --rounds 40 --kind bed100000 --steps 100 A B

With ``--lockstep`` a tree may carry its own layout, ``TREE@MODE:THREADS`` (for example
``A@fused:1 B@parallel:2``: each engine's default layout for the 1e5 bed on this 2-core CPU,
or one tree in two layouts); the others run ``--mode`` and ``--threads``.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from trees import bed_simulation, cell, lockstep, ratio_cell, run_worker, serve, step_rates

HERE = Path(__file__).resolve()


def worker(a: argparse.Namespace) -> None:
    import taichi_dem
    from taichi_dem import Simulation

    root = taichi_dem.__file__.rsplit("/taichi_dem/", 1)[0]
    if a.kind in ("packing", "packsettled"):
        sim = Simulation(root + "/configs/packing.yaml", threads=a.threads)
        warm = 160_000 if a.kind == "packsettled" else 1
    elif a.kind.startswith("bed"):
        sim = bed_simulation(int(a.kind[3:]), a.mode, a.threads, a.precision)
        warm = 200
    else:
        raise SystemExit(f"--kind {a.kind!r}; valid: packing, packsettled, bedN")
    sim.advance(warm)
    if a.lockstep:
        serve(sim, a.steps)
    else:
        print(json.dumps({"rates": step_rates(sim, a.steps, a.repeats)}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trees", nargs="*", help="source trees (folders holding taichi_dem/)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--kind", default="packing")
    ap.add_argument("--steps", type=int, default=220_000)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--mode", default="fused", choices=("fused", "parallel"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--precision", default="float64", choices=("float32", "float64"))
    ap.add_argument(
        "--lockstep",
        action="store_true",
        help="one process per tree for the whole run, timed segments taken in turn",
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a)
        return
    if len(a.trees) < 1:
        ap.error("give at least one tree")
    args = [f"--{k}={getattr(a, k)}" for k in ("kind", "steps", "repeats", "mode", "threads")]
    args.append(f"--precision={a.precision}")
    if a.lockstep:
        trees, extra = [], []
        for t in a.trees:
            path, _, layout = t.partition("@")
            trees.append(Path(path).resolve())
            if layout:
                mode, _, threads = layout.partition(":")
                if mode not in ("fused", "parallel") or not threads.isdigit():
                    ap.error(f"{t!r}: a layout is @MODE:THREADS, e.g. @parallel:2")
                extra.append([f"--mode={mode}", f"--threads={threads}"])
            else:
                extra.append([])
        rates = lockstep(HERE, trees, args, a.rounds * a.repeats, extra)
        layouts = "layouts as named" if any(extra) else f"{a.mode}, {a.threads} thread(s)"
        print(f"{a.kind}, {layouts}, lockstep, {len(rates)} segments "
              f"of {a.steps} steps per tree")  # fmt: skip
        for k, t in enumerate(a.trees):
            ratio = f"  {ratio_cell(rates, k)} per segment" if k else ""
            print(f"{t:40s} {cell([row[k] for row in rates])} M/s{ratio}")
        return
    res: dict[str, list[float]] = {t: [] for t in a.trees}
    for _ in range(a.rounds):
        for t in a.trees:
            res[t] += run_worker(HERE, Path(t).resolve(), args)["rates"]
    base = statistics.median(res[a.trees[0]])
    print(f"{a.kind}, {a.mode}, {a.threads} thread(s), {a.rounds} rounds x {a.repeats}")
    for t in a.trees:
        v = res[t]
        print(f"{t:40s} {cell(v)} M/s  x{statistics.median(v) / base:.3f}")


if __name__ == "__main__":
    main()
