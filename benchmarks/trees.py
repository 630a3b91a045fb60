"""What the benchmarks that compare source trees (``before_after.py``, ``ab_trees.py``) share.

A comparison runs each tree in its own process, this benchmark's script with ``--worker`` and
``PYTHONPATH=<tree>``, so the code here runs inside any tree, older ones included: it may use
only the API both the current and the pre-rewrite engine have (``Simulation``, ``advance``,
``taichi_dem.beds``), not ``taichi_dem.timing``, which older trees lack.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _worker_command(
    script: Path,
    tree: Path,
    argv: list[str],
    env: dict[str, str] | None = None,
    prefix: list[str] | None = None,
) -> tuple[list[str], dict[str, str]]:
    """The command line and environment of ``script --worker *argv`` run on ``tree``."""
    full_env = dict(os.environ, PYTHONPATH=str(tree), **(env or {}))
    return [*(prefix or []), sys.executable, str(script), "--worker", *argv], full_env


def run_worker(
    script: Path,
    tree: Path,
    argv: list[str],
    env: dict[str, str] | None = None,
    prefix: list[str] | None = None,
) -> dict[str, Any]:
    """Run ``script --worker *argv`` on ``tree`` in a new process (under ``prefix``, a
    command such as valgrind, when given); its last stdout line (JSON)."""
    cmd, full_env = _worker_command(script, tree, argv, env, prefix)
    r = subprocess.run(cmd, env=full_env, cwd=tree, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{tree}: the worker failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def bed_simulation(n: int, mode: str, threads: int | None, precision: str = "float64") -> Any:
    """The hexagonal bed of ``taichi_dem.beds.bed_particles`` (n particles, seed 0) in the
    given layout, precision and thread count (None: all cores)."""
    from taichi_dem import Simulation
    from taichi_dem.beds import bed_particles, bed_scene

    p, width = bed_particles(n, seed=0)
    scene = bed_scene(width, precision)
    scene["simulation"]["mode"] = mode
    return Simulation(scene, particles=p, threads=threads)


def step_rates(sim: Any, steps: int, repeats: int) -> list[float]:
    """Particle-steps/s of ``repeats`` timed calls of ``sim.advance(steps)``."""
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        sim.advance(steps)
        rates.append(sim.n * steps / (time.perf_counter() - t))
    return rates


def cell(rates: list[float]) -> str:
    """'median (min-max)' of rates in M particle-steps/s."""
    m = statistics.median(rates) / 1e6
    return f"{m:.2f} ({min(rates) / 1e6:.2f}-{max(rates) / 1e6:.2f})"


def serve(sim: Any, steps: int) -> None:
    """Worker side of :func:`lockstep`: after set-up and warm-up, time one ``advance(steps)``
    for every ``go`` line on stdin and answer with its particle-steps/s (JSON)."""
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        t = time.perf_counter()
        sim.advance(steps)
        print(json.dumps({"rate": sim.n * steps / (time.perf_counter() - t)}), flush=True)


def _answer(p: subprocess.Popen, key: str, tree: Path, log: Any) -> Any:
    """The value of ``key`` in the next JSON line of a worker's stdout (Taichi's banner and
    other lines skipped); stops with the worker's stderr if it exits first."""
    assert p.stdout is not None
    for line in p.stdout:
        if line.startswith("{"):
            return json.loads(line)[key]
    p.wait()
    log.seek(0)
    raise SystemExit(f"{tree}: the worker failed:\n{log.read()[-3000:]}")


def lockstep(
    script: Path,
    trees: list[Path],
    argv: list[str],
    rounds: int,
    extra: list[list[str]] | None = None,
) -> list[list[float]]:
    """Stepping rates of several trees taken in turn, for A/B runs on a noisy machine.

    One worker process per tree (``script --worker --lockstep *argv``, ``PYTHONPATH=<tree>``)
    sets up and warms up once and then waits; each round asks every worker in turn for one
    timed segment (:func:`serve`), in reverse order every other round, so the segments that are
    compared ran seconds apart, under the same load of the machine, at the same point of the
    run. ``extra[k]``: arguments for worker k only (after ``argv``; a tree may then appear
    twice, in two layouts). Returns ``rates[round][tree]``; only one worker steps at any
    moment."""
    procs, logs = [], []
    for k, tree in enumerate(trees):
        log = tempfile.TemporaryFile("w+")
        own = extra[k] if extra else []
        cmd, env = _worker_command(script, tree, ["--lockstep", *argv, *own])
        procs.append(subprocess.Popen(cmd, env=env, cwd=tree, stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=log, text=True))  # fmt: skip
        logs.append(log)
    try:
        for p, tree, log in zip(procs, trees, logs):
            _answer(p, "ready", tree, log)
        out = []
        for r in range(rounds):
            row = [0.0] * len(trees)
            order = range(len(trees)) if r % 2 == 0 else reversed(range(len(trees)))
            for k in order:
                assert procs[k].stdin is not None
                procs[k].stdin.write("go\n")
                procs[k].stdin.flush()
                row[k] = _answer(procs[k], "rate", trees[k], logs[k])
            out.append(row)
        return out
    finally:
        for p in procs:
            if p.stdin is not None:
                p.stdin.close()
            p.wait()
        for log in logs:
            log.close()


def ratio_cell(rates: list[list[float]], k: int) -> str:
    """'median (min-max)' of the per-round ratios of tree k to tree 0 (:func:`lockstep`)."""
    r = [row[k] / row[0] for row in rates]
    return f"x{statistics.median(r):.3f} ({min(r):.3f}-{max(r):.3f})"
