"""Packed layout of the per-particle and per-contact device arrays (indices into vectors).

Kernels take Taichi ndarrays as arguments and LLVM cannot prove that they do not alias, so
every array a loop touches costs a pointer reload after each store. Related values are
therefore packed into a few vector arrays, and the per-particle ones are eight components
wide, so that in float64 a particle's record is one aligned 64-byte cache line (two records per
line in float32) and its components sit at constant offsets from one address (LLVM then loads
and computes pairs of them with packed instructions); five-component records straddle lines:

- ``kin[i]`` = (x, y, vx, vy, omega, fx, fy, torque): m, m/s, rad/s, then the force and torque
  sums of the current step (N, N m), which the pair pass adds to and the integration clears;
- ``prop[i]`` = (radius, mass, 1/mass, 1/J, charge, material, 0, 0): m, kg, 1/kg,
  1/(kg m^2), C, the particle's material index (an integer, exact as a float);
- contact tables are flat and slot-major: slot (layer, i, k) is ``(layer * cap + k) * n + i``
  (``Partition.slot``), and each slot's vector ``hist`` starts with the explicit active flag
  (0 or 1) followed by the history slots the contact sub-models declared.
"""

X, Y, VX, VY, W = 0, 1, 2, 3, 4
FX, FY, TQ = 5, 6, 7
N_KIN = 8
RADIUS, MASS, INV_MASS, INV_INERTIA, CHARGE, MATERIAL = 0, 1, 2, 3, 4, 5
N_PROP = 8
ACTIVE = 0  # first component of every contact slot's vector
