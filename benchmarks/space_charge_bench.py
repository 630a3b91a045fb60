"""Speed of the toner scene with space charge on and off, and error and cost of the evaluator.

    python benchmarks/space_charge_bench.py                     # N = 1e3, 1e4, 1e5, 1 thread
    python benchmarks/space_charge_bench.py --only-scene        # the scene table alone
    python benchmarks/space_charge_bench.py --sizes 1000 --threads 2 --precision float32

Scene table (first): configs/toner_space_charge.yaml (the paper's gap, 200 um solid image
areas, the dielectric OPC, a DC bias, a supply of about 10 rows on the roll, adhesion, drag,
space charge as rows of point charges) with N toner over round(N / 600) field periods (the
scene's 600 toner per 400 um), stepped by the engine: particle-steps per
second, space charge off (forces.space_charge.enabled: false: same scene, the force not
compiled) and on with the field evaluated every K steps for each --refresh K (default 1 and 2;
the scene file says 8), median of --repeats timed runs, the variants interleaved, after
set-up, compilation (first step) and 200 warm-up steps, which are reported apart; wall clock
and the process's CPU time (time.process_time: on a shared machine the CPU time is what the
step costs, the wall clock also counts waiting for a core; the load average is printed before
and after the table). Layout
'fused' (one thread, what 'auto' picks on a CPU below 4e4 particles or on one thread) unless
--mode parallel.

Scene (like a developed toner scene): gap h = 200 um, periodic box of a whole number of field
periods 2L = 400 um, wide enough for N toner (radii uniform 2.5-4 um, Q/M = 20 uC/g,
1100 kg/m^3, depth D = 8 um): 49 % in a developed layer of three rows on the OPC, 49 % in a
supply of three rows on the roll (8 um cells, centres jittered so discs do not overlap), 2 %
in flight in the gap.  Reference: taichi_dem.strip_field.field_at_particles (float64, all
pairs, copies to 1e-15) on all particles (N <= 2000) or a random sample of --ref-targets.
Then: how much the field changes when every particle moves by delta (the error of a field
refreshed every K steps, delta = v dt K), and same-run yardsticks (a contact step of a
settled bed, the 50-term external field) to compare the cost with.

Columns: method (``cutoff``: near bins only, M = 0, bin width c h; ``near/far``: bins of w
plus M modes for the stated bound; near pairs once per pair unless "per target"; s bins per
cut-off, 1 unless stated), max relative error ``max_i |dE_i| / |E_i|``, the largest
error over the rms field ``max_i |dE_i| / rms|E|``, and ms per evaluation (median of
--repeats after a warm-up call, min-max), also per particle.  Timing is wall clock
(time.perf_counter) on a shared machine: expect 10-20 % noise between runs.
"""

import argparse
import math
import os
import statistics
import time
from functools import partial

import numpy as np

from taichi_dem import strip_field as sf
from taichi_dem.runtime import init_taichi

H = 200e-6
DEPTH = 8e-6
#: toner per 400 um field period in configs/toner_space_charge.yaml
PER_PERIOD = 600


def toner_scene(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """Positions ``(n, 2)`` [m], line charges ``(n,)`` [C/m] and the box period [m]."""
    rng = np.random.default_rng(seed)
    cell = 8e-6
    n_layer = n - max(1, n // 50)
    cols_per_period = int(round(400e-6 / cell))
    periods = max(1, math.ceil(n_layer / (6 * cols_per_period)))
    period = periods * 400e-6
    ncol = periods * cols_per_period
    rows = np.array([4e-6, 12e-6, 20e-6, H - 20e-6, H - 12e-6, H - 4e-6])
    cells = rng.choice(ncol * rows.size, size=n_layer, replace=False)
    r = rng.uniform(2.5e-6, 4e-6, n)
    slack = 0.5 * cell - r[:n_layer]
    x = (cells % ncol + 0.5) * cell + rng.uniform(-1, 1, n_layer) * slack
    y = rows[cells // ncol] + rng.uniform(-1, 1, n_layer) * slack
    n_fly = n - n_layer
    x = np.concatenate([x, rng.uniform(0, period, n_fly)])
    y = np.concatenate([y, rng.uniform(30e-6, H - 30e-6, n_fly)])
    q = sf.toner_charge_C(r, 1100.0, 0.02)
    return np.column_stack([x, y]), sf.line_charge_C_per_m(q, DEPTH), period


def time_it(fn, repeats: int) -> tuple[float, float, float]:
    """Median, min, max wall time [s] of ``fn()`` over ``repeats`` calls after a warm-up."""
    import taichi as ti

    fn()  # warm-up (compiles on the first call)
    ti.sync()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ti.sync()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts), max(ts)


def method_rows(quick: bool) -> list[tuple[str, float, int, int, bool, str]]:
    """(name, cut-off w [m], modes M, n_sub, symmetric, label) of the rows to measure."""
    from taichi_dem.space_charge import modes_for_tolerance

    rows: list[tuple[str, float, int, int, bool, str]] = []
    for c in (0.5, 1.0, 2.0) if not quick else (1.0,):
        rows.append(("cutoff", c * H, 0, 1, True, f"w = {c:g} h"))
    for w in (10e-6, 20e-6, 30e-6) if not quick else (20e-6,):
        for tol in (1e-2, 1e-4, 1e-6):
            m = modes_for_tolerance(H, w, tol)
            label = f"w = {w * 1e6:g} um, M = {m} (bound {tol:g})"
            rows.append(("near/far", w, m, 1, True, label))
    if not quick:
        m = modes_for_tolerance(H, 20e-6, 1e-4)
        label = f"w = 20 um, M = {m} (bound 0.0001)"
        rows.append(("near/far, s = 2", 20e-6, m, 2, True, label))
        rows.append(("near/far, per target", 20e-6, m, 1, False, label))
    return rows


class Arrays:
    """Taichi ndarrays of one scene in the runtime's precision."""

    def __init__(self, xy: np.ndarray, lam: np.ndarray, precision: str) -> None:
        import taichi as ti

        real = ti.f64 if precision == "float64" else ti.f32
        self.np_real = np.float64 if precision == "float64" else np.float32
        vec2 = ti.types.vector(2, real)
        n = lam.size
        self.pos = ti.ndarray(vec2, n)
        self.pos.from_numpy(xy.astype(self.np_real))
        self.lam = ti.ndarray(real, n)
        self.lam.from_numpy(lam.astype(self.np_real))
        self.out = ti.ndarray(vec2, n)

    def run(self, field) -> None:
        field.evaluate(self.pos, self.lam, self.out)


def error_cost_table(args: argparse.Namespace) -> None:
    from taichi_dem.space_charge import SpaceChargeField

    print(
        f"\nspace-charge field, {args.precision}, {args.threads} thread(s), "
        f"ms per evaluation: median of {args.repeats} (min-max)\n"
    )
    print("| N | box | method | cut-off | max rel err | max err / rms E | ms per eval | us/part. |")
    print("|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        xy, lam, period = toner_scene(n)
        geom = sf.StripGeometry(H, period)
        targets = np.arange(n)
        if n > 2000:
            rng = np.random.default_rng(1)
            targets = np.sort(rng.choice(n, args.ref_targets, replace=False))
        t0 = time.perf_counter()
        ref = sf.field_at_particles(xy, lam, geom, targets=targets)
        t_ref = time.perf_counter() - t0
        mag = np.linalg.norm(ref, axis=1)
        rms = math.sqrt(float(np.mean(mag**2)))
        arr = Arrays(xy, lam, args.precision)
        for name, w, m, n_sub, sym, label in method_rows(args.quick):
            if int(n_sub * period // w) < 2 * n_sub + 1:
                continue
            f = SpaceChargeField(n, H, period, w, m, n_sub=n_sub, symmetric=sym)
            med, lo, hi = time_it(partial(arr.run, f), args.repeats)
            err = np.linalg.norm(arr.out.to_numpy().astype(np.float64)[targets] - ref, axis=1)
            print(
                f"| {n} | {period * 1e3:g} mm | {name} | {label} | {np.max(err / mag):.1e} | "
                f"{np.max(err) / rms:.1e} | {med * 1e3:.2f} ({lo * 1e3:.2f}-{hi * 1e3:.2f}) | "
                f"{med / n * 1e6:.3f} |",
                flush=True,
            )
        print(f"\n(reference: {targets.size} of {n} particles in {t_ref:.1f} s)\n", flush=True)


def staleness_table(args: argparse.Namespace) -> None:
    """How much the field changes when every particle moves by ``delta`` in a random
    direction: the error of a field refreshed only every K steps, with ``delta = v dt K``."""
    from taichi_dem.space_charge import SpaceChargeField, modes_for_tolerance

    n = args.stale_n
    xy, lam, period = toner_scene(n)
    m = modes_for_tolerance(H, 20e-6, 1e-10)
    f = SpaceChargeField(n, H, period, 20e-6, m)
    arr = Arrays(xy, lam, args.precision)
    arr.run(f)
    e0 = arr.out.to_numpy().astype(np.float64)
    mag = np.linalg.norm(e0, axis=1)
    rms = math.sqrt(float(np.mean(mag**2)))
    rng = np.random.default_rng(2)
    phi = rng.uniform(0, 2 * math.pi, n)
    print(f"\nfield change after a displacement delta of every particle (N = {n})\n")
    print("| delta | max |dE| / |E| | max |dE| / rms E | rms |dE| / rms E |")
    print("|---|---|---|---|")
    for delta in (1e-9, 1e-8, 1e-7, 1e-6):
        moved = xy + delta * np.column_stack([np.cos(phi), np.sin(phi)])
        arr.pos.from_numpy(moved.astype(arr.np_real))
        arr.run(f)
        de = np.linalg.norm(arr.out.to_numpy().astype(np.float64) - e0, axis=1)
        print(
            f"| {delta * 1e9:g} nm | {np.max(de / mag):.1e} | {np.max(de) / rms:.1e} | "
            f"{math.sqrt(float(np.mean(de**2))) / rms:.1e} |",
            flush=True,
        )


def step_reference_table(args: argparse.Namespace) -> None:
    """Same-run yardsticks: one contact step of a settled Table 1 bed of N particles (this
    tree's engine, 'parallel' layout; 'fused' is faster for beds) and the 50-term external
    field (Eqs. 32-38, recurrence) at N toner positions, in us per particle."""
    from taichi_dem import Simulation
    from taichi_dem import electrostatics as es
    from taichi_dem.beds import bed_particles, bed_scene

    n = args.step_n
    print(f"\nyardsticks in the same run (N = {n}, {args.threads} thread(s))\n")
    print("| what | us per particle (median of 3, min-max) |")
    print("|---|---|")
    p, width = bed_particles(n)
    scene = bed_scene(width, args.precision)
    scene["simulation"]["mode"] = "parallel"
    sim = Simulation(scene, particles=p, arch="cpu", threads=args.threads)
    sim.advance(3000)  # settle
    steps = 200
    med, lo, hi = time_it(partial(sim.advance, steps), args.repeats)
    c = sim.diagnostics()["contacts"] / n
    k = 1e6 / (n * steps)
    print(f"| contact step, settled bed, {c:.2f} contacts/particle | {med * k:.3f} "
          f"({lo * k:.3f}-{hi * k:.3f}) |")  # fmt: skip
    xy, _, _ = toner_scene(n)
    xs = np.mod(xy[:, 0], 400e-6) - 200e-6
    run = partial(es.field_on_points, xs, xy[:, 1], -300.0, es.PAPER_FIELD_PARAMS)
    med, lo, hi = time_it(run, args.repeats)
    k = 1e6 / n
    print(f"| external field, 50 terms (recurrence) | {med * k:.3f} ({lo * k:.3f}-{hi * k:.3f}) |")


def scene_table(args: argparse.Namespace) -> None:
    """Particle-steps per second of the toner scene, space charge off and on (for each
    --refresh K), the variants' timed runs interleaved (see top)."""
    from pathlib import Path

    from taichi_dem import Simulation

    base = Path(__file__).resolve().parent.parent / "configs" / "toner_space_charge.yaml"
    print(f"\nload average (1, 5, 15 min) before the scene table: {os.getloadavg()}")
    print(
        f"\ntoner scene ({base.name}), {args.precision}, layout {args.mode}, "
        f"{args.threads} thread(s): particle-steps/s, median of {args.repeats} (min-max), "
        "the variants' repeats interleaved\n"
    )
    print("| N | box | space charge | set-up s | compile s | steps timed | particle-steps/s | "
          "us per particle-step | CPU us per particle-step |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    variants: list[int] = [0, *args.refresh]  # 0: off, K: on, evaluated every K steps
    rates: dict[tuple[int, int], float] = {}
    cpu: dict[tuple[int, int], float] = {}
    for n in args.scene_sizes:
        periods = max(1, round(n / PER_PERIOD))
        half = periods * 200e-6
        steps = max(20, int(2e6 / n))
        sims, setup = {}, {}
        for k in variants:
            over = [
                f"particles.0.count={n}",
                f"domain.xmin={-half}",
                f"domain.xmax={half}",
                f"particles.0.x_range=[{-half}, {half}]",
                f"simulation.precision={args.precision}",
                f"simulation.mode={args.mode}",
                *(
                    ("forces.space_charge.enabled=false", "forces.space_charge.refresh_every=null")
                    if k == 0
                    else (f"forces.space_charge.refresh_every={k}",)
                ),
            ]
            t0 = time.perf_counter()
            sim = Simulation(base, overrides=over, threads=args.threads)
            t1 = time.perf_counter()
            sim.advance(1)
            t2 = time.perf_counter()
            sim.advance(200)
            sims[k], setup[k] = sim, (t1 - t0, t2 - t1)
        ts: dict[int, list[float]] = {k: [] for k in variants}
        tc: dict[int, list[float]] = {k: [] for k in variants}
        for _ in range(args.repeats):
            for k in variants:
                t, c = time.perf_counter(), time.process_time()
                sims[k].advance(steps)
                ts[k].append(time.perf_counter() - t)
                tc[k].append(time.process_time() - c)
        for k in variants:
            rate = [n * steps / x for x in ts[k]]
            med = statistics.median(rate)
            rates[(n, k)] = med
            per = [1e6 * x / (n * steps) for x in tc[k]]
            cpu[(n, k)] = statistics.median(per)
            label = "off" if k == 0 else f"on, every {k} step{'s' if k > 1 else ''}"
            print(
                f"| {n} | {2 * half * 1e3:g} mm | {label} | {setup[k][0]:.1f} | "
                f"{setup[k][1]:.1f} | {steps} | {med:.3g} ({min(rate):.3g}-{max(rate):.3g}) | "
                f"{1e6 / med:.3f} | {cpu[(n, k)]:.3f} ({min(per):.3f}-{max(per):.3f}) |",
                flush=True,
            )
        del sims
    print(f"\nload average (1, 5, 15 min) after the scene table: {os.getloadavg()}")
    for n in args.scene_sizes:
        for k in args.refresh:
            print(f"N = {n}: on (every {k}) / off cost ratio {rates[(n, 0)] / rates[(n, k)]:.2f} "
                  f"(CPU time: {cpu[(n, k)] / cpu[(n, 0)]:.2f})")  # fmt: skip
    sizes = sorted(args.scene_sizes)
    if len(sizes) > 1:
        for k in variants:
            a, b = sizes[0], sizes[-1]
            per = [1e6 / rates[(n, k)] for n in (a, b)]
            label = "off" if k == 0 else f"on (every {k})"
            print(f"space charge {label}: cost per particle-step grows "
                  f"{per[1] / per[0]:.2f}x from N = {a} to {b} (CPU time: "
                  f"{cpu[(b, k)] / cpu[(a, k)]:.2f}x; 1.00: linear)")  # fmt: skip


def refresh_error_table(args: argparse.Namespace) -> None:
    """The error of a field kept between refreshes, measured in the scene (not estimated): the
    scene (as the scene table's, all physics on) with the field every step, run for
    --stale-steps steps into the v_high part (toner lifting off and in flight); then, from a
    state, the field the engine evaluates j steps later against the one it evaluated at the
    state (with refresh_every K the force lags by up to K - 1 steps). Columns: the lag j, the
    rms and largest change over all toner and over the toner moving faster than 1 m/s, in
    units of the rms field."""
    from pathlib import Path

    from taichi_dem import Simulation

    base = Path(__file__).resolve().parent.parent / "configs" / "toner_space_charge.yaml"
    n = args.stale_scene_n
    periods = max(1, round(n / PER_PERIOD))
    half = periods * 200e-6
    over = [
        f"particles.0.count={n}", f"domain.xmin={-half}", f"domain.xmax={half}",
        f"particles.0.x_range=[{-half}, {half}]", f"simulation.precision={args.precision}",
        "forces.space_charge.refresh_every=1",
    ]  # fmt: skip
    sim = Simulation(base, overrides=over, threads=args.threads)
    sim.advance(args.stale_steps)
    print(f"\nfield kept j steps against the one evaluated then ({base.name}, N = {n}, after "
          f"{args.stale_steps} steps = {args.stale_steps * sim.scene.simulation.dt * 1e6:g} us, "
          "the field every step)\n")  # fmt: skip
    print("| lag j (refresh_every K = j + 1) | rms dE / rms E | max dE / rms E | moving toner: "
          "rms dE / rms E | max dE / rms E |")  # fmt: skip
    print("|---|---|---|---|---|")
    state = sim.save_state()
    v = np.hypot(*sim.kinematics()[:, 2:4].T)
    sim.advance(1)  # the field evaluated from the state
    e0 = sim.st.fcache.to_numpy().astype(np.float64)
    moving = v > 1.0
    rms = math.sqrt(float(np.mean(np.sum(e0**2, axis=1))))
    for lag in (1, 3, 7):
        sim.load_state(state)
        sim.advance(lag + 1)  # the field of step t0 + lag (evaluated at its start)
        e = sim.st.fcache.to_numpy().astype(np.float64)
        de = np.hypot(*(e - e0).T)
        mv = de[moving] if moving.any() else np.zeros(1)
        print(f"| {lag} (K = {lag + 1}) | {math.sqrt(float(np.mean(de**2))) / rms:.1e} | "
              f"{de.max() / rms:.1e} | {math.sqrt(float(np.mean(mv**2))) / rms:.1e} | "
              f"{mv.max() / rms:.1e} |", flush=True)  # fmt: skip
    print(f"\n({int(moving.sum())} of {n} toner faster than 1 m/s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--precision", default="float64", choices=["float64", "float32"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ref-targets", type=int, default=1000)
    ap.add_argument("--stale-n", type=int, default=10000, help="N of the staleness table (0: skip)")
    ap.add_argument("--step-n", type=int, default=10000, help="N of the yardsticks (0: skip)")
    ap.add_argument("--quick", action="store_true", help="fewer method rows")
    ap.add_argument("--scene-sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--mode", default="fused", choices=["fused", "parallel"])
    ap.add_argument(
        "--refresh", type=int, nargs="+", default=[1, 2], help="refresh_every K of the 'on' rows"
    )
    ap.add_argument("--only-scene", action="store_true", help="the scene table alone")
    ap.add_argument("--stale-scene-n", type=int, default=10000,
                    help="N of the refresh-error table (0: skip)")  # fmt: skip
    ap.add_argument("--stale-steps", type=int, default=3000,
                    help="steps before the refresh-error table's state")  # fmt: skip
    args = ap.parse_args()
    init_taichi("cpu", args.precision, threads=args.threads)
    scene_table(args)
    if args.stale_scene_n:
        refresh_error_table(args)
    if args.only_scene:
        return
    error_cost_table(args)
    if args.stale_n:
        staleness_table(args)
    if args.step_n:
        step_reference_table(args)


if __name__ == "__main__":
    main()
