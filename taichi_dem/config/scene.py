"""The scene sections: one dataclass per section, every key with its SI unit, default and
meaning declared once in ``field(metadata=_meta(...))``. Body forces are in :mod:`.forces`,
particle groups in :mod:`.particles`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .errors import SceneError
from .forces import ForcesConfig
from .particles import ParticleGroup
from .schema import (
    ON,
    Range,
    Registered,
    _fraction,
    _meta,
    _non_negative,
    _poisson,
    _positive,
    _restitution,
)

# ----------------------------------------------------------------------------- sections


_image_width = Range(lo=16, hi=16384, text="must be in [16, 16384] (pixels)")


#: particles from which the parallel layout on two or more CPU threads outruns one fused
#: thread, the rule of ``simulation.mode: auto``: twice the crossing that
#: ``benchmarks/targets.py`` (its layout table) measured on 2 cores on 2026-12-25 with the
#: workers' index blocks (parallel / fused 0.73 at 300, 1.01 at 1,000, 1.51 at 1e4, 1.83 at
#: 1e5 settled particles); see docs/performance/
PARALLEL_FROM = 2_000
#: the same for scenes whose forces have a per-step stage (the space charge), where the
#: parallel layout launches a kernel per step (benchmarks/bench.py beds and interleaved A/B
#: on 2 cores, 2026-12-15, that layout: at 3e4 both 25-26 M particle-steps/s, at 5e4 30.0
#: against 25.4, at 1e5 21.0 against 14.9 settled)
PARALLEL_FROM_STAGED = 40_000


@dataclass
class SimulationConfig:
    """Time stepping and numerics."""

    dt: float = field(metadata=_meta("time step", "s", _positive))
    end_time: float | None = field(
        default=None, metadata=_meta("simulated time to run (or give steps)", "s", _positive)
    )
    steps: int | None = field(
        default=None,
        metadata=_meta("number of steps to run (or give end_time; not both)", "", _positive),
    )
    precision: Literal["float32", "float64"] = field(
        default="float64", metadata=_meta("floating point precision of all particle state")
    )
    seed: int = field(
        default=0,
        metadata=_meta("random seed for particle generation (pour and layer groups)"),
    )
    allow_unstable_dt: bool = field(
        default=False,
        metadata=_meta(
            "run even when dt exceeds the contact stability limit (the blow-up guard still "
            "stops a diverging run)"
        ),
    )
    mode: Literal["auto", "fused", "parallel"] = field(
        default="auto",
        metadata=_meta(
            "kernel layout: 'fused' runs many steps per kernel launch on one thread (small "
            "scenes), 'parallel' runs on all threads (large scenes), "
            f"'auto': parallel on GPUs and on CPUs of 2+ threads from {PARALLEL_FROM:,} "
            f"particles ({PARALLEL_FROM_STAGED:,} with the space charge), else fused"
        ),
    )
    integrator: str = field(
        default="symplectic_euler",
        metadata=_meta(
            "time integrator, by its name in taichi_dem.integrate.REGISTRY: "
            "'symplectic_euler' (Eqs. 23-25); docs/design/engine.md shows how to add one",
            check=Registered("taichi_dem.integrate:REGISTRY"),
        ),
    )
    guard: bool = field(
        default=True,
        metadata=_meta(
            "blow-up guard: stop on NaN/inf or a particle moving farther than its radius in "
            "one step (with walls the last, and a centre passing through a wall, stop a run "
            "also without the guard); the run restores the state of the step before"
        ),
    )

    @property
    def n_steps(self) -> int:
        if self.steps is not None:
            return int(self.steps)
        assert self.end_time is not None
        return int(round(self.end_time / self.dt))


@dataclass
class MaterialConfig:
    """An elastic solid (particles or walls)."""

    youngs_modulus: float = field(metadata=_meta("Young's modulus E", "Pa", _positive))
    poisson_ratio: float = field(metadata=_meta("Poisson ratio nu", "", _poisson))
    density: float = field(
        default=1000.0, metadata=_meta("mass density (unused for walls)", "kg/m^3", _positive)
    )

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) in Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass
class TangentialConfig:
    """Tangential spring-dashpot with Coulomb slider (Eqs. 13-19); `tangential: true` is the
    default section, `false` turns it off."""

    stiffness: Literal["paper", "mindlin"] = field(
        default="paper",
        metadata=_meta(
            "'paper': K_s = (G/E) K_n (Eq. 29); 'mindlin': K_t = 8 G* sqrt(R* delta), "
            "1/G* = (2 - nu_i)/G_i + (2 - nu_j)/G_j (Mindlin no-slip; needs normal: hertz)"
        ),
    )


@dataclass
class RollingConfig:
    """Rolling resistance (beyond the paper): an elastic-plastic spring-dashpot torque capped
    at mu_r R* F_n (Iwashita & Oda 1998; Ai et al. 2011, type C)."""

    coefficient: float = field(
        metadata=_meta("mu_r: rolling resistance coefficient (M_max = mu_r R* F_n)", "", _positive)
    )
    model: Literal["epsd"] = field(
        default="epsd", metadata=_meta("'epsd': elastic-plastic spring-dashpot")
    )
    damping_ratio: float = field(
        default=0.3,
        metadata=_meta(
            "zeta_r of the rolling dashpot eta_r = 2 zeta_r sqrt(I_r k_r)", "", _fraction
        ),
    )


@dataclass
class AdhesionConfig:
    """Adhesion (beyond the paper): a constant pull-off force F_ad while a contact is active,
    DMT F_ad = 2 pi w R* or given directly; give work_of_adhesion or pull_off_force. Measured
    for 7 um toner: about 250 nN (DeJesus et al., JIST 52, 2008), i.e. w = 0.011 J/m^2."""

    model: Literal["dmt"] = field(
        default="dmt",
        metadata=_meta("'dmt': F_ad = 2 pi w R* (or pull_off_force) while in contact"),
    )
    work_of_adhesion: float | None = field(
        default=None,
        metadata=_meta("w: F_ad = 2 pi w R* (R* = r on a wall)", "J/m^2", _non_negative),
    )
    pull_off_force: float | None = field(
        default=None,
        metadata=_meta("F_ad of every contact, whatever its radius", "N", _non_negative),
    )


@dataclass
class ContactConfig:
    """Contact law: incremental Voigt model with Coulomb slider (Eqs. 6-19, 26-31)."""

    normal: Literal["hertz", "linear"] = field(
        default="hertz",
        metadata=_meta(
            "normal stiffness: 'hertz' tangent stiffness K_n = 2 E* sqrt(R* delta) "
            "(Eqs. 26-28 in overlap form) or 'linear' constant K_n"
        ),
    )
    linear_stiffness: float | None = field(
        default=None,
        metadata=_meta(
            "K_n for normal: linear (required then)",
            "N/m",
            _positive,
            applies=("normal", ("linear",)),
        ),
    )
    tangential: bool | TangentialConfig = field(
        default=True,
        metadata=_meta(
            "tangential spring-dashpot with slider (Eqs. 13-19): true (stiffness: paper), "
            "false, or a section choosing the stiffness"
        ),
    )
    damping: Literal["critical", "restitution", "none"] = field(
        default="critical",
        metadata=_meta(
            "'critical': eta = 2 sqrt(m* K) (Eqs. 30-31, the paper's); 'restitution': "
            "damping ratio chosen so a head-on impact rebounds with coefficient e; 'none'"
        ),
    )
    restitution: float | None = field(
        default=None,
        metadata=_meta(
            "coefficient of restitution e (for damping: restitution)",
            "",
            _restitution,
            applies=("damping", ("restitution",)),
        ),
    )
    rotation: bool = field(
        default=True,
        metadata=_meta(
            "integrate particle rotation (for tangential or rolling on; without them there is "
            "no torque)",
            applies=(("tangential", "rolling"), ON),
        ),
    )
    rolling: RollingConfig | None = field(
        default=None, metadata=_meta("rolling resistance (none: free rolling, as the paper)")
    )
    adhesion: AdhesionConfig | None = field(
        default=None, metadata=_meta("adhesion in contact (none: no adhesion, as the paper)")
    )
    max_overlap_ratio: float = field(
        default=0.05,
        metadata=_meta(
            "largest overlap / R* the stability limit of dt is computed for (Hertz stiffness "
            "grows with overlap); the run warns when exceeded",
            "",
            _positive,
        ),
    )
    skin: float = field(
        default=0.25,
        metadata=_meta(
            "neighbour-list skin as a fraction of the largest radius; the list is rebuilt "
            "when a particle has moved half of it",
            "",
            _positive,
        ),
    )
    capacity: int = field(
        default=8,
        metadata=_meta(
            "initial neighbour slots per particle (grown automatically on overflow)",
            "",
            _positive,
        ),
    )
    max_capacity: int = field(
        default=1024,
        metadata=_meta("largest number of slots the table may grow to", "", _positive),
    )


@dataclass
class WallConfig:
    """A straight wall: kind 'halfplane' (point + inward normal), 'segment' (p0, p1) or
    'polyline' (points: a chain of segments, one surface: e.g. a curved hopper side)."""

    kind: Literal["halfplane", "segment", "polyline"] = field(metadata=_meta("wall type"))
    material: str = field(metadata=_meta("material name of the wall"))
    name: str | None = field(
        default=None, metadata=_meta("label (the toner scene uses 'opc' and 'roll')")
    )
    point: list[float] | None = field(
        default=None,
        metadata=_meta("halfplane: a point on its surface", "m", applies=("kind", ("halfplane",))),
    )
    normal: list[float] | None = field(
        default=None,
        metadata=_meta(
            "halfplane: normal pointing into the free side", applies=("kind", ("halfplane",))
        ),
    )
    p0: list[float] | None = field(
        default=None, metadata=_meta("segment: first end", "m", applies=("kind", ("segment",)))
    )
    p1: list[float] | None = field(
        default=None, metadata=_meta("segment: second end", "m", applies=("kind", ("segment",)))
    )
    points: list[list[float]] | None = field(
        default=None,
        metadata=_meta(
            "polyline: its vertices [[x, y], ...]", "m", applies=("kind", ("polyline",))
        ),
    )


@dataclass
class VesselConfig:
    """Shorthand for an open-topped box: a floor and two side walls (half-planes)."""

    xmin: float = field(metadata=_meta("inner left wall position", "m"))
    xmax: float = field(metadata=_meta("inner right wall position", "m"))
    floor: float = field(default=0.0, metadata=_meta("floor height", "m"))
    material: str = field(default="wall", metadata=_meta("wall material name"))


@dataclass
class DomainConfig:
    """Simulation box used for binning and drawing; particles may leave it (binning clamps)."""

    xmin: float | None = field(default=None, metadata=_meta("left edge", "m"))
    xmax: float | None = field(default=None, metadata=_meta("right edge", "m"))
    ymin: float | None = field(default=None, metadata=_meta("bottom edge", "m"))
    ymax: float | None = field(default=None, metadata=_meta("top edge", "m"))
    periodic_x: bool = field(default=False, metadata=_meta("periodic in x with period xmax - xmin"))


@dataclass
class OutputConfig:
    """What a run writes."""

    dir: str | None = field(
        default=None, metadata=_meta("output folder (default renders/<scene name>)")
    )
    frames: int = field(
        default=100, metadata=_meta("number of frames over the run (PNG + video)", "", _positive)
    )
    timeseries_samples: int = field(
        default=500, metadata=_meta("rows of timeseries.csv over the run", "", _positive)
    )
    image_width: int = field(
        default=800, metadata=_meta("frame width (at most 16384)", "px", _image_width)
    )
    fps: int = field(
        default=25,
        metadata=_meta(
            "video frames per second (for video: true)",
            "1/s",
            _positive,
            applies=("video", (True,)),
        ),
    )
    png: bool = field(default=True, metadata=_meta("write PNG frames"))
    video: bool = field(default=True, metadata=_meta("write the MP4 video"))
    state: bool = field(default=True, metadata=_meta("write state_final.npz"))
    vtk: bool = field(
        default=False,
        metadata=_meta(
            "write VTK frames for ParaView at every frame: vtk/particles_NNNNN.vtu, "
            "vtk/contacts_NNNNN.vtu (force chains) and their .pvd time indices"
        ),
    )
    checkpoint_every: int | None = field(
        default=None,
        metadata=_meta(
            "write a restart checkpoint every this many steps (checkpoints/; --resume)",
            "",
            _positive,
        ),
    )
    checkpoint_interval: float = field(
        default=600.0,
        metadata=_meta(
            "also write one whenever this much wall time has passed since the last (0: off); "
            "bounds what a killed run loses",
            "s",
            _non_negative,
        ),
    )


@dataclass
class SceneConfig:
    """A whole scene."""

    simulation: SimulationConfig = field(metadata=_meta("time stepping"))
    materials: dict[str, MaterialConfig] = field(metadata=_meta("named materials"))
    friction: dict[str, float] = field(
        metadata=_meta(
            "Coulomb friction coefficient per material pair, keys 'a/b' (order free); every "
            "pair that can touch must be given"
        )
    )
    particles: list[ParticleGroup] = field(metadata=_meta("particle groups"))
    name: str = field(
        default="scene",
        metadata=_meta(
            "scene name (default output folder renders/<name>, video <name>.mp4; default: the "
            "scene file name): letters, digits, '_', '-' and '.' (not first, no '..')"
        ),
    )
    walls: list[WallConfig] = field(default_factory=list, metadata=_meta("straight walls"))
    vessel: VesselConfig | None = field(default=None, metadata=_meta("vessel shorthand"))
    domain: DomainConfig = field(default_factory=DomainConfig, metadata=_meta("simulation box"))
    contact: ContactConfig = field(default_factory=ContactConfig, metadata=_meta("contact law"))
    forces: ForcesConfig = field(default_factory=ForcesConfig, metadata=_meta("body forces"))
    output: OutputConfig = field(default_factory=OutputConfig, metadata=_meta("outputs"))
    base_dir: str = field(
        default=".",
        metadata=_meta(
            "folder relative csv file paths are taken from (default: the scene file's folder)"
        ),
    )

    def all_walls(self) -> list[WallConfig]:
        """Explicit walls (a polyline as its segments, which carry ``polyline``: the index of
        the polyline in ``walls``) plus those of the vessel shorthand."""
        walls = []
        for k, w in enumerate(self.walls):
            if w.kind != "polyline":
                walls.append(w)
                continue
            pts = w.points or []
            for a, b in zip(pts[:-1], pts[1:]):
                seg = WallConfig("segment", w.material, name=w.name, p0=list(a), p1=list(b))
                seg.__dict__["polyline"] = k
                walls.append(seg)
        if self.vessel is not None:
            v = self.vessel
            walls += [
                WallConfig("halfplane", v.material, point=[0.0, v.floor], normal=[0.0, 1.0]),
                WallConfig("halfplane", v.material, point=[v.xmin, 0.0], normal=[1.0, 0.0]),
                WallConfig("halfplane", v.material, point=[v.xmax, 0.0], normal=[-1.0, 0.0]),
            ]
        return walls

    def friction_of(self, a: str, b: str) -> float:
        """mu for the pair of materials a and b."""
        for key in (f"{a}/{b}", f"{b}/{a}"):
            if key in self.friction:
                return self.friction[key]
        raise SceneError("friction", f"no coefficient for the pair '{a}/{b}'")
