"""Packed layout of the per-particle and per-contact device arrays (indices into vectors).

Kernels take Taichi ndarrays as arguments and LLVM cannot prove that they do not alias, so
every array a loop touches costs a pointer reload after each store. Related values are
therefore packed into a few vector arrays whose records are a power of two wide, so that in
float64 a particle's ``kin`` record is one aligned 64-byte cache line (its ``prop`` record half a
line) and its components sit at constant offsets from one address (LLVM then loads and computes
pairs of them with packed instructions); five-component records straddle lines:

- ``kin[i]`` = (x, y, vx, vy, omega, fx, fy, torque): m, m/s, rad/s, then the force and torque
  sums of the current step (N, N m), which the pair pass adds to and the integration clears;
- ``prop[i]`` = (radius, mass, 1/mass, 1/J): m, kg, 1/kg, 1/(kg m^2), the properties every
  step reads (32 bytes in float64, two records per line);
- ``qmat[i]`` = (charge, material): C and the particle's material index (an integer, exact as a
  float), read only where a scene needs them: by the electric forces, and by the contact law
  when the particles do not all share one material (``Structure.mixed_materials``; otherwise
  the material index is the runtime value ``particle_material``). Every byte a pass streams
  costs on large beds, even bytes it never loads (docs/design/engine.md);
- contact tables are flat and slot-major: slot (layer, i, k) is ``(layer * cap + k) * n + i``
  (``Partition.slot``), and each slot's vector ``hist`` starts with the explicit active flag
  (0 or 1) followed by the history slots the contact sub-models declared.
"""

from typing import Any


class Bundle:
    """The arrays a kernel hands to its ``@ti.func`` pieces, as attributes (built by a plain
    Python call at compile time); ``real``: the float type, which some pieces branch on."""

    def __init__(self, real: Any = None, **arrays: Any) -> None:
        self.real = real
        self.__dict__.update(arrays)

    def but(self, **values: Any) -> "Bundle":
        """The same bundle with these attributes added or replaced (local parameter vectors
        kept in registers, a launch's scalars); a plain Python call at compile time."""
        return Bundle(**{**self.__dict__, **values})


X, Y, VX, VY, W = 0, 1, 2, 3, 4
FX, FY, TQ = 5, 6, 7
N_KIN = 8
RADIUS, MASS, INV_MASS, INV_INERTIA = 0, 1, 2, 3
N_PROP = 4
CHARGE, MATERIAL = 0, 1  # components of qmat
N_QMAT = 2
ACTIVE = 0  # first component of every contact slot's vector
