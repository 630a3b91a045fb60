"""taichi_dem: a 2D discrete element simulator (Kim 2008) in Taichi.

Public API: :func:`load_scene`, :class:`Simulation`, :func:`run_scene`.
"""

from .config import SceneConfig, SceneError, load_scene
from .simulation import BlowUpError, CapacityError, Simulation

__all__ = [
    "BlowUpError",
    "CapacityError",
    "SceneConfig",
    "SceneError",
    "Simulation",
    "load_scene",
]
__version__ = "0.1.0"
