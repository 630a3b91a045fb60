"""Setup and compile seconds of a first and a second Simulation, in a fresh process.

    PYTHONPATH=$PWD python benchmarks/compile_probe.py packing     # prints one JSON line
    TI_OFFLINE_CACHE=0 PYTHONPATH=$PWD python benchmarks/compile_probe.py toner   # cold

Measured (wall clock, s): the import of taichi_dem (and Taichi); for the first Simulation of
the case its construction and its first ``advance(1)`` (the compile of the kernels of its
structure); the same for a second Simulation of the same scene with a different runtime value
(``SECOND``: another time step, or another bias voltage for the toner scene; values that do
not change the code are kernel arguments, so its compile should be near zero); and for a third
one after ``taichi_dem.engine.clear_cache()`` (new kernels, compiled again from Taichi's
offline cache when that is on).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = ("packing", "toner", "bed_10000_parallel")
#: the override of the second Simulation of each case (a runtime value, not the structure)
SECOND = {
    "packing": "simulation.dt=2.0e-6",
    "toner": "forces.electrostatic.v_high=1000.0",
    "bed_10000_parallel": "simulation.dt=2.0e-6",
}


def main() -> None:
    t0 = time.perf_counter()
    case = sys.argv[1] if len(sys.argv) > 1 else ""
    if case not in CASES:
        raise SystemExit(f"compile_probe: case {case!r}; valid: {', '.join(CASES)}")
    import taichi_dem
    from taichi_dem import Simulation, engine

    out: dict[str, float | str] = {"case": case, "import_s": time.perf_counter() - t0}
    out["taichi_dem"] = str(Path(taichi_dem.__file__).parent)

    def make(overrides: list[str]) -> Simulation:
        if case == "bed_10000_parallel":
            from taichi_dem.beds import bed_particles, bed_scene
            from taichi_dem.config import load_scene

            p, width = bed_particles(10_000)
            s = bed_scene(width, "float64")
            s["simulation"]["mode"] = "parallel"
            return Simulation(load_scene(s, overrides), particles=p)
        return Simulation(ROOT / "configs" / f"{case}.yaml", overrides)

    out["second_override"] = SECOND[case]
    for label in ("first", "second", "cleared"):
        if label == "cleared":
            engine.clear_cache()
        t = time.perf_counter()
        sim = make([SECOND[case]] if label == "second" else [])
        out[f"{label}_construct_s"] = time.perf_counter() - t
        out[f"{label}_setup_s"] = sim.setup_seconds
        t = time.perf_counter()
        sim.advance(1)
        out[f"{label}_compile_s"] = time.perf_counter() - t
        out["mode"] = sim.mode
        out["particles"] = sim.n
        del sim
    print(json.dumps(out))


if __name__ == "__main__":
    main()
