"""Body forces, each compiled only when a scene enables it (see :mod:`.base`).

``ORDER`` is the order in which enabled forces are added to a particle (the sum's rounding).
"""

from __future__ import annotations

from typing import Any

from .base import BodyForce
from .development import DevelopmentField, field_params, waveform
from .drag import StokesDrag
from .gravity import Gravity
from .space_charge import SpaceCharge

REGISTRY: dict[str, type[BodyForce]] = {
    "gravity": Gravity,
    "field": DevelopmentField,
    "drag": StokesDrag,
    "space_charge": SpaceCharge,
}
ORDER = ("gravity", "field", "space_charge", "drag")


def body_force_spec(scene: Any) -> tuple[tuple[str, str], ...]:
    """(name, variant) of each body force the scene enables, in ORDER."""
    f = scene.forces
    on: dict[str, str] = {}
    if f.gravity is not None:
        on["gravity"] = ""
    es = f.electrostatic
    if es is not None and es.enabled:
        from .development import variant_of as field_variant

        on["field"] = field_variant(scene)
    if f.drag is not None:
        on["drag"] = ""
    sc = getattr(f, "space_charge", None)
    if sc is not None and sc.enabled:
        from .space_charge import variant_of

        on["space_charge"] = variant_of(scene)
    return tuple((name, on[name]) for name in ORDER if name in on)


__all__ = ["ORDER", "REGISTRY", "BodyForce", "body_force_spec", "field_params", "waveform"]
