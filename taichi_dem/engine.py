"""The Taichi side of a scene: state and parameter fields and the step kernels.

Particle *state* (position, velocity, angular velocity, force accumulators) lives apart from
the per-particle *model* (radius, inverse mass and inertia, material, charge) and from the
contact *table* (neighbour slots with the elastic-force history of Eqs. 11 and 16).

One step (Eqs. 3-25):

1. neighbour table: if any particle moved more than half the skin since the last build, the
   particles are binned on a uniform grid (counting sort with a prefix sum) and every particle
   lists its neighbours j > i within r_i + r_j + skin, copying each pair's history from its old
   list (so history survives re-binning). Overflow of the fixed capacity sets a flag and the
   step is abandoned before any state changed; the host grows the table and redoes it.
2. pair forces: for each listed pair, the incremental Voigt contact with Coulomb slider;
   forces and moments by Eqs. 20-22, added to both particles.
3. integration: wall contacts (same law, the wall's material), body forces, Eqs. 23-25 and
   symplectic Euler; the blow-up guard checks every particle.

Two layouts run the same ``@ti.func`` pieces: ``fused`` loops over many steps inside one
kernel on one thread (small scenes, where a launch costs more than a step), ``parallel``
launches one kernel per step whose loops run on all threads (large scenes).
"""

import math

import numpy as np
import taichi as ti

from .contact_law import make_contact_law

FLAG_OVERFLOW = 0  # a particle has more neighbours than the table holds
FLAG_BLOWUP = 1  # the blow-up guard fired
FLAG_OVERFLOW_PARTICLE = 2
FLAG_OVERFLOW_COUNT = 3
FLAG_BLOWUP_PARTICLE = 4
FLAG_BLOWUP_STEP = 5
FLAG_REBUILD = 6  # rebuild the table at the start of this step
FLAG_REBUILDS = 7  # number of rebuilds so far
N_FLAGS = 8


@ti.data_oriented
class Engine:
    """Fields and kernels for one scene layout (built by :class:`taichi_dem.Simulation`).

    ``spec`` is a plain dict of compile-time constants prepared by the simulation: sizes,
    enabled physics and the constants of the contact law.
    """

    def __init__(self, spec: dict, field_funcs: dict | None = None) -> None:
        self.spec = spec
        real = ti.f32 if spec["precision"] == "float32" else ti.f64
        self.real = real
        n = spec["n"]
        cap = spec["capacity"]
        nw = max(spec["n_walls"], 1)
        nm = spec["n_materials"]
        self.n, self.cap, self.nw = n, cap, spec["n_walls"]
        # --- state
        self.x = ti.Vector.field(2, real, n)
        self.v = ti.Vector.field(2, real, n)
        self.w = ti.field(real, n)
        self.f = ti.Vector.field(2, real, n)
        self.tq = ti.field(real, n)
        self.x_ref = ti.Vector.field(2, real, n)  # position at the last table build
        if spec["guard"]:
            self.x_prev = ti.Vector.field(2, real, n)
            self.v_prev = ti.Vector.field(2, real, n)
            self.w_prev = ti.field(real, n)
        # --- model (per-particle parameters)
        self.radius = ti.field(real, n)
        self.inv_m = ti.field(real, n)
        self.mass = ti.field(real, n)
        self.inv_j = ti.field(real, n)
        self.charge = ti.field(real, n)
        self.mat = ti.field(ti.i32, n)
        self.e_star = ti.field(real, (nm, nm))
        self.mu = ti.field(real, (nm, nm))
        self.ks_ratio = ti.field(real, (nm, nm))
        self.ks_sqrt = ti.field(real, (nm, nm))
        # --- walls (kinds are compile-time: spec['wall_kinds']): half-plane a = point,
        #     b = inward normal; segment a, b = ends
        self.wall_a = ti.Vector.field(2, real, nw)
        self.wall_b = ti.Vector.field(2, real, nw)
        self.wall_mat = ti.field(ti.i32, nw)
        self.wall_en = ti.field(real, (n, nw))
        self.wall_es = ti.field(real, (n, nw))
        self.wall_first_t = ti.field(real, (n, nw))  # first contact time with each wall, s
        self.wall_first_x = ti.field(real, (n, nw))
        # --- contact table (half list: pairs j > i stored at i)
        self.nb_count = ti.field(ti.i32, n)
        self.nb_j = ti.field(ti.i32, (n, cap))
        self.nb_en = ti.field(real, (n, cap))
        self.nb_es = ti.field(real, (n, cap))
        self.old_count = ti.field(ti.i32, n)
        self.old_j = ti.field(ti.i32, (n, cap))
        self.old_en = ti.field(real, (n, cap))
        self.old_es = ti.field(real, (n, cap))
        # --- grid
        self.gnx, self.gny = spec["grid_nx"], spec["grid_ny"]
        ncell = self.gnx * self.gny
        self.cell_count = ti.field(ti.i32, ncell)
        self.cell_start = ti.field(ti.i32, ncell + 1)
        self.cell_fill = ti.field(ti.i32, ncell)
        self.cell_of = ti.field(ti.i32, n)
        self.sorted_id = ti.field(ti.i32, n)
        # --- flags and reductions
        self.flags = ti.field(ti.i32, N_FLAGS)
        self.blowup_values = ti.field(real, 6)
        self.diag = ti.field(real, 4)  # contacts, max overlap ratio, pair contacts, wall contacts
        self.coord = ti.field(ti.i32, n)
        self.law = make_contact_law(
            spec["normal"], spec["linear_stiffness"], spec["zeta"], spec["tangential"]
        )
        self.field_funcs = field_funcs or {}
        self.has_gravity = spec["gravity"] is not None
        self.has_drag = spec["drag_coeff"] > 0.0

    # ------------------------------------------------------------------ geometry helpers

    @ti.func
    def min_image(self, d):
        """Minimum-image separation in a periodic x direction (identity otherwise)."""
        r = d
        if ti.static(self.spec["periodic_x"]):
            period = ti.static(self.spec["period"])
            r = ti.Vector([d[0] - period * ti.round(d[0] / period), d[1]])
        return r

    @ti.func
    def is_finite(self, val):
        """True unless val is NaN or inf (exponent bits; immune to fast-math folding)."""
        ok = True
        if ti.static(self.spec["precision"] == "float32"):
            ok = (ti.bit_cast(ti.cast(val, ti.f32), ti.i32) & 0x7F800000) != 0x7F800000
        else:
            bits = ti.bit_cast(ti.cast(val, ti.f64), ti.i64)
            ok = (bits & ti.i64(0x7FF0000000000000)) != ti.i64(0x7FF0000000000000)
        return ok

    @ti.func
    def cell_coords(self, p):
        inv = ti.static(1.0 / self.spec["cell_size"])
        cx = ti.cast(ti.floor((p[0] - self.spec["grid_x0"]) * inv), ti.i32)
        cy = ti.cast(ti.floor((p[1] - self.spec["grid_y0"]) * inv), ti.i32)
        if ti.static(self.spec["periodic_x"]):
            cx = cx % self.gnx
        else:
            cx = ti.min(ti.max(cx, 0), self.gnx - 1)
        cy = ti.min(ti.max(cy, 0), self.gny - 1)
        return cx, cy

    # ------------------------------------------------------------------ table build

    @ti.func
    def bin_count(self, i):
        cx, cy = self.cell_coords(self.x[i])
        c = cy * self.gnx + cx
        self.cell_of[i] = c
        ti.atomic_add(self.cell_count[c], 1)

    @ti.func
    def prefix_sum(self):
        """Serial exclusive prefix sum of the cell counts (counting sort, step 2)."""
        acc = 0
        for c in range(self.gnx * self.gny):
            self.cell_start[c] = acc
            self.cell_fill[c] = acc
            acc += self.cell_count[c]
        self.cell_start[self.gnx * self.gny] = acc

    @ti.func
    def bin_scatter(self, i):
        slot = ti.atomic_add(self.cell_fill[self.cell_of[i]], 1)
        self.sorted_id[slot] = i

    @ti.func
    def build_list(self, i):
        """List neighbours j > i within r_i + r_j + skin, carrying the old pair history."""
        cnt_old = self.nb_count[i]
        for k in range(cnt_old):
            self.old_j[i, k] = self.nb_j[i, k]
            self.old_en[i, k] = self.nb_en[i, k]
            self.old_es[i, k] = self.nb_es[i, k]
        self.old_count[i] = cnt_old
        self.fill_list(i)

    @ti.func
    def fill_list(self, i):
        cnt_old = self.old_count[i]
        xi = self.x[i]
        ri = self.radius[i]
        cx, cy = self.cell_coords(xi)
        skin = ti.static(self.spec["skin"])
        cnt = 0
        for dy in ti.static(range(-1, 2)):
            ny = cy + dy
            if 0 <= ny < self.gny:
                for dx in ti.static(range(-1, 2)):
                    nx = cx + dx
                    ok = True
                    if ti.static(self.spec["periodic_x"]):
                        nx = (nx + self.gnx) % self.gnx
                    else:
                        ok = 0 <= nx < self.gnx
                    if ok:
                        c = ny * self.gnx + nx
                        for s in range(self.cell_start[c], self.cell_start[c + 1]):
                            j = self.sorted_id[s]
                            if j > i:
                                d = self.min_image(self.x[j] - xi)
                                cut = ri + self.radius[j] + skin
                                if d.dot(d) < cut * cut:
                                    if cnt < self.cap:
                                        en = 0.0 * ri
                                        es = 0.0 * ri
                                        for k in range(cnt_old):
                                            if self.old_j[i, k] == j:
                                                en = self.old_en[i, k]
                                                es = self.old_es[i, k]
                                        self.nb_j[i, cnt] = j
                                        self.nb_en[i, cnt] = en
                                        self.nb_es[i, cnt] = es
                                    else:
                                        self.flags[FLAG_OVERFLOW] = 1
                                        self.flags[FLAG_OVERFLOW_PARTICLE] = i
                                        ti.atomic_max(self.flags[FLAG_OVERFLOW_COUNT], cnt + 1)
                                    cnt += 1
        self.nb_count[i] = ti.min(cnt, self.cap)
        self.x_ref[i] = xi

    # ------------------------------------------------------------------ forces

    @ti.func
    def add_force(self, j, fv, t):
        if ti.static(self.spec["serial"]):
            self.f[j] = self.f[j] + fv
            self.tq[j] = self.tq[j] + t
        else:
            ti.atomic_add(self.f[j], fv)
            ti.atomic_add(self.tq[j], t)

    @ti.func
    def pair_forces(self, i):
        """Voigt contacts of particle i with its listed j > i (Eqs. 3-22)."""
        dt = ti.static(self.spec["dt"])
        xi, vi, ri, wi = self.x[i], self.v[i], self.radius[i], self.w[i]
        mi = self.mass[i]
        fi = ti.Vector([0.0, 0.0])
        ti_ = 0.0 * ri
        for k in range(self.nb_count[i]):
            j = self.nb_j[i, k]
            d = self.min_image(self.x[j] - xi)
            dist = d.norm()
            rj = self.radius[j]
            delta = ri + rj - dist  # Eq. 3
            if delta > 0.0:
                n = d / dist  # (cos a_ij, sin a_ij), Eq. 5
                t = ti.Vector([-n[1], n[0]])
                dv = vi - self.v[j]
                dun = dv.dot(n) * dt  # Eq. 6
                dus = (dv.dot(t) + ri * wi + rj * self.w[j]) * dt  # Eq. 7
                if ti.static(not self.spec["rotation"]):
                    dus = dv.dot(t) * dt
                ma, mb = self.mat[i], self.mat[j]
                mj = self.mass[j]
                res = self.law.voigt_update(
                    self.nb_en[i, k],
                    self.nb_es[i, k],
                    dun,
                    dus,
                    delta,
                    self.e_star[ma, mb],
                    ri * rj / (ri + rj),
                    mi * mj / (mi + mj),
                    self.ks_ratio[ma, mb],
                    self.ks_sqrt[ma, mb],
                    self.mu[ma, mb],
                    dt,
                )
                self.nb_en[i, k] = res[2]
                self.nb_es[i, k] = res[3]
                fv = -res[0] * n - res[1] * t  # Eqs. 20-21 (force on i)
                fi += fv
                ti_ += -ri * res[1]  # Eq. 22
                self.add_force(j, -fv, -rj * res[1])
            else:
                self.nb_en[i, k] = 0.0
                self.nb_es[i, k] = 0.0
        self.add_force(i, fi, ti_)

    @ti.func
    def wall_forces(self, i, time):
        """Voigt contacts of particle i with every wall (R* = r_i, m* = m_i, wall at rest)."""
        dt = ti.static(self.spec["dt"])
        fi = ti.Vector([0.0, 0.0])
        tq = 0.0 * dt
        xi, vi, ri, wi = self.x[i], self.v[i], self.radius[i], self.w[i]
        for k in ti.static(range(self.nw)):
            n = ti.Vector([0.0, 0.0])  # from the particle centre towards the wall
            delta = 0.0 * ri
            if ti.static(self.spec["wall_kinds"][k] == 0):
                nrm = self.wall_b[k]
                delta = ri - (xi - self.wall_a[k]).dot(nrm)
                n = -nrm
            else:
                pa, pb = self.wall_a[k], self.wall_b[k]
                ab = pb - pa
                s = ti.min(ti.max((xi - pa).dot(ab) / ab.dot(ab), 0.0), 1.0)
                d = pa + s * ab - xi
                dist = d.norm()
                delta = ri - dist
                if dist > 0.0:
                    n = d / dist
            if delta > 0.0:
                t = ti.Vector([-n[1], n[0]])
                dun = vi.dot(n) * dt
                dus = (vi.dot(t) + ri * wi) * dt
                if ti.static(not self.spec["rotation"]):
                    dus = vi.dot(t) * dt
                ma, mw = self.mat[i], self.wall_mat[k]
                if self.wall_first_t[i, k] < 0.0:
                    self.wall_first_t[i, k] = time
                    self.wall_first_x[i, k] = xi[0]
                res = self.law.voigt_update(
                    self.wall_en[i, k],
                    self.wall_es[i, k],
                    dun,
                    dus,
                    delta,
                    self.e_star[ma, mw],
                    ri,
                    self.mass[i],
                    self.ks_ratio[ma, ma],
                    self.ks_sqrt[ma, ma],
                    self.mu[ma, mw],
                    dt,
                )
                self.wall_en[i, k] = res[2]
                self.wall_es[i, k] = res[3]
                fi += -res[0] * n - res[1] * t
                tq += -ri * res[1]
            else:
                self.wall_en[i, k] = 0.0
                self.wall_es[i, k] = 0.0
        return fi, tq

    @ti.func
    def integrate(self, i, step):
        """Walls, body forces, Eqs. 23-25 and symplectic Euler for particle i."""
        dt = ti.static(self.spec["dt"])
        time = step * dt
        fv = self.f[i]
        tq = self.tq[i]
        if ti.static(self.nw > 0):
            fw, tw = self.wall_forces(i, time)
            fv += fw
            tq += tw
        if ti.static(self.has_gravity):
            g = ti.static(self.spec["gravity"])
            fv += self.mass[i] * ti.Vector([g[0], g[1]])
        if ti.static(self.spec["electrostatic"]):
            vdev = self.field_funcs["voltage"](time)
            e = self.field_funcs["efield"](self.x[i][0], self.x[i][1], vdev)
            fv += self.charge[i] * e
        if ti.static(self.has_drag):
            fv -= ti.static(self.spec["drag_coeff"]) * self.radius[i] * self.v[i]
        if ti.static(self.spec["guard"]):
            self.x_prev[i] = self.x[i]
            self.v_prev[i] = self.v[i]
            self.w_prev[i] = self.w[i]
        v = self.v[i] + fv * (self.inv_m[i] * dt)  # Eqs. 23-24
        w = self.w[i]
        if ti.static(self.spec["rotation"]):
            w = w + tq * (self.inv_j[i] * dt)  # Eq. 25
        x = self.x[i] + v * dt
        if ti.static(self.spec["periodic_x"]):
            x0 = ti.static(self.spec["grid_x0"])
            period = ti.static(self.spec["period"])
            x[0] = x0 + (x[0] - x0) - period * ti.floor((x[0] - x0) / period)
        self.v[i] = v
        self.w[i] = w
        self.x[i] = x
        self.f[i] = ti.Vector([0.0, 0.0])
        self.tq[i] = 0.0
        dr = self.min_image(x - self.x_ref[i])
        if dr.dot(dr) > ti.static((0.5 * self.spec["skin"]) ** 2):
            self.flags[FLAG_REBUILD] = 1  # plain store, no contended atomic per particle
        if ti.static(self.spec["guard"]):
            step2 = v.dot(v) * (dt * dt)
            finite = self.is_finite(v[0]) and self.is_finite(v[1]) and self.is_finite(w)
            finite = finite and self.is_finite(x[0]) and self.is_finite(x[1])
            if (not finite) or step2 > self.radius[i] * self.radius[i]:
                if ti.atomic_max(self.flags[FLAG_BLOWUP], 1) == 0:
                    self.flags[FLAG_BLOWUP_PARTICLE] = i
                    self.flags[FLAG_BLOWUP_STEP] = step
                    self.blowup_values[0] = x[0]
                    self.blowup_values[1] = x[1]
                    self.blowup_values[2] = v[0]
                    self.blowup_values[3] = v[1]
                    self.blowup_values[4] = w
                    self.blowup_values[5] = ti.sqrt(step2)

    # ------------------------------------------------------------------ kernels

    @ti.kernel
    def run_fused(self, nsteps: ti.i32, step0: ti.i32) -> ti.i32:
        """Advance up to nsteps steps on one thread; returns the number of steps completed."""
        done = 0
        ti.loop_config(serialize=True)
        for s in range(nsteps):
            if self.flags[FLAG_OVERFLOW] == 0 and self.flags[FLAG_BLOWUP] == 0:
                if self.flags[FLAG_REBUILD] == 1:
                    for c in range(self.gnx * self.gny):
                        self.cell_count[c] = 0
                    for i in range(self.n):
                        self.bin_count(i)
                    self.prefix_sum()
                    for i in range(self.n):
                        self.bin_scatter(i)
                    for i in range(self.n):
                        self.build_list(i)
                    self.flags[FLAG_REBUILD] = 0
                    self.flags[FLAG_REBUILDS] += 1
                if self.flags[FLAG_OVERFLOW] == 0:
                    for i in range(self.n):
                        self.pair_forces(i)
                    for i in range(self.n):
                        self.integrate(i, step0 + s)
                    if self.flags[FLAG_BLOWUP] == 0:
                        done += 1
        return done

    @ti.kernel
    def _rebuild_parallel(self):
        for c in self.cell_count:
            self.cell_count[c] = 0
        for i in range(self.n):
            self.bin_count(i)
        for _ in range(1):
            self.prefix_sum()
        for i in range(self.n):
            self.bin_scatter(i)
        for i in range(self.n):
            self.build_list(i)
        for _ in range(1):
            self.flags[FLAG_REBUILD] = 0
            self.flags[FLAG_REBUILDS] += 1

    @ti.kernel
    def _forces_and_integrate(self, step: ti.i32):
        for i in range(self.n):
            self.pair_forces(i)
        for i in range(self.n):
            self.integrate(i, step)

    def run_parallel(self, nsteps: int, step0: int) -> int:
        """Advance up to nsteps steps with parallel loops, one step per launch."""
        done = 0
        for s in range(nsteps):
            if self.flags[FLAG_REBUILD] == 1:
                self._rebuild_parallel()
                if self.flags[FLAG_OVERFLOW] == 1:
                    break
            self._forces_and_integrate(step0 + s)
            if self.flags[FLAG_BLOWUP] == 1:
                break
            done += 1
        return done

    @ti.kernel
    def refill_after_growth(self):
        """Rebuild the new (larger) table from the old lists copied in by the host."""
        for c in self.cell_count:
            self.cell_count[c] = 0
        for i in range(self.n):
            self.bin_count(i)
        for _ in range(1):
            self.prefix_sum()
        for i in range(self.n):
            self.bin_scatter(i)
        for i in range(self.n):
            self.fill_list(i)
        for _ in range(1):
            self.flags[FLAG_REBUILD] = 0

    @ti.kernel
    def diagnostics(self):
        """Contact count, coordination per particle and largest overlap / smaller radius."""
        for k in range(4):
            self.diag[k] = 0.0
        for i in range(self.n):
            self.coord[i] = 0
        for i in range(self.n):
            for k in range(self.nb_count[i]):
                if self.nb_en[i, k] > 0.0:
                    j = self.nb_j[i, k]
                    d = self.min_image(self.x[j] - self.x[i])
                    delta = self.radius[i] + self.radius[j] - d.norm()
                    ti.atomic_add(self.coord[i], 1)
                    ti.atomic_add(self.coord[j], 1)
                    ti.atomic_add(self.diag[0], 1.0)
                    ti.atomic_add(self.diag[2], 1.0)
                    ti.atomic_max(self.diag[1], delta / ti.min(self.radius[i], self.radius[j]))
            for k in range(self.nw):
                if self.wall_en[i, k] > 0.0:
                    ti.atomic_add(self.coord[i], 1)
                    ti.atomic_add(self.diag[0], 1.0)
                    ti.atomic_add(self.diag[3], 1.0)
        for i in range(self.n):
            for k in ti.static(range(self.nw)):
                if self.wall_en[i, k] > 0.0:
                    delta = 0.0 * self.radius[i]
                    if ti.static(self.spec["wall_kinds"][k] == 0):
                        delta = self.radius[i] - (self.x[i] - self.wall_a[k]).dot(self.wall_b[k])
                    else:
                        pa, pb = self.wall_a[k], self.wall_b[k]
                        ab = pb - pa
                        s = ti.min(ti.max((self.x[i] - pa).dot(ab) / ab.dot(ab), 0.0), 1.0)
                        delta = self.radius[i] - (pa + s * ab - self.x[i]).norm()
                    ti.atomic_max(self.diag[1], delta / self.radius[i])


def grid_layout(
    xlo: float, xhi: float, ylo: float, yhi: float, cell_min: float, periodic: bool
) -> tuple[int, int, float, float, float]:
    """Cells of at least cell_min covering the box; periodic x divides the period evenly."""
    if periodic:
        nx = int(math.floor((xhi - xlo) / cell_min))
        if nx < 3:
            raise ValueError(
                f"periodic period {xhi - xlo:g} m is shorter than three neighbour cells "
                f"({3 * cell_min:g} m); widen domain.xmin..xmax"
            )
        cell = (xhi - xlo) / nx
    else:
        cell = cell_min
        nx = max(1, int(math.ceil((xhi - xlo) / cell)))
    ny = max(1, int(math.ceil((yhi - ylo) / cell)))
    # keep memory bounded for sparse boxes: clamping keeps the search exact anyway
    while nx * ny > 4_000_000:
        cell *= 1.5
        nx = max(1, int(math.ceil((xhi - xlo) / cell))) if not periodic else nx
        ny = max(1, int(math.ceil((yhi - ylo) / cell)))
        if periodic:
            break
    return nx, ny, cell, xlo, ylo


def numpy_real(precision: str) -> type:
    return np.float32 if precision == "float32" else np.float64
