"""The development field: F = q E(x, y, V_dev(t)) with E of Eqs. 32-38 and V_dev of Fig. 8.

Geometry, OPC charge, Fourier amplitudes, the roll-voltage waveform and the number of terms
are runtime values, so a sweep over voltages or terms compiles nothing new; only the
evaluation method (``recurrence`` or ``direct``) is part of the compiled structure.
"""

import math
from typing import Any

import numpy as np
import taichi as ti

from .. import electrostatics as es
from .. import field_kernels as fk
from ..arrays import CHARGE
from .base import BodyForce


def field_params(scene: Any) -> es.FieldParams:
    """The scene's :class:`~taichi_dem.electrostatics.FieldParams`."""
    c = scene.forces.electrostatic
    return es.FieldParams(c.half_period, c.image_half_width, c.gap, c.v_charge, c.n_terms)


def waveform(scene: Any) -> es.Waveform:
    """The scene's roll-voltage :class:`~taichi_dem.electrostatics.Waveform`."""
    c = scene.forces.electrostatic
    return es.Waveform(c.v_high, c.v_low, c.frequency, c.duty, c.high_first)


@ti.data_oriented
class DevelopmentField(BodyForce):
    """q E(x, y, V_dev(t)) in N: Eq. 38 at the particle centre, Fig. 8 waveform."""

    name = "field"
    params = ("fld_alpha1", "fld_h", "fld_a0", "fld_v_high", "fld_v_low", "fld_freq", "fld_duty")
    iparams = ("fld_n_terms", "fld_high_first")
    uses_aux = True

    def param_values(self, scene: Any) -> dict[str, float]:
        p, w = field_params(scene), waveform(scene)
        return {
            "fld_alpha1": math.pi / p.half_period_m,
            "fld_h": p.gap_m,
            "fld_a0": p.a0_V,
            "fld_v_high": w.v_high_V,
            "fld_v_low": w.v_low_V,
            "fld_freq": w.frequency_Hz,
            "fld_duty": w.duty,
        }

    def iparam_values(self, scene: Any) -> dict[str, int]:
        return {
            "fld_n_terms": int(scene.forces.electrostatic.n_terms),
            "fld_high_first": int(scene.forces.electrostatic.high_first),
        }

    def aux_values(self, scene: Any) -> np.ndarray:
        alpha, a_n, inv_d = es.fourier_coefficients(field_params(scene))
        return a_n * alpha * inv_d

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
        """q E in N (Eq. 38; k = kin[i], the charge q in qmat[i])."""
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
            ti.static(self.variant == "recurrence"),
        )
        return d.qmat[i][ti.static(CHARGE)] * e
