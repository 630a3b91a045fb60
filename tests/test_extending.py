"""Extending the engine without touching it: the integrator example of docs/design/engine.md."""

from __future__ import annotations

import linecache
import re
from pathlib import Path

import numpy as np
from conftest import scene

from taichi_dem import Simulation, integrate

DOC = Path(__file__).resolve().parent.parent / "docs" / "design" / "engine.md"


def test_the_design_pages_integrator_example_runs_a_scene():
    """The integrator of the design page's 'Extending' section, executed as it stands there,
    registers without touching the engine and runs a scene: a sphere released from rest
    under gravity with Cundall's local damping (alpha = 0.7). In the first step its velocity
    is zero (sign 0: no damping), so symplectic Euler gives v_1 = -g dt; from then on the
    damping force alpha m g opposes the fall, v_n = -g dt - (n - 1)(1 - alpha) g dt, and the
    default integrator's v_n = -n g dt.

    Reference: those closed forms of the discrete scheme (round-off, 1e-12 relative)."""
    code = re.search(r"<!-- example: integrator -->\n```python\n(.*?)```", DOC.read_text(), re.S)
    assert code is not None, "the example block is missing from docs/design/engine.md"
    before = dict(integrate.REGISTRY)
    try:
        src = code.group(1)
        fname = f"<{DOC.name}: integrator example>"  # Taichi reads a func's source by name
        linecache.cache[fname] = (len(src), None, src.splitlines(True), fname)
        exec(compile(src, fname, "exec", dont_inherit=True), {})
        name = "locally_damped_euler"
        assert name in integrate.REGISTRY
        g, dt, n = 9.81, 1e-4, 500
        vy = {}
        for which in (name, "symplectic_euler"):
            s = scene([{"x": 0.0, "y": 1.0, "radius": 0.01}], dt, n,
                      forces={"gravity": [0.0, -g]}, simulation={"integrator": which})  # fmt: skip
            sim = Simulation(s)
            assert sim.structure.integrator == which
            sim.advance(n)
            vy[which] = sim.state()["vy"][0]
        alpha = integrate.REGISTRY[name].ALPHA
        np.testing.assert_allclose(vy[name], -g * dt - (n - 1) * (1 - alpha) * g * dt, rtol=1e-12)
        np.testing.assert_allclose(vy["symplectic_euler"], -n * g * dt, rtol=1e-12)
    finally:
        integrate.REGISTRY.clear()
        integrate.REGISTRY.update(before)
