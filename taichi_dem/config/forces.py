"""Body-force sections: the electrostatic development field (Eqs. 32-38) and Stokes drag."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .schema import Range, _fraction, _meta, _non_negative, _positive

_permittivity = Range(lo=1, text="must be >= 1 (relative permittivity)")


@dataclass
class PhotoconductorConfig:
    """The OPC as a dielectric layer over a grounded substrate (beyond the paper, whose OPC
    surface is a conductor at y = 0): the layer fills -thickness < y < 0. The latent image's
    potential is then the surface potential with the roll grounded and no toner; the roll
    voltage and the toner's own charge see the layer (docs/physics/space_charge.md)."""

    thickness: float = field(
        metadata=_meta("d: thickness of the photoconducting layer (about 20 um)", "m", _positive)
    )
    relative_permittivity: float = field(
        default=3.0,
        metadata=_meta("kappa: its relative permittivity (about 3)", "", _permittivity),
    )


_dpi = Range(lo=0, lo_open=True, text="must be > 0 (dots per inch)")
_coverage = Range(lo=0, hi=1, lo_open=True, hi_open=True, text="must be in (0, 1)")
_pixels = Range(lo=1, text="must be a whole number of pixels >= 1")


@dataclass
class LatentImageConfig:
    """The OPC's surface potential along x over one period 2 L (forces.electrostatic.
    half_period), beyond the paper's one image area: image areas at v_image on the
    background forces.electrostatic.v_charge, or a table of potentials. Its field is exact
    (the strip's closed form summed over the profile's edges) with method: closed_form, or
    its Fourier series of n_terms terms (recurrence, direct), whose truncation error at the
    smallest toner radius the summary reports (docs/physics/development.md)."""

    kind: Literal["areas", "lines", "halftone", "table"] = field(
        metadata=_meta(
            "'areas': the given image areas; 'lines': lines of lines_px pixels (and a solid "
            "area of solid_width), each centred in an equal share of the period; 'halftone': a "
            "line screen of screen_lpi with coverage; 'table': potentials v at positions x, "
            "linear in between and periodic"
        )
    )
    areas: list[list[float]] | None = field(
        default=None,
        metadata=_meta(
            "image areas [start, end] within [-L, L) (kind: areas)", "m",
            applies=("kind", ("areas",)),
        ),
    )  # fmt: skip
    lines_px: list[int] | None = field(
        default=None,
        metadata=_meta(
            "widths of the lines in pixels (kind: lines)",
            "px",
            _pixels,
            applies=("kind", ("lines",)),
        ),  # fmt: skip
    )
    dpi: float = field(
        default=600.0,
        metadata=_meta(
            "resolution of a pixel (1 px = 25.4 mm / dpi)",
            "1/inch",
            _dpi,
            applies=("kind", ("lines",)),
        ),  # fmt: skip
    )
    solid_width: float | None = field(
        default=None,
        metadata=_meta(
            "width of a solid area beside the lines (kind: lines; none: no solid)",
            "m",
            _positive,
            applies=("kind", ("lines",)),
        ),  # fmt: skip
    )
    screen_lpi: float | None = field(
        default=None,
        metadata=_meta(
            "halftone screen frequency (the period must hold whole screen pitches)",
            "1/inch",
            _dpi,
            applies=("kind", ("halftone",)),
        ),  # fmt: skip
    )
    coverage: float | None = field(
        default=None,
        metadata=_meta(
            "fraction of each screen pitch that is image (kind: halftone)",
            "",
            _coverage,
            applies=("kind", ("halftone",)),
        ),  # fmt: skip
    )
    x: list[float] | None = field(
        default=None,
        metadata=_meta(
            "table positions within [-L, L), increasing (kind: table)",
            "m",
            applies=("kind", ("table",)),
        ),  # fmt: skip
    )
    v: list[float] | None = field(
        default=None,
        metadata=_meta(
            "table potentials at x (kind: table)", "V", applies=("kind", ("table",))
        ),  # fmt: skip
    )
    v_image: float = field(
        default=0.0,
        metadata=_meta(
            "potential of the image areas (the exposed OPC)",
            "V",
            applies=("kind", ("areas", "lines", "halftone")),
        ),  # fmt: skip
    )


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
        default=30e-6,
        metadata=_meta(
            "b: half width of the image area", "m", _positive, applies=("latent_image", (None,))
        ),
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
    method: Literal["recurrence", "direct", "closed_form"] = field(
        default="recurrence",
        metadata=_meta(
            "'direct' evaluates cos/sin/exp of each Fourier term, 'recurrence' builds them from "
            "their first powers (same sum, far fewer transcendentals); 'closed_form' sums the "
            "exact field of each edge of the OPC profile instead (no truncation)",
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
    latent_image: LatentImageConfig | None = field(
        default=None,
        metadata=_meta(
            "the OPC's potential profile (none: the paper's image area |x| < image_half_width "
            "at 0 V)"
        ),
    )
    photoconductor: PhotoconductorConfig | None = field(
        default=None,
        metadata=_meta(
            "the OPC as a dielectric layer over a grounded substrate (none: a bare conductor "
            "at y = 0, the paper's)"
        ),
    )


@dataclass
class DragConfig:
    """Stokes air drag F = -6 pi mu_air r v (beyond the paper)."""

    air_viscosity: float = field(
        default=1.81e-5, metadata=_meta("dynamic viscosity of air", "Pa s", _positive)
    )


_sub_bins = Range(lo=1, hi=2, text="must be 1 or 2")
_open_fraction = Range(lo=0, hi=1, lo_open=True, hi_open=True, text="must be in (0, 1)")
_refresh_steps = Range(lo=1, hi=1_000_000, text="must be a whole number of steps, 1 to 1000000")


_SC_ON = ("enabled", (True,))


@dataclass
class SpaceChargeConfig:
    """The toner's own field between the grounded OPC (y = 0) and roll (y = h = forces.
    electrostatic.gap), periodic in x with the box period: each disc of charge q is a row of
    toner along z, a line charge q / depth (2D strip Green's function with its electrode
    images, docs/physics/space_charge.md). Needs forces.electrostatic and domain.periodic_x."""

    depth: float | None = field(
        default=None,
        metadata=_meta(
            "T: the depth one disc stands for, the spacing of its row of toner along z "
            "(e.g. a toner diameter); turns masses into masses per area (give depth or "
            "supply_mass_per_area)",
            "m",
            _positive,
        ),
    )
    supply_mass_per_area: float | None = field(
        default=None,
        metadata=_meta(
            "the toner supply's mass per area; sets depth = (mass of all toner per metre of "
            "x) / this value (10 mg/cm^2 = 0.1 kg/m^2)",
            "kg/m^2",
            _positive,
        ),
    )
    charges: Literal["rows", "lines"] = field(
        default="rows",
        metadata=_meta(
            "'rows': each disc is a row of point charges q along z, depth apart (3D forces at "
            "contact, the line charge far away); 'lines': each disc is the line charge "
            "q / depth (the rows' far-field limit)",
            applies=_SC_ON,
        ),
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
        metadata=_meta("bins per cut-off (1 or 2)", "", _sub_bins, applies=_SC_ON),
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
