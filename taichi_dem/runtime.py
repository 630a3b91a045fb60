"""One Taichi runtime per process, (re)initialised only when arch, precision or threads change."""

from __future__ import annotations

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


def init_taichi(arch: str = "cpu", precision: str = "float64", threads: int | None = None) -> str:
    """Initialise Taichi for arch ('cpu', 'gpu', 'cuda', 'vulkan', ...) and precision.

    Reuses the running runtime when nothing changed (compiled kernels are kept); otherwise
    resets it, which invalidates fields of earlier simulations. Returns the arch in use
    (Taichi falls back to 'cpu' where the requested GPU backend is missing).
    """
    global _current
    if arch not in ARCHS:
        raise ValueError(f"--arch {arch!r} is not known; valid: {', '.join(ARCHS)}")
    if precision not in ("float32", "float64"):
        raise ValueError(f"precision {precision!r}; valid: float32, float64")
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
        log_level=ti.WARN,
        **kwargs,
    )
    _current = key
    return current_arch()


def current_arch() -> str:
    """Name of the backend Taichi is running on."""
    arch = ti.lang.impl.current_cfg().arch
    return str(arch).split(".")[-1]
