"""Contact laws as sub-models by role (see :mod:`taichi_dem.contact.model`).

``REGISTRY`` maps (role, name) to the sub-model class; :func:`contact_spec` reads which one a
scene selects for each role. A new sub-model is one module plus its lines here and its scene key.
"""

from __future__ import annotations

from typing import Any

from .adhesion import DMTAdhesion
from .base import MaterialPair, SubModel
from .damping import ViscousDamping, damping_ratio
from .model import ROLES, ContactModel, ContactSpec
from .normal import HertzNormal, LinearNormal
from .rolling import ElasticPlasticRolling
from .tangential import MindlinTangential, PaperTangential

REGISTRY: dict[tuple[str, str], type[SubModel]] = {
    ("normal", "hertz"): HertzNormal,
    ("normal", "linear"): LinearNormal,
    ("damping", "viscous"): ViscousDamping,
    ("tangential", "paper"): PaperTangential,
    ("tangential", "mindlin"): MindlinTangential,
    ("rolling", "epsd"): ElasticPlasticRolling,
    ("adhesion", "dmt"): DMTAdhesion,
}


def _tangential(c: Any) -> str | None:
    t = c.tangential
    if t is False or t is None:
        return None
    if t is True:
        return "paper"
    return str(getattr(t, "stiffness", "paper"))


def contact_spec(scene: Any) -> ContactSpec:
    """The sub-model chosen for each role by a scene's ``contact`` section."""
    c = scene.contact
    damping_on = c.damping != "none" and not (c.damping == "restitution" and c.restitution == 1.0)
    return ContactSpec(
        normal=c.normal,
        damping="viscous" if damping_on else None,
        tangential=_tangential(c),
        rolling=getattr(getattr(c, "rolling", None), "model", None),
        adhesion=getattr(getattr(c, "adhesion", None), "model", None),
        rotation=bool(c.rotation),
    )


__all__ = [
    "REGISTRY",
    "ROLES",
    "ContactModel",
    "ContactSpec",
    "MaterialPair",
    "SubModel",
    "contact_spec",
    "damping_ratio",
]
