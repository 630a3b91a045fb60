"""The interface of a body force (a force on each particle from outside the contacts).

A body force declares its runtime scalars (``params``, ``iparams``) and optionally a block of
the shared runtime array ``aux`` (``aux_values``), and adds ``force(d, i, k, p, time)`` in N to
particle i (k = its kinematics, p = its properties, :mod:`taichi_dem.arrays`). Only the forces
a scene enables are compiled, in the order of
:data:`taichi_dem.forces.ORDER`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..layout import Layout


class BodyForce:
    """Base class: subclasses set name and declarations and implement ``force``."""

    name: ClassVar[str] = ""
    params: ClassVar[tuple[str, ...]] = ()
    iparams: ClassVar[tuple[str, ...]] = ()

    def __init__(self, variant: str = "") -> None:
        self.variant = variant
        #: the scene's Partition (set by the Model before bind): position frames for prepare
        self.part: Any = None

    def declare(self, layout: Layout) -> None:
        aux = (f"aux_{self.name}",) if self.uses_aux else ()
        scratch = tuple(f"x_{self.name}_{k}" for k in "riv") if self.has_prepare else ()
        layout.add(params=self.params, iparams=self.iparams + aux + scratch)

    def bind(self, ns: Any) -> None:
        self.L = ns

    uses_aux: ClassVar[bool] = False
    #: whether the force has a per-step ``prepare(d, time)`` stage (``@ti.func`` with top-level
    #: loops, run once per step before the contacts: e.g. the field of all particles at once,
    #: written to the shared scratch arrays ``xr`` (real), ``xi`` (int), ``xv`` (vec2))
    has_prepare: ClassVar[bool] = False

    def scratch_sizes(self, model: Any) -> tuple[int, int, int]:
        """Elements this force needs in the scratch arrays xr, xi, xv; their offsets are the
        iparams ``x_<name>_r``, ``x_<name>_i``, ``x_<name>_v``."""
        return (0, 0, 0)

    def param_values(self, scene: Any) -> dict[str, float]:
        return {}

    def iparam_values(self, scene: Any) -> dict[str, int]:
        return {}

    def aux_values(self, scene: Any) -> np.ndarray:
        """This force's block of the aux array (float64; cast to the run's precision)."""
        return np.zeros(0)
