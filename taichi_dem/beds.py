"""Dense bidisperse beds for benchmarks and tests: a hexagonal stack resting on a floor."""

from __future__ import annotations

import math

import numpy as np

from taichi_dem.generate import ParticleArrays

R_LARGE, R_SMALL = 0.01, 0.005  # m, Table 1


def bed_scene(width: float, precision: str, dt: float = 2.5e-6) -> dict:
    """Table 1 materials in a vessel of the given width (m), gravity on."""
    return {
        "name": "bed",
        "simulation": {"dt": dt, "steps": 1, "precision": precision},
        "materials": {
            "particle": {"youngs_modulus": 4.9e9, "poisson_ratio": 0.23, "density": 2500.0},
            "wall": {"youngs_modulus": 3.9e9, "poisson_ratio": 0.25, "density": 2500.0},
        },
        "friction": {"particle/particle": 0.25, "particle/wall": 0.17},
        "vessel": {"xmin": 0.0, "xmax": width, "material": "wall"},
        "forces": {"gravity": [0.0, -9.81]},
        "particles": [
            {
                "kind": "list",
                "material": "particle",
                "items": [{"x": width / 2, "y": 1.0, "radius": R_LARGE}],
            }
        ],  # replaced by bed_particles
    }


def bed_particles(
    n: int, seed: int = 0, small_fraction: float = 0.3
) -> tuple[ParticleArrays, float]:
    """n particles on a hexagonal lattice of pitch 2 R_LARGE (touching), aspect ~ 2:1 wide.

    A fraction of the sites holds a small particle, which drops into its site's hollow as the
    bed settles. Returns the particles and the vessel width.
    """
    rng = np.random.default_rng(seed)
    pitch = 2.0 * R_LARGE
    nx = max(2, int(math.sqrt(2.0 * n)))
    ny = int(math.ceil(n / nx))
    k = np.arange(nx * ny)[:n]
    row, col = k // nx, k % nx
    x = pitch * (col + 0.5 * (row % 2)) + R_LARGE
    y = R_LARGE + row * pitch * math.sqrt(3) / 2
    r = np.where(rng.random(n) < small_fraction, R_SMALL, R_LARGE)
    y = y - (R_LARGE - r)  # small ones start at the bottom of their site
    width = pitch * (nx + 0.5) + R_LARGE
    z = np.zeros(n)
    qm = np.zeros(n)
    return ParticleArrays(
        x, y, z.copy(), z.copy(), z.copy(), r, np.zeros(n, np.int32), qm, np.zeros(n, np.int32)
    ), width
