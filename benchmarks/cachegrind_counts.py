"""Instructions, branches and simulated cache misses per particle-step, counted, not timed.

    python benchmarks/cachegrind_counts.py ../wt-baseline .
    python benchmarks/cachegrind_counts.py --bed 20000 --ll-kib 2048 ../wt-baseline .

Wall-clock A/B runs on a shared machine move by 10-20 % (benchmarks/ab_trees.py); Valgrind's
cachegrind counts the same run the same way whatever else the machine does. For each tree
(``PYTHONPATH=<tree>``, this script with ``--worker``) it runs the hexagonal bed of
``taichi_dem.beds.bed_particles`` (fused or ``--mode parallel``, one thread, float64) twice
under cachegrind: ``--warmup`` steps, then 0 or ``--steps`` more, and divides the difference by
``--steps x --bed`` particle-steps. Only the JIT code is counted (the functions Valgrind cannot
name, ``???``: Taichi's kernels), so set-up, compilation and Python cancel out. Where the
engine sizes its launches and takes its restore snapshots by the wall clock (which Valgrind
slows about 50x, so that their number would differ from run to run), the worker turns both
off from the start: one launch per ``advance`` call and one snapshot, at the first.
The two runs of a tree must see the same number of table rebuilds, or the script stops.

Caches are simulated (``--l1-kib``, ``--ll-kib``: 8-way, 64-byte lines, no prefetch); the
branch predictor is cachegrind's model. The counts say how much work a step does and how many
lines it misses, not how well the hardware overlaps those misses.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from trees import bed_simulation, run_worker

HERE = Path(__file__).resolve()
#: cachegrind's events, in the order of its --cache-sim=yes --branch-sim=yes output
ROWS = [
    ("Ir", "instructions"),
    ("Bc", "conditional branches"),
    ("Bcm", "  mispredicted"),
    ("Dr", "data reads"),
    ("Dw", "data writes"),
    ("D1mr", "L1 read misses"),
    ("DLmr", "last-level read misses"),
    ("DLmw", "last-level write misses"),
]


def worker(a: argparse.Namespace) -> None:
    import taichi_dem.simulation as simulation

    if hasattr(simulation, "SNAPSHOT_SECONDS"):  # launches and snapshots by the wall clock
        simulation.SNAPSHOT_SECONDS = float("inf")  # one snapshot, at the first launch
    sim = bed_simulation(a.bed, a.mode, 1)
    if hasattr(sim, "_launch_steps"):
        sim._launch_steps = 1 << 30  # one launch per advance call
    sim.advance(a.warmup)
    before = sim.rebuilds
    if a.steps:
        sim.advance(a.steps)
    print(json.dumps({"rebuilds": sim.rebuilds - before}))


def jit_counts(path: Path) -> dict[str, int]:
    """Summed events of the functions cachegrind could not name (fl=??? fn=???)."""
    events: list[str] = []
    total: dict[str, int] = {}
    fl = fn = ""
    for line in path.read_text().splitlines():
        if line.startswith("events:"):
            events = line.split()[1:]
            total = dict.fromkeys(events, 0)
        elif line.startswith("fl="):
            fl = line[3:]
        elif line.startswith("fn="):
            fn = line[3:]
        elif fl == "???" and fn == "???" and line[:1].isdigit():
            for e, v in zip(events, line.split()[1:]):
                total[e] += int(v)
    return total


def counted_run(tree: Path, steps: int, a: argparse.Namespace, out: Path) -> tuple[dict, int]:
    """The JIT code's events of one worker run under cachegrind, and its rebuild count."""
    valgrind = ["valgrind", "--tool=cachegrind", "--cache-sim=yes", "--branch-sim=yes"]
    valgrind += [f"--{c}={kib * 1024},8,64" for c, kib in
                 (("I1", a.l1_kib), ("D1", a.l1_kib), ("LL", a.ll_kib))]  # fmt: skip
    valgrind.append(f"--cachegrind-out-file={out}")
    argv = [f"--bed={a.bed}", f"--mode={a.mode}", f"--warmup={a.warmup}", f"--steps={steps}"]
    res = run_worker(HERE, tree, argv, prefix=valgrind)
    return jit_counts(out), int(res["rebuilds"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trees", nargs="*", help="source trees (folders holding taichi_dem/)")
    ap.add_argument("--bed", type=int, default=100_000, help="particles")
    ap.add_argument(
        "--mode", default="fused", choices=("fused", "parallel"), help="layout (one thread)"
    )
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--steps", type=int, default=40, help="counted steps")
    ap.add_argument("--l1-kib", type=int, default=32)
    ap.add_argument("--ll-kib", type=int, default=512, help="simulated last level (an L2)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a)
        return
    if not a.trees:
        ap.error("name at least one source tree")
    trees = [Path(t).resolve() for t in a.trees]
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [
            (t, s, Path(tmp) / f"{k}_{s}.out") for k, t in enumerate(trees) for s in (0, a.steps)
        ]
        with ThreadPoolExecutor() as pool:
            runs = list(pool.map(lambda j: counted_run(j[0], j[1], a, j[2]), jobs))
    per = a.steps * a.bed
    cols = []
    for k, t in enumerate(trees):
        (c0, r0), (c1, r1) = runs[2 * k], runs[2 * k + 1]
        if r1 != r0:
            raise SystemExit(f"{t}: {r1 - r0} table rebuilds fall in the counted steps; "
                             "choose another --warmup or --steps")  # fmt: skip
        cols.append({e: (c1[e] - c0[e]) / per for e in c0})
    print(f"# per particle-step: bed of {a.bed}, {a.mode}, one thread, float64, "
          f"{a.steps} steps after {a.warmup}; L1 {a.l1_kib} KiB, "
          f"last level {a.ll_kib} KiB (simulated)\n")  # fmt: skip
    print("| | " + " | ".join(str(t) for t in trees) + " |")
    print("|---|" + "---|" * len(trees))
    for e, name in ROWS:
        base = cols[0][e]
        cells = [f"{c[e]:.2f}" + (f" (x{c[e] / base:.2f})" if k and base >= 0.01 else "")
                 for k, c in enumerate(cols)]  # fmt: skip
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
