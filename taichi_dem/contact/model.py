"""The contact law of a scene: sub-models by role, composed once, used for pairs and walls.

Roles, in the order they act within one step of a contact (Eqs. 6-22):

1. ``normal`` (required): starts the contact, increments e_n (Eq. 8) and gives K_n;
2. ``damping``: the dashpot coefficient eta_n of K_n (Eqs. 9, 30-31);
3. ``tangential``: the spring-dashpot with Coulomb slider (Eqs. 13-19);
4. ``rolling``: a resisting torque between the pair (beyond the paper);
5. ``adhesion``: an attractive normal force while in contact (beyond the paper).

Each contact slot carries an explicit active flag and a history vector whose slots the
sub-models declare by name; a contact starts (active 0 -> 1) with fresh history when the
surfaces first overlap, and is released (Eq. 18) when the normal sub-model says so (e_n <= 0) or
the surfaces separate. A slot that is not active holds zeros only (release and start both
write the zero vector, and the engine writes it to every listed slot that does not touch).
Only the enabled roles are compiled (``ti.static``).
"""

from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..layout import Layout
from .base import MaterialPair, SubModel

ROLES = ("normal", "damping", "tangential", "rolling", "adhesion")


@dataclass(frozen=True)
class ContactSpec:
    """Which sub-model plays each role (None: role off). Part of a scene's structure."""

    normal: str = "hertz"
    damping: str | None = "viscous"
    tangential: str | None = "paper"
    rolling: str | None = None
    adhesion: str | None = None
    rotation: bool = True


@ti.data_oriented
class ContactModel:
    """The composed contact law (one object for particle pairs and wall contacts)."""

    def __init__(self, spec: ContactSpec, registry: dict[tuple[str, str], type[SubModel]]):
        self.spec = spec
        self.parts: dict[str, Any] = {}
        for role in ROLES:
            name = getattr(spec, role)
            if name is None:
                continue
            if (role, name) not in registry:
                valid = sorted(n for r, n in registry if r == role)
                raise ValueError(f"contact {role} model {name!r} unknown; valid: {valid}")
            self.parts[role] = registry[(role, name)]()
        self.normal: Any = self.parts["normal"]
        self.damping: Any = self.parts.get("damping")
        self.tangential: Any = self.parts.get("tangential")
        self.rolling: Any = self.parts.get("rolling")
        self.adhesion: Any = self.parts.get("adhesion")
        self.has_damping = self.damping is not None
        self.has_tangential = self.tangential is not None
        self.has_rolling = self.rolling is not None
        self.has_adhesion = self.adhesion is not None

    # ------------------------------------------------------------------ host side

    def declare(self, layout: Layout) -> None:
        layout.add(params=("dt",), slots=("active",))  # the explicit active flag comes first
        for part in self.parts.values():
            part.declare(layout)

    def bind(self, ns: Any, real: Any, n_slots: int) -> None:
        """Remember the layout indices, the float type and the history width (compile-time)."""
        self.L = ns
        self.real = real
        self.n_slots = n_slots
        for part in self.parts.values():
            part.bind(ns)

    def pair_values(self, pair: MaterialPair) -> dict[str, float]:
        out: dict[str, float] = {}
        for part in self.parts.values():
            out.update(part.pair_values(pair))
        return out

    def param_values(self, scene: Any) -> dict[str, float]:
        out: dict[str, float] = {}
        for part in self.parts.values():
            out.update(part.param_values(scene))
        return out

    def check(self, scene: Any) -> None:
        for part in self.parts.values():
            part.check(scene)

    # ------------------------------------------------------------------ kernels

    @ti.func
    def update(self, d: ti.template(), h, g):
        """One step of a touching contact (g.delta > 0), Eqs. 8-22.

        h: the contact's slot vector (active flag, then history). Returns (h, f_n, f_s, m_r):
        normal and tangential force (N, Eqs. 10 and 15; positive f_n pushes the surfaces
        apart) and the rolling torque on the first body (N m; the partner gets -m_r).
        """
        hn = h
        e_n = h[ti.static(self.L.h_e_n)]
        kn = self.normal.stiffness(d, g, g.delta)
        if h[ti.static(self.L.h_active)] == 0.0:
            hn = ti.Vector.zero(self.real, ti.static(self.n_slots))
            e_n = self.normal.start(d, g, kn)
        else:
            e_n = self.normal.increment(d, g, e_n)
        eta_n = 0.0 * kn
        if ti.static(self.has_damping):
            eta_n = self.damping.eta(d, g, kn)
        d_n = eta_n * g.vn  # Eq. 9 (du_n / dt: the normal rate, no division)
        f_n = 0.0 * kn
        f_s = 0.0 * kn
        m_r = 0.0 * kn
        if e_n <= 0.0:
            # Eq. 18: the contact is released
            hn = ti.Vector.zero(self.real, ti.static(self.n_slots))
        else:
            hn[ti.static(self.L.h_active)] = 1.0
            hn[ti.static(self.L.h_e_n)] = e_n
            f_n = e_n + d_n  # Eq. 10
            if ti.static(self.has_adhesion):
                f_n -= self.adhesion.pull_off(d, g)
            if ti.static(self.has_tangential):
                hn, f_s = self.tangential.update(d, g, hn, kn, eta_n, e_n)
            if ti.static(self.has_rolling):
                hn, m_r = self.rolling.update(d, g, hn, kn, e_n)
        return hn, f_n, f_s, m_r
