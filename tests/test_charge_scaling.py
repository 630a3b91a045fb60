"""particles.*.charge_scaling: Q/M constant (the paper) or charge proportional to surface."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taichi_dem import load_scene
from taichi_dem.config import scene_warnings
from taichi_dem.generate import build_particles

ROOT = Path(__file__).resolve().parent.parent
TONER = ROOT / "configs" / "toner.yaml"
MANY = ROOT / "configs" / "toner_many.yaml"
RHO = 1100.0


def charges(scene_path: Path, over: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(radius m, mass kg, charge C) of a scene's particles."""
    p = build_particles(load_scene(scene_path, over))
    m = 4.0 / 3.0 * np.pi * p.radius**3 * RHO
    return p.radius, m, p.charge_to_mass * m


def test_surface_scaling_with_one_charge_to_mass():
    """Two sizes (4 and 2.5 um), Q/M = 0.02 C/kg, charge_scaling: surface: q / r^2 is the same
    for every toner and sum q / sum m = 0.02 C/kg (the group's mass-weighted mean Q/M); so the
    small toner carry (4 / 2.5) times the Q/M of the large ones. 'mass' (default) keeps
    Q/M = 0.02 for each. Reference: the definitions, to rounding (1e-12)."""
    r, m, q = charges(TONER, ["particles.0.charge_scaling=surface"])
    k = q / r**2
    assert np.ptp(k) <= 1e-12 * k.mean()
    assert q.sum() / m.sum() == pytest.approx(0.02, rel=1e-12)
    qm = q / m
    assert qm[r < 3e-6].mean() / qm[r > 3e-6].mean() == pytest.approx(4.0 / 2.5, rel=1e-12)
    r0, m0, q0 = charges(TONER, [])
    assert np.allclose(q0 / m0, 0.02, rtol=1e-12, atol=0)


def test_surface_scaling_with_a_distribution():
    """Log-normal radii and normally drawn Q/M X_i (configs/toner_many.yaml), surface scaling:
    q_i / (X_i r_i^2) is one constant and the mass-weighted mean Q/M is that of the drawn
    values, sum m X / sum m. Reference: the same draws with mass scaling (same seed)."""
    r, m, q = charges(MANY, ["particles.0.charge_scaling=surface"])
    r0, m0, q0 = charges(MANY, [])
    x = q0 / m0
    assert np.array_equal(r, r0)
    k = q / (x * r**2)
    assert np.ptp(k) <= 1e-12 * k.mean()
    assert q.sum() / m.sum() == pytest.approx((m0 * x).sum() / m0.sum(), rel=1e-12)


def test_surface_scaling_of_a_list_group():
    """A list group with a group Q/M: the same rule (q ~ r^2, mass-weighted mean Q/M)."""
    over = [
        "particles=[{kind: list, material: toner, charge_to_mass: 0.02, charge_scaling: "
        "surface, items: [{x: 0.0, y: 1.0e-4, radius: 4.0e-6}, {x: 5.0e-5, y: 1.0e-4, "
        "radius: 2.0e-6}]}]",
        "simulation.seed=null",
    ]
    r, m, q = charges(TONER, over)
    assert q[0] / q[1] == pytest.approx(4.0, rel=1e-12)
    assert q.sum() / m.sum() == pytest.approx(0.02, rel=1e-12)


def test_charge_scaling_without_charge_warns():
    """charge_scaling on a group without charge_to_mass has no effect: one warning naming
    both keys (the project's rule: no-effect values warn, conflicts are errors)."""
    over = ["particles.0.charge_to_mass=null", "particles.0.charge_scaling=surface"]
    ws = scene_warnings(load_scene(TONER, over))
    assert len(ws) == 1 and ws[0].startswith(
        "particles.0.charge_scaling: got 'surface', which has no effect with "
        "particles.0.charge_to_mass = null"
    ), ws
