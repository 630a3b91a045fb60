"""One Taichi runtime per process, (re)initialised only when arch, precision or threads change.

Compiled kernels live as long as the runtime: :func:`generation` counts (re)initialisations so
that caches of compiled kernels (:mod:`taichi_dem.engine`) know when theirs became invalid.
"""

from __future__ import annotations

import os

import numpy as np
import taichi as ti

ARCHS = {
    "cpu": ti.cpu,
    "gpu": ti.gpu,
    "cuda": ti.cuda,
    "vulkan": ti.vulkan,
    "metal": ti.metal,
    "opengl": ti.opengl,
}

_current: tuple | None = None
_generation = 0


def init_taichi(arch: str = "cpu", precision: str = "float64", threads: int | None = None) -> str:
    """Initialise Taichi for arch ('cpu', 'gpu', 'cuda', 'vulkan', ...) and precision.

    Reuses the running runtime when nothing changed (compiled kernels are kept); otherwise
    resets it, which invalidates the arrays of earlier simulations. threads: CPU threads (>= 1;
    None: all cores). Returns the arch in use (Taichi falls back to 'cpu' where the requested
    GPU backend is missing).
    """
    global _current, _generation
    if arch not in ARCHS:
        raise ValueError(f"--arch {arch!r} is not known; valid: {', '.join(ARCHS)}")
    if precision not in ("float32", "float64"):
        raise ValueError(f"precision {precision!r}; valid: float32, float64")
    if threads is not None and (isinstance(threads, bool) or int(threads) < 1):
        raise ValueError(f"--threads {threads!r}; valid: a whole number >= 1")
    key = (arch, precision, threads)
    if _current == key:
        return current_arch()
    if _current is not None:
        ti.reset()
    kwargs = {}
    if threads is not None:
        kwargs["cpu_max_num_threads"] = int(threads)
    ti.init(
        arch=ARCHS[arch],
        default_fp=ti.f32 if precision == "float32" else ti.f64,
        log_level=getattr(ti, os.environ.get("TDEM_TI_LOG", "WARN")),
        # IEEE arithmetic: the fused and parallel layouts give the same result to the bit
        # (fast math lets LLVM contract them differently), at no measured cost on the CPU
        fast_math=False,
        **kwargs,
    )
    _current = key
    _generation += 1
    return current_arch()


def generation() -> int:
    """Number of Taichi (re)initialisations so far in this process (0: none yet)."""
    return _generation


def current_precision() -> str:
    """'float32' or 'float64': the default float type of the running runtime."""
    return "float32" if ti.lang.impl.current_cfg().default_fp == ti.f32 else "float64"


def current_arch() -> str:
    """Name of the backend Taichi is running on."""
    arch = ti.lang.impl.current_cfg().arch
    return str(arch).split(".")[-1]


def numpy_real(precision: str) -> type:
    """numpy float type of a precision name."""
    return np.float32 if precision == "float32" else np.float64


def taichi_real(precision: str) -> object:
    """Taichi float type of a precision name."""
    return ti.f32 if precision == "float32" else ti.f64


def threads_or_cores(threads: int | None) -> int:
    """The CPU threads a runtime initialised with ``threads`` runs (None: all cores)."""
    return int(threads) if threads is not None else (os.cpu_count() or 1)


def cpu_threads() -> int:
    """CPU threads the running runtime may use (before any runtime: the machine's cores)."""
    return threads_or_cores(_current[2] if _current is not None else None)
