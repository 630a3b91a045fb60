"""Body-force sections: the electrostatic development field (Eqs. 32-38) and Stokes drag."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .schema import Range, _fraction, _meta, _non_negative, _positive


@dataclass
class ElectrostaticConfig:
    """Electrostatic field of the development gap (Eqs. 32-38)."""

    enabled: bool = field(
        default=True,
        metadata=_meta(
            "apply q E to charged particles (false: only half_period and image_half_width, "
            "for drawing and the development summary, and periods with frequency are used)"
        ),
    )
    half_period: float = field(
        default=200e-6, metadata=_meta("L: half period of the image pattern", "m", _positive)
    )
    image_half_width: float = field(
        default=30e-6, metadata=_meta("b: half width of the image area", "m", _positive)
    )
    gap: float = field(
        default=200e-6,
        metadata=_meta(
            "h: OPC to roll gap (roll at y = h)", "m", _positive, applies=("enabled", (True,))
        ),
    )
    v_charge: float = field(
        default=500.0,
        metadata=_meta(
            "V_ch: OPC potential outside the image area", "V", applies=("enabled", (True,))
        ),
    )
    n_terms: int = field(
        default=50,
        metadata=_meta(
            "number of Fourier terms (Eq. 32)", "", _positive, applies=("enabled", (True,))
        ),
    )
    method: Literal["recurrence", "direct"] = field(
        default="recurrence",
        metadata=_meta(
            "'direct' evaluates cos/sin/exp per term, 'recurrence' builds them from their "
            "first powers (same sum, far fewer transcendentals)",
            applies=("enabled", (True,)),
        ),
    )
    v_high: float = field(
        default=1200.0,
        metadata=_meta("roll voltage, high level", "V", applies=("enabled", (True,))),
    )
    v_low: float = field(
        default=-300.0, metadata=_meta("roll voltage, low level", "V", applies=("enabled", (True,)))
    )
    frequency: float = field(
        default=2000.0,
        metadata=_meta(
            "roll voltage frequency (with enabled: false, only to turn periods into time)",
            "Hz",
            _positive,
        ),
    )
    duty: float = field(
        default=0.3,
        metadata=_meta(
            "fraction of a period at v_high", "", _fraction, applies=("enabled", (True,))
        ),
    )
    high_first: bool = field(
        default=True,
        metadata=_meta("each period starts with the v_high part", applies=("enabled", (True,))),
    )
    periods: int | None = field(
        default=None,
        metadata=_meta(
            "run this many periods of the roll voltage: sets the end time, so give neither "
            "simulation.end_time nor simulation.steps with it",
            "",
            _positive,
        ),
    )


@dataclass
class DragConfig:
    """Stokes air drag F = -6 pi mu_air r v (beyond the paper)."""

    air_viscosity: float = field(
        default=1.81e-5, metadata=_meta("dynamic viscosity of air", "Pa s", _positive)
    )


_sub_bins = Range(lo=1, hi=4, text="must be 1, 2, 3 or 4")
_open_fraction = Range(lo=0, hi=1, lo_open=True, hi_open=True, text="must be in (0, 1)")
_refresh_steps = Range(lo=1, hi=1_000_000, text="must be a whole number of steps, 1 to 1000000")


_SC_ON = ("enabled", (True,))


@dataclass
class SpaceChargeConfig:
    """The toner's own field between the grounded OPC (y = 0) and roll (y = h = forces.
    electrostatic.gap), periodic in x with the box period: each disc of charge q is a row of
    toner along z, a line charge q / depth (2D strip Green's function with its electrode
    images, docs/physics/space_charge.md). Needs forces.electrostatic and domain.periodic_x."""

    depth: float = field(
        metadata=_meta(
            "D: the depth one disc stands for (line charge q / D; e.g. a toner diameter); also "
            "turns developed masses into masses per area",
            "m",
            _positive,
        )
    )
    enabled: bool = field(
        default=True,
        metadata=_meta(
            "compute the field (false: only depth is used, for masses per area in "
            "development.csv and the summary)"
        ),
    )
    cutoff: float = field(
        default=20e-6,
        metadata=_meta(
            "w: pairs closer than w in x are summed exactly, farther ones by modes of the "
            "sine series (error and cost flat for 10-30 um; benchmarks/space_charge_bench.py)",
            "m",
            _positive,
            applies=_SC_ON,
        ),
    )
    tolerance: float = field(
        default=1e-4,
        metadata=_meta(
            "bound of the far-field truncation per source, relative to lambda / (4 eps0 h); "
            "sets the number of modes (give tolerance or n_modes, not both)",
            "",
            _open_fraction,
            applies=_SC_ON,
        ),
    )
    n_modes: int | None = field(
        default=None,
        metadata=_meta(
            "modes of the far part (0: a plain cut-off pair sum); default from tolerance",
            "",
            _non_negative,
            applies=_SC_ON,
        ),
    )
    n_sub: int = field(
        default=1,
        metadata=_meta("bins per cut-off (1-4)", "", _sub_bins, applies=_SC_ON),
    )
    image_force: bool = field(
        default=True,
        metadata=_meta(
            "each toner's own image field -lambda / (4 eps0 h) cot(pi y / h) (false: only the "
            "other toner and their images)",
            applies=_SC_ON,
        ),
    )
    refresh_every: int = field(
        default=1,
        metadata=_meta(
            "evaluate the field every K steps and keep it in between (multiple time stepping; "
            "the force lags by up to K - 1 steps: error ~K v dt / (toner spacing) of the field "
            "at a toner moving at v, docs/physics/space_charge.md)",
            "steps",
            _refresh_steps,
            applies=_SC_ON,
        ),
    )


@dataclass
class ForcesConfig:
    """Body forces. Each is compiled in only when present."""

    gravity: list[float] | None = field(
        default=None, metadata=_meta("gravity vector [gx, gy] (none: no gravity)", "m/s^2")
    )
    electrostatic: ElectrostaticConfig | None = field(
        default=None, metadata=_meta("electrostatic development field (Eqs. 32-38)")
    )
    drag: DragConfig | None = field(default=None, metadata=_meta("Stokes air drag"))
    space_charge: SpaceChargeConfig | None = field(
        default=None,
        metadata=_meta("toner-toner Coulomb forces and image forces between the electrodes"),
    )
