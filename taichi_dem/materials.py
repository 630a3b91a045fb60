"""Material constants of the contact law shared by its sub-models (host side).

Effective modulus (Eq. 28): gamma = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j, E* = 1/gamma. The
per-pair columns themselves (E*, K_s/K_n of Eq. 29, mu) are filled by the contact
sub-models that use them (``pair_values`` in :mod:`taichi_dem.contact`).
"""

from __future__ import annotations


def effective_modulus(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """E* = 1 / gamma, gamma = (1 - nu1^2)/E1 + (1 - nu2^2)/E2 (Eq. 28), in Pa."""
    return 1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2)
