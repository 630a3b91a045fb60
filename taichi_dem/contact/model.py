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

The model owns a contact's whole physics, for a particle pair and for a particle on a wall
(as LAMMPS's ``GranularModel`` does with ``check_contact`` and ``calculate_forces``):
:meth:`ContactModel.pair_overlap` is the contact test (Eq. 3), :meth:`ContactModel.pair` and
:meth:`ContactModel.wall` form the contact's geometry and relative rates (Eqs. 4-7), step its
history through the sub-models (Eqs. 8-19) and return the force and the torques (Eqs.
20-22). A wall is a partner at rest, of infinite radius and mass (R* = r_i, m* = m_i).
"""

from dataclasses import dataclass
from typing import Any

import taichi as ti

from ..arrays import MATERIAL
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

    def bind(self, ns: Any, real: Any, n_slots: int, n_columns: int, mixed: bool) -> None:
        """Remember the layout indices, the float type, the history width and the pair
        table's row width (compile-time); mixed: the particles have more than one material
        (each particle's is read from qmat, else it is the runtime value particle_material)."""
        self.L = ns
        self.real = real
        self.n_slots = n_slots
        self.n_columns = n_columns
        self.mixed = mixed
        # one contact's geometry and identity: the relative rates du_n / dt, du_s / dt (m/s,
        # Eqs. 6-7) and d theta / dt (rad/s); the sub-models take the increments as rate * dt
        # and the dashpots the rates themselves; row: offset of its material pair in tab
        self.Geom = ti.types.struct(
            delta=real, vn=real, vs=real, wr=real, r_star=real, m_star=real, dt=real,
            kind=ti.i32, row=ti.i32, i=ti.i32, j=ti.i32,
        )  # fmt: skip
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
    def material(self, d: ti.template(), i):
        """Particle i's material index (a runtime constant when all particles share one)."""
        m = d.iprm[ti.static(self.L.i_particle_material)]
        if ti.static(self.mixed):
            m = ti.cast(d.qmat[i][ti.static(MATERIAL)], ti.i32)
        return m

    @ti.func
    def pair_overlap(self, ri, rj, dist):
        """Eq. 3: delta = r_i + r_j - |d| (m); the pair touches while delta > 0."""
        return ri + rj - dist

    @ti.func
    def pair(self, d: ti.template(), h, i, j, dvec, dist, delta, ki, pi, kj, pj, mat_i, t_acc):
        """A touching pair (delta > 0): particle i (kinematics ki, properties pi, material
        index mat_i) and j at separation dvec = x_j - x_i (m) of length dist.

        Returns (h, f_i, t_i, t_j): the slot vector, the force on i (N; j gets -f_i, Eqs.
        20-21), t_acc (the torque summed on i so far) plus this contact's torque on i, and
        the torque on j (N m, Eq. 22 and the rolling torque)."""
        ri, rj = pi[0], pj[0]
        # rates (dv . d) / |d|, (d x dv) / |d|: off the chain through n (docs/design)
        inv = 1.0 / dist
        n = dvec * inv  # (cos a_ij, sin a_ij), Eq. 5
        dv = ti.Vector([ki[2], ki[3]]) - ti.Vector([kj[2], kj[3]])
        vn = dv.dot(dvec) * inv  # du_n / dt, Eq. 6
        vs = (dvec[0] * dv[1] - dvec[1] * dv[0]) * inv  # dv . t
        if ti.static(self.spec.rotation):
            vs = vs + ri * ki[4] + rj * kj[4]  # du_s / dt, Eq. 7
        mi, mj = pi[1], pj[1]
        nm = d.iprm[ti.static(self.L.i_n_materials)]
        g = self.Geom(
            delta=delta, vn=vn, vs=vs, wr=ki[4] - kj[4], r_star=ri * rj / (ri + rj),
            m_star=mi * mj / (mi + mj), dt=d.prm[ti.static(self.L.p_dt)], kind=0,
            row=(mat_i * nm + self.material(d, j)) * ti.static(self.n_columns), i=i, j=j,
        )  # fmt: skip
        hn, f_n, f_s, m_r = self.update(d, h, g)
        f, t_i, t_j = self.assemble(n, f_n, f_s, m_r, ri, rj, t_acc)
        return hn, f, t_i, t_j

    @ti.func
    def wall(self, d: ti.template(), h, i, n, delta, ki, pi, wall_material, t_acc):
        """Particle i (kinematics ki, properties pi) touching a wall (delta > 0) whose unit
        normal n points from the particle to the wall.

        Returns (h, f_i, t_i): the slot vector, the force on i (N) and t_acc (the torque
        summed on i so far) plus this contact's torque on i (N m)."""
        ri = pi[0]
        vi = ti.Vector([ki[2], ki[3]])
        t = ti.Vector([-n[1], n[0]])
        vn = vi.dot(n)  # Eq. 6, the wall at rest
        vs = vi.dot(t)
        if ti.static(self.spec.rotation):
            vs = vi.dot(t) + ri * ki[4]  # Eq. 7
        nm = d.iprm[ti.static(self.L.i_n_materials)]
        g = self.Geom(
            delta=delta, vn=vn, vs=vs, wr=ki[4], r_star=ri, m_star=pi[1],
            dt=d.prm[ti.static(self.L.p_dt)], kind=1,
            row=((nm + self.material(d, i)) * nm + wall_material) * ti.static(self.n_columns),
            i=i, j=-1,
        )  # fmt: skip
        hn, f_n, f_s, m_r = self.update(d, h, g)
        f, t_i, _t_j = self.assemble(n, f_n, f_s, m_r, ri, ri, t_acc)
        return hn, f, t_i

    @ti.func
    def assemble(self, n, f_n, f_s, m_r, ri, rj, t_acc):
        """Eqs. 20-22: the force on the first body, -f_n n - f_s t (N), and the torques on
        both (N m): -r f_s each, plus and minus the rolling torque m_r. The first body's
        torque terms are added to its running sum t_acc one by one (a fixed order of sums),
        which is returned; the partner's torque is one value."""
        t = ti.Vector([-n[1], n[0]])
        f = -f_n * n - f_s * t
        t_sum = t_acc + -ri * f_s
        t_j = -rj * f_s
        if ti.static(self.has_rolling):
            t_sum += m_r
            t_j -= m_r
        return f, t_sum, t_j

    @ti.func
    def released(self):
        """The slot vector of a contact that is not active (all zeros)."""
        return ti.Vector.zero(self.real, ti.static(self.n_slots))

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
