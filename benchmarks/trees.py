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
import time
from pathlib import Path
from typing import Any


def run_worker(
    script: Path,
    tree: Path,
    argv: list[str],
    env: dict[str, str] | None = None,
    prefix: list[str] | None = None,
) -> dict[str, Any]:
    """Run ``script --worker *argv`` on ``tree`` in a new process (under ``prefix``, a
    command such as valgrind, when given); its last stdout line (JSON)."""
    full_env = dict(os.environ, PYTHONPATH=str(tree), **(env or {}))
    cmd = [*(prefix or []), sys.executable, str(script), "--worker", *argv]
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
