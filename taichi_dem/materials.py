"""Material-pair tables of the contact law (Eqs. 27-29), computed on the host.

Effective modulus (Eq. 28): gamma = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j, E* = 1/gamma.
Hertz tangent stiffness in overlap form (Eq. 26 with Eq. 27): K_n = A (F Delta)^(1/3) / gamma
with A = 2 (3/4)^(1/3) equals K_n = 2 E* sqrt(R* delta), R* = r_i r_j / (r_i + r_j).
Tangential stiffness (Eq. 29): K_s = (G/E) K_n = K_n / (2 (1 + nu)); for two different
particle materials the mean of their G/E is used, for a wall contact the particle's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import SceneConfig
from .stability import hertz_zeta_from_restitution, linear_zeta_from_restitution

HERTZ_A = 2.0 * (0.75 ** (1.0 / 3.0))  # Eq. 26 constant for the force form of K_n


@dataclass
class PairTables:
    """Per material pair (index = order of scene.materials) contact constants."""

    names: list[str]
    e_star: np.ndarray  # Pa, effective modulus 1/gamma (Eq. 28)
    mu: np.ndarray  # friction coefficient (NaN where the scene gives none)
    ks_ratio: np.ndarray  # K_s / K_n (Eq. 29)
    zeta: float  # damping ratio of eta = 2 zeta sqrt(m* K) (Eqs. 30-31 for zeta = 1)


def effective_modulus(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """E* = 1 / gamma, gamma = (1 - nu1^2)/E1 + (1 - nu2^2)/E2 (Eq. 28), in Pa."""
    return 1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2)


def damping_ratio(scene: SceneConfig) -> float:
    """zeta of the dashpots: 1 for the paper's critical damping, from e for 'restitution'."""
    c = scene.contact
    if c.damping == "critical":
        return 1.0
    if c.damping == "none":
        return 0.0
    assert c.restitution is not None
    if c.normal == "linear":
        return linear_zeta_from_restitution(c.restitution)
    return hertz_zeta_from_restitution(c.restitution)


def pair_tables(scene: SceneConfig) -> PairTables:
    """Tables of E*, mu and K_s/K_n for every pair of the scene's materials."""
    names = list(scene.materials)
    m = len(names)
    e_star = np.zeros((m, m))
    mu = np.full((m, m), np.nan)
    ks = np.zeros((m, m))
    for a, na in enumerate(names):
        for b, nb in enumerate(names):
            ma, mb = scene.materials[na], scene.materials[nb]
            e_star[a, b] = effective_modulus(
                ma.youngs_modulus, ma.poisson_ratio, mb.youngs_modulus, mb.poisson_ratio
            )
            for key in (f"{na}/{nb}", f"{nb}/{na}"):
                if key in scene.friction:
                    mu[a, b] = scene.friction[key]
            ga = 1.0 / (2.0 * (1.0 + ma.poisson_ratio))
            gb = 1.0 / (2.0 * (1.0 + mb.poisson_ratio))
            ks[a, b] = 0.5 * (ga + gb)
    return PairTables(names, e_star, mu, ks, damping_ratio(scene))
