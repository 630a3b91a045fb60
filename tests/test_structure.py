"""Kernels compiled once per structure; the engine's module layout."""

from __future__ import annotations

import os
from pathlib import Path

from taichi_dem import Simulation
from taichi_dem.engine import engine_for

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"


def _compiled(sim: Simulation) -> int:
    """Compiled instances of the engine's kernels (Taichi's per-kernel cache)."""
    kernels = (sim.engine.run_fused, sim.engine.step_parallel, sim.engine.diagnostics_kernel)
    return sum(len(k._primal.compiled_kernels) for k in kernels)


def test_second_simulation_of_the_same_structure_compiles_nothing():
    """A second toner Simulation with another dt, roll voltage, frequency, OPC potential,
    field terms, material stiffness, friction and particle count shares the first one's
    engine and compiles no new kernel instance (all those values are runtime data); a
    structural change (Stokes drag switched on) gets an engine of its own.

    Reference: Taichi's per-kernel cache of compiled instances (Kernel.compiled_kernels)."""
    short = ["forces.electrostatic.periods=null", "simulation.steps=200"]
    a = Simulation(TONER, overrides=short)
    a.advance(200)
    a.diagnostics()
    before = _compiled(a)
    b = Simulation(
        TONER,
        overrides=[
            *short,
            "simulation.dt=5e-9",
            "forces.electrostatic.v_high=900.0",
            "forces.electrostatic.frequency=3000.0",
            "forces.electrostatic.v_charge=400.0",
            "forces.electrostatic.n_terms=80",
            "materials.toner.youngs_modulus=9.0e+6",
            "friction.toner/toner=0.1",
            "particles.0.count=30",
        ],
    )
    assert b.engine is a.engine and b.structure == a.structure
    b.advance(200)
    b.diagnostics()
    assert _compiled(b) == before
    c = Simulation(TONER, overrides=[*short, "forces.drag={air_viscosity: 1.81e-5}"])
    assert c.structure != a.structure and c.engine is not a.engine
    assert engine_for(c.structure) is c.engine


def test_auto_layout_picks_parallel_only_with_threads_and_particles_to_share(monkeypatch):
    """``simulation.mode: auto`` follows the rule its schema help states: parallel on GPUs,
    and on CPUs of 2+ threads from PARALLEL_FROM particles (PARALLEL_FROM_STAGED with the
    space charge); fused otherwise. threads=None
    means all cores, as it does for the runtime (init_taichi), so the machine's core count
    decides then.

    Reference: the help text of simulation.mode (config/scene.py) and init_taichi."""
    from taichi_dem import simulation as S

    big, small = S.PARALLEL_FROM, S.PARALLEL_FROM - 1
    assert S.auto_layout("vulkan", 10, 1) == "parallel"
    assert S.auto_layout("cpu", big, 2) == "parallel"
    assert S.auto_layout("cpu", small, 8) == "fused"
    assert S.auto_layout("cpu", 10 * big, 1) == "fused"
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert S.auto_layout("cpu", big, None) == "fused"
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    assert S.auto_layout("cpu", big, None) == "parallel"
    # with the space charge (a kernel per step): from PARALLEL_FROM_STAGED
    staged = S.PARALLEL_FROM_STAGED
    assert staged > big
    assert S.auto_layout("cpu", staged - 1, 2, per_step_stage=True) == "fused"
    assert S.auto_layout("cpu", staged, 2, per_step_stage=True) == "parallel"
    assert S.auto_layout("vulkan", 10, 1, per_step_stage=True) == "parallel"
