"""The development field: F = q E(x, y, V_dev(t)) with E of Eqs. 32-38 and V_dev of Fig. 8.

Geometry, OPC charge, Fourier amplitudes, the roll-voltage waveform and the number of terms
are runtime values, so a sweep over voltages or terms compiles nothing new; only the
evaluation method (``recurrence``, ``direct``, or ``closed_form``: the exact field of the
profile's edges) and whether the profile has sine terms (any ``latent_image``) are part of
the compiled structure. A dielectric OPC (``photoconductor``) takes the share
``h / (h + d / kappa)`` of the roll voltage across the gap (the latent image's potential is
the surface potential with the roll grounded, :mod:`taichi_dem.latent_image`).
"""

import math
from typing import Any

import numpy as np
import taichi as ti

from .. import electrostatics as es
from .. import field_kernels as fk
from .. import latent_image as li
from ..arrays import CHARGE
from .base import BodyForce

#: exp(-pi X / h) of the closed form's window: copies of the profile's knots farther than X
#: add less than this fraction of max|V| / h to the field
WINDOW_TOL = 1e-10


def field_params(scene: Any) -> es.FieldParams:
    """The scene's :class:`~taichi_dem.electrostatics.FieldParams` (with its latent image's
    profile and the photoconductor's share of the roll voltage, for the plots)."""
    c = scene.forces.electrostatic
    prof = li.profile_of(c) if c.latent_image is not None else None
    b = min(c.image_half_width, 0.999 * c.half_period)  # unused with a profile
    return es.FieldParams(c.half_period, b, c.gap, c.v_charge, c.n_terms, prof, gain(scene))


def waveform(scene: Any) -> es.Waveform:
    """The scene's roll-voltage :class:`~taichi_dem.electrostatics.Waveform`."""
    c = scene.forces.electrostatic
    return es.Waveform(c.v_high, c.v_low, c.frequency, c.duty, c.high_first)


def profile(scene: Any) -> li.Profile:
    """The OPC's potential profile (latent_image, or the paper's step)."""
    return li.profile_of(scene.forces.electrostatic)


def gain(scene: Any) -> float:
    """``h / (h + d / kappa)``: the share of the roll voltage across the gap (1: no layer)."""
    c = scene.forces.electrostatic
    pc = c.photoconductor
    if pc is None:
        return 1.0
    return float(c.gap) / (float(c.gap) + float(pc.thickness) / float(pc.relative_permittivity))


def variant_of(scene: Any) -> str:
    """``method`` or ``method/sine`` (a Fourier series with sine terms: any latent image)."""
    c = scene.forces.electrostatic
    if c.method != "closed_form" and c.latent_image is not None:
        return f"{c.method}/sine"
    return c.method


def fourier_amplitudes(scene: Any) -> np.ndarray:
    """The field amplitudes ``a_n alpha_n / D_n`` (and ``b_n alpha_n / D_n``, interleaved,
    for a latent image) of the scene's profile, ``n = 1 .. n_terms``."""
    c = scene.forces.electrostatic
    if c.latent_image is None:
        alpha, a_n, inv_d = es.fourier_coefficients(field_params(scene))
        return a_n * alpha * inv_d
    alpha, a_n, b_n = li.fourier_coefficients(profile(scene), int(c.n_terms))
    inv_d = 1.0 / (-np.expm1(-2.0 * alpha * float(c.gap)))
    return np.stack([a_n * alpha * inv_d, b_n * alpha * inv_d], axis=1).ravel()


@ti.data_oriented
class DevelopmentField(BodyForce):
    """q E(x, y, V_dev(t)) in N: Eq. 38 (or the closed form) at the particle centre."""

    name = "field"
    params = (
        "fld_alpha1", "fld_h", "fld_a0", "fld_v_high", "fld_v_low", "fld_freq", "fld_duty",
        "fld_gain", "fld_period", "fld_window", "fld_cv", "fld_cs", "fld_x0k",
    )  # fmt: skip
    iparams = ("fld_n_terms", "fld_high_first", "fld_n_knots")
    uses_aux = True

    def param_values(self, scene: Any) -> dict[str, float]:
        p, w = field_params(scene), waveform(scene)
        prof = profile(scene)
        return {
            "fld_alpha1": math.pi / p.half_period_m,
            "fld_h": p.gap_m,
            "fld_a0": p.a0_V if scene.forces.electrostatic.latent_image is None else prof.mean_V,
            "fld_v_high": w.v_high_V,
            "fld_v_low": w.v_low_V,
            "fld_freq": w.frequency_Hz,
            "fld_duty": w.duty,
            "fld_gain": gain(scene),
            "fld_period": prof.period_m,
            "fld_window": li.window_m(p.gap_m, WINDOW_TOL),
            "fld_cv": prof.left_value_V,
            "fld_cs": float(prof.slope_V_per_m[-1]),
            "fld_x0k": float(prof.x_m[0]),
        }

    def iparam_values(self, scene: Any) -> dict[str, int]:
        return {
            "fld_n_terms": int(scene.forces.electrostatic.n_terms),
            "fld_high_first": int(scene.forces.electrostatic.high_first),
            "fld_n_knots": int(profile(scene).x_m.size),
        }

    def aux_values(self, scene: Any) -> np.ndarray:
        if scene.forces.electrostatic.method == "closed_form":
            prof = profile(scene)
            return np.stack([prof.x_m, prof.jumps_V, prof.slope_changes_V_per_m], 1).ravel()
        return fourier_amplitudes(scene)

    @ti.func
    def voltage(self, d: ti.template(), time):
        """V_dev(t) in V (Fig. 8)."""
        return fk.square_wave(
            time,
            d.prm[ti.static(self.L.p_fld_v_high)],
            d.prm[ti.static(self.L.p_fld_v_low)],
            d.prm[ti.static(self.L.p_fld_freq)],
            d.prm[ti.static(self.L.p_fld_duty)],
            d.iprm[ti.static(self.L.i_fld_high_first)],
        )

    @ti.func
    def force(self, d: ti.template(), i, k, p, time):
        """q E in N (Eq. 38, or the profile's closed form; k = kin[i], the charge q in
        qmat[i])."""
        e = ti.Vector([0.0 * k[0], 0.0 * k[0]])
        if ti.static(self.variant == "closed_form"):
            h = d.prm[ti.static(self.L.p_fld_h)]
            e = fk.profile_field(
                d.aux,
                d.iprm[ti.static(self.L.i_aux_field)],
                d.iprm[ti.static(self.L.i_fld_n_knots)],
                h,
                d.prm[ti.static(self.L.p_fld_period)],
                d.prm[ti.static(self.L.p_fld_x0k)],
                d.prm[ti.static(self.L.p_fld_cv)],
                d.prm[ti.static(self.L.p_fld_cs)],
                d.prm[ti.static(self.L.p_fld_window)],
                k[0],
                k[1],
            )
            e[1] -= d.prm[ti.static(self.L.p_fld_gain)] * self.voltage(d, time) / h
        else:
            e = fk.field_series(
                d.aux,
                d.iprm[ti.static(self.L.i_aux_field)],
                d.iprm[ti.static(self.L.i_fld_n_terms)],
                d.prm[ti.static(self.L.p_fld_alpha1)],
                d.prm[ti.static(self.L.p_fld_h)],
                d.prm[ti.static(self.L.p_fld_a0)],
                k[0],
                k[1],
                self.voltage(d, time),
                ti.static(self.variant.startswith("recurrence")),
                ti.static(self.variant.endswith("/sine")),
                d.prm[ti.static(self.L.p_fld_gain)],
            )
        return d.qmat[i][ti.static(CHARGE)] * e
