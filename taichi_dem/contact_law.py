"""The incremental Voigt contact with Coulomb slider, as small ``@ti.func`` pieces by role.

A scene composes them through :func:`make_contact_law`: the normal stiffness (Hertz or
linear), the dashpot, and the incremental spring-dashpot-slider update shared by particle
pairs and wall contacts. Only the chosen branches are compiled (``ti.static``).
"""

from types import SimpleNamespace

import taichi as ti


def make_contact_law(normal: str, linear_stiffness: float, zeta: float, tangential: bool):
    """Build the contact-law functions for one scene.

    normal: 'hertz' or 'linear'; linear_stiffness: K_n in N/m (linear only); zeta: damping
    ratio (1 is the paper's critical damping, Eqs. 30-31); tangential: enable Eqs. 13-19.
    """
    is_hertz = normal == "hertz"
    k_lin = float(linear_stiffness or 0.0)
    two_zeta = 2.0 * float(zeta)
    has_damping = zeta > 0.0

    @ti.func
    def normal_stiffness(e_star, r_star, delta):
        """K_n in N/m: Hertz tangent stiffness 2 E* sqrt(R* delta) (Eqs. 26-28) or constant."""
        k = 0.0 * delta
        if ti.static(is_hertz):
            k = 2.0 * e_star * ti.sqrt(r_star * ti.max(delta, 0.0))
        else:
            k = k_lin + 0.0 * delta
        return k

    @ti.func
    def elastic_force(e_star, r_star, delta):
        """Elastic normal force at overlap delta: (4/3) E* sqrt(R*) delta^1.5 or K delta, in N.

        Used once, when a contact starts, so that e_n equals the integral of K_n over the
        part of the step in which the surfaces were actually touching.
        """
        f = 0.0 * delta
        if ti.static(is_hertz):
            f = (4.0 / 3.0) * e_star * ti.sqrt(r_star) * delta * ti.sqrt(delta)
        else:
            f = k_lin * delta
        return f

    @ti.func
    def dashpot(m_star, k):
        """eta = 2 zeta sqrt(m* K) in N s/m (Eqs. 30-31 with zeta = 1)."""
        eta = 0.0 * k
        if ti.static(has_damping):
            eta = two_zeta * ti.sqrt(m_star * k)
        return eta

    @ti.func
    def voigt_update(en, es, dun, dus, delta, e_star, r_star, m_star, ks_ratio, ks_sqrt, mu, dt):
        """One step of the incremental Voigt contact with Coulomb slider (Eqs. 8-19).

        en, es: elastic forces carried from the last step (Eqs. 11, 16), N;
        dun, dus: normal and tangential displacement increments (Eqs. 6-7), m;
        delta: current overlap, m; ks_ratio = K_s/K_n (Eq. 29) and ks_sqrt its square root.
        Returns [f_n, f_s, e_n, e_s] (N).
        """
        fn = 0.0 * en
        fs = 0.0 * en
        e_n = en
        e_s = es
        if e_n <= 0.0:
            # a new contact: start from the force at the current overlap
            e_n = elastic_force(e_star, r_star, delta)
            e_s = 0.0 * es
        else:
            # Eq. 8 with K_n at the mid-step overlap (second-order accurate increment)
            kn_mid = normal_stiffness(e_star, r_star, ti.max(delta - 0.5 * dun, 0.0))
            e_n = e_n + kn_mid * dun
        kn = normal_stiffness(e_star, r_star, delta)
        eta_n = dashpot(m_star, kn)
        dn = eta_n * dun / dt  # Eq. 9
        if e_n <= 0.0:
            # Eq. 18: the contact is released
            e_n = 0.0 * en
            e_s = 0.0 * es
        else:
            fn = e_n + dn  # Eq. 10
            if ti.static(tangential):
                ks = ks_ratio * kn  # Eq. 29
                e_s = e_s + ks * dus  # Eqs. 13, 16
                # eta_s = 2 zeta sqrt(m* K_s) = eta_n sqrt(K_s / K_n) (Eq. 31)
                ds = eta_n * ks_sqrt * dus / dt  # Eqs. 14, 17
                cap = mu * e_n
                if ti.abs(e_s) >= cap:
                    # Eq. 19: slip; the slider carries mu e_n and the dashpot nothing
                    e_s = ti.math.sign(e_s) * cap
                    ds = 0.0 * ds
                fs = e_s + ds  # Eq. 15
        return ti.Vector([fn, fs, e_n, e_s])

    return SimpleNamespace(
        normal_stiffness=normal_stiffness,
        elastic_force=elastic_force,
        dashpot=dashpot,
        voigt_update=voigt_update,
    )
