"""Shared fixtures: one Taichi CPU runtime per test session, and small scene builders."""

from __future__ import annotations

import copy
import os
from typing import Any

import pytest

from taichi_dem.runtime import init_taichi

#: what the environment promises (comma-separated: vulkan, xvfb, sweep, vtk); .ci/run sets it, so a
#: test that needs one of them fails there instead of skipping
REQUIRED = {w.strip() for w in os.environ.get("TAICHI_DEM_REQUIRE", "").split(",") if w.strip()}


def skip_unless_required(what: str, reason: str) -> None:
    """Skip a test whose dependency is missing, or fail it when TAICHI_DEM_REQUIRE names it."""
    if what in REQUIRED:
        pytest.fail(f"{reason} (TAICHI_DEM_REQUIRE={','.join(sorted(REQUIRED))} requires it)")
    pytest.skip(reason)


GLASS = {"youngs_modulus": 4.9e9, "poisson_ratio": 0.23, "density": 2500.0}
WALL = {"youngs_modulus": 3.9e9, "poisson_ratio": 0.25, "density": 2500.0}
FLOOR = {"kind": "halfplane", "point": [0.0, 0.0], "normal": [0.0, 1.0], "material": "wall"}


@pytest.fixture(scope="session", autouse=True)
def ti_cpu():
    """Taichi on the CPU backend in float64, initialised once for the whole session.

    Tests that need float32 re-initialise through taichi_dem.runtime.init_taichi, which resets
    Taichi only when the precision changes.
    """
    init_taichi("cpu", "float64")
    yield


def scene(
    items: list[dict[str, Any]],
    dt: float,
    steps: int,
    walls: list[dict[str, Any]] | None = None,
    **sections: Any,
) -> dict[str, Any]:
    """A scene dict with explicit particles of material 'glass' and optional walls."""
    s: dict[str, Any] = {
        "name": "test",
        "simulation": {"dt": dt, "steps": steps},
        "materials": {"glass": dict(GLASS), "wall": dict(WALL)},
        "friction": {"glass/glass": 0.25, "glass/wall": 0.17},
        "particles": [{"kind": "list", "material": "glass", "items": copy.deepcopy(items)}],
        "walls": walls or [],
    }
    for k, v in sections.items():
        if isinstance(v, dict) and isinstance(s.get(k), dict):
            s[k].update(v)
        else:
            s[k] = v
    return s


def ten_to_one_pour(**sections: Any) -> dict[str, Any]:
    """150 glass particles of log-normal radii spanning 10:1 (1-10 mm, median 3 mm) poured
    from rest into a 16 cm vessel under gravity (dt 1e-6 s); sections as for scene()."""
    s = scene([], 1e-6, 1, forces={"gravity": [0.0, -9.81]}, **sections)
    s["particles"] = [
        {
            "kind": "pour",
            "count": 150,
            "material": "glass",
            "radius_distribution": {
                "distribution": "lognormal",
                "median": 0.003,
                "sigma": 0.7,
                "min": 0.001,
                "max": 0.01,
            },
            "region": [-0.08, 0.0, 0.08, 0.25],
        }
    ]
    s["vessel"] = {"xmin": -0.08, "xmax": 0.08, "material": "wall"}
    return s
