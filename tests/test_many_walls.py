"""Many walls: the curved hopper of configs/hopper.yaml (two polylines of 100 segments)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taichi_dem import Simulation

ROOT = Path(__file__).resolve().parent.parent
HOPPER = ROOT / "configs" / "hopper.yaml"


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) distance from points p (n, 2) to segments a -> b (m, 2), by projection."""
    ab = b - a
    t = ((p[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None]
    c = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - c, axis=-1)


@pytest.mark.slow
def test_hopper_of_200_segments_compiles_like_a_box_and_pours_without_tunnelling():
    """The hopper's 200 segments are runtime data: its Structure equals that of the same
    physics with 4 walls, so they share one compiled engine. Poured for 0.6 s (30,000 steps),
    beads fill the funnel and drain through the orifice, and at every sample (every 1,000
    steps) no bead is deeper than 15 % of its radius in any segment (brute-force distance to
    all 200 segments), every bead above the orifice is inside the funnel (between the two
    polylines), and none is below the floor: nothing tunnelled.

    Reference: an independent point-segment distance over all particles and segments
    (numpy), and the funnel's inside from its own polyline vertices."""
    box = [
        "walls=[{kind: halfplane, point: [0, 0], normal: [0, 1], material: steel}, "
        "{kind: halfplane, point: [-0.2, 0], normal: [1, 0], material: steel}, "
        "{kind: halfplane, point: [0.2, 0], normal: [-1, 0], material: steel}, "
        "{kind: segment, p0: [-0.1, 0.3], p1: [0.1, 0.3], material: steel}]"
    ]
    sim = Simulation(HOPPER)
    assert sim.walls.n == 203 and int((sim.walls.group >= 0).sum()) == 200
    assert Simulation(HOPPER, overrides=box).engine is sim.engine
    scene = sim.scene
    left = np.array(scene.walls[0].points)
    right = np.array(scene.walls[1].points)
    segs = np.concatenate([left, right])
    a = np.concatenate([left[:-1], right[:-1]])
    b = np.concatenate([left[1:], right[1:]])
    r = sim.particles.radius
    y_orifice = left[:, 1].min()
    drained = 0
    for _ in range(30):
        sim.advance(1000)
        k = sim.kinematics()
        p = k[:, :2]
        depth = r[:, None] - _segment_distance(p, a, b)
        assert depth.max() < 0.15 * r.min(), depth.max()
        above = p[:, 1] > y_orifice + 1e-9
        xl = np.interp(p[above, 1], left[::-1, 1], left[::-1, 0])
        xr = np.interp(p[above, 1], right[::-1, 1], right[::-1, 0])
        inside_rim = p[above, 1] < segs[:, 1].max()
        assert np.all((p[above, 0] > xl) & (p[above, 0] < xr) | ~inside_rim)
        assert np.all(p[:, 1] > 0.0)
        drained = int((p[:, 1] < y_orifice).sum())
    held = int(((k[:, 1] > y_orifice) & (k[:, 1] < 0.4)).sum())
    assert drained > 20 and held > 50
