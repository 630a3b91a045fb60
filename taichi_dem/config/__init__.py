"""Scene files: typed, validated scene description with every default in one place.

A scene is a YAML mapping (or a Python dict) that is checked on load into the dataclasses of
:mod:`.scene`. Every key, its SI unit, its default and what it means is declared once, in the
``field(metadata=...)`` of these dataclasses; ``docs/user-guide/scene_keys.md`` is generated
from them (``python -m taichi_dem --schema``).

Errors are :class:`SceneError` and always name the key path, the bad value and what would
be valid.

Modules: :mod:`.yaml_io` (YAML reading), :mod:`.schema` (typed build/convert machinery and
the key reference), :mod:`.scene`, :mod:`.forces` and :mod:`.particles` (the section
dataclasses), :mod:`.validate` and :mod:`.validate_particles` (semantic checks), :mod:`.files`
(scene and CSV files), :mod:`.load` (overrides and :func:`load_scene`).
"""

from .errors import SceneError
from .forces import DragConfig, ElectrostaticConfig, ForcesConfig, SpaceChargeConfig
from .load import (
    apply_overrides,
    load_scene,
    scene_source,
    scene_warnings,
    schema_json,
    schema_markdown,
)
from .particles import Distribution, ParticleGroup
from .scene import (
    ContactConfig,
    DomainConfig,
    MaterialConfig,
    OutputConfig,
    SceneConfig,
    SimulationConfig,
    VesselConfig,
    WallConfig,
)
from .yaml_io import yaml_load

__all__ = [
    "ContactConfig",
    "Distribution",
    "DomainConfig",
    "DragConfig",
    "ElectrostaticConfig",
    "ForcesConfig",
    "MaterialConfig",
    "OutputConfig",
    "ParticleGroup",
    "SceneConfig",
    "SceneError",
    "SimulationConfig",
    "SpaceChargeConfig",
    "VesselConfig",
    "WallConfig",
    "apply_overrides",
    "load_scene",
    "scene_source",
    "scene_warnings",
    "schema_json",
    "schema_markdown",
    "yaml_load",
]
