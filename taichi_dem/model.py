"""The static side of a simulation: its Structure (what is compiled) and its Model (data).

- :class:`Structure` is the compile-time contract: precision, kernel layout, which contact
  sub-models and body forces are enabled, periodicity, rotation, the guard, whether the
  particles have more than one material. Two simulations of the same structure share compiled
  kernels, whatever their sizes, dt, voltages or material constants.
- :class:`Components` are the component objects of a structure with their shared
  :class:`~taichi_dem.layout.Layout` (built once per structure).
- :class:`Model` holds a scene's static data (per-particle radius, mass, inverse inertia,
  charge and material; the material-pair table; the walls; the runtime parameters) as numpy
  arrays and as Taichi ndarrays the kernels take as arguments.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import taichi as ti

from .arrays import CHARGE, INV_INERTIA, INV_MASS, MASS, MATERIAL, N_PROP, N_QMAT, RADIUS
from .config import SceneConfig
from .contact import REGISTRY as CONTACT_REGISTRY
from .contact import ContactModel, ContactSpec, MaterialPair, contact_spec
from .forces import REGISTRY as FORCE_REGISTRY
from .forces import BodyForce, body_force_spec
from .generate import ParticleArrays
from .integrate import REGISTRY as INTEGRATOR_REGISTRY
from .layout import Layout
from .pairs import PairContacts
from .partition import Grid, Partition
from .recorders import REGISTRY as RECORDER_REGISTRY
from .recorders import recorders_for
from .runtime import numpy_real, taichi_real
from .walls import WallContacts, WallSet

CORE_PARAMS = (
    "dt", "skin", "half_skin_sq", "cell_inv", "grid_x0", "grid_y0", "period", "lattice",
    "lattice_inv",
)  # fmt: skip
CORE_IPARAMS = (
    "grid_nx", "grid_ny", "tile_x", "n_materials", "n", "n_walls", "cap_pairs", "cap_walls",
    "particle_material",
)  # fmt: skip


@dataclass(frozen=True)
class Structure:
    """Everything that changes the compiled code of a scene (hashable; a kernel cache key)."""

    precision: str
    layout: str  # 'fused' (many steps per launch, one thread) or 'parallel'
    periodic_x: bool
    guard: bool
    has_walls: bool
    contact: ContactSpec
    body_forces: tuple[tuple[str, str], ...]
    #: particles of more than one material: the contact law reads each particle's material
    #: from ``qmat``; otherwise it is the runtime value ``particle_material`` (arrays.py)
    mixed_materials: bool
    #: colour passes of the parallel layout's pair loop: 4 (tiles) or 2 (full-width strips)
    colours: int = 4
    #: kernel-side recorders of contact events that the scene's analyses read (recorders.py)
    recorders: tuple[str, ...] = ()
    #: the time integrator (integrate.REGISTRY)
    integrator: str = "symplectic_euler"

    @classmethod
    def of(
        cls,
        scene: SceneConfig,
        layout: str,
        n_walls: int,
        materials: np.ndarray,
        colours: int = 4,
    ) -> Structure:
        """The structure of scene in layout, with n_walls walls and the particles' material
        indices materials."""
        return cls(
            precision=scene.simulation.precision,
            layout=layout,
            periodic_x=scene.domain.periodic_x,
            guard=scene.simulation.guard,
            has_walls=n_walls > 0,
            contact=contact_spec(scene),
            body_forces=body_force_spec(scene),
            mixed_materials=bool(np.any(materials != materials[:1])),
            colours=colours,
            recorders=recorders_for(scene, n_walls > 0),
            integrator=scene.simulation.integrator,
        )


class Components:
    """The component objects of one structure, bound to one shared layout: the partition
    (binning, tables, frames), the contact model, the pair pass, the wall contacts with
    their recorders, the body forces and the integrator, which composes a step from them."""

    def __init__(self, s: Structure) -> None:
        self.structure = s
        self.real = taichi_real(s.precision)
        self.layout = Layout()
        self.layout.add(params=CORE_PARAMS, iparams=CORE_IPARAMS)
        self.contact = ContactModel(s.contact, CONTACT_REGISTRY)
        self.contact.declare(self.layout)
        self.forces: list[BodyForce] = [FORCE_REGISTRY[n](v) for n, v in s.body_forces]
        for f in self.forces:
            f.declare(self.layout)
        # float32 keeps positions in local frames (see Partition); float64 in metres
        local = s.precision == "float32"
        self.partition = Partition(s.periodic_x, s.layout == "parallel", s.has_walls, local)
        self.pairs = PairContacts(self.contact, self.partition)
        recorders = tuple(RECORDER_REGISTRY[r](self.partition) for r in s.recorders)
        self.walls = WallContacts(self.contact, self.partition, recorders) if s.has_walls else None
        self.integrator = INTEGRATOR_REGISTRY[s.integrator](
            s.contact.rotation, self.partition, s.guard, self.walls, tuple(self.forces)
        )
        ns = self.layout.namespace()
        self.ns = ns
        self.n_slots = self.layout.n_slots
        self.n_columns = self.layout.n_columns
        self.contact.bind(ns, self.real, self.n_slots, self.n_columns, s.mixed_materials)
        for f in self.forces:
            f.part = self.partition  # a force that reads positions itself needs the frames
            f.bind(ns)
        self.partition.bind(ns, self.real, self.n_slots)
        self.pairs.bind(ns)
        if self.walls is not None:
            self.walls.bind(ns)
        self.integrator.bind(ns)


def lattice_spacing(grid: Grid) -> float:
    """H (m): the power of two at or above the cell size; float32 positions are kept
    relative to the lattice points org * H (exact products)."""
    return 2.0 ** math.ceil(math.log2(grid.cell))


@functools.lru_cache(maxsize=64)
def components(s: Structure) -> Components:
    """The (cached) components of a structure."""
    return Components(s)


def mass_and_inertia(radius: np.ndarray, density: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres moving in a plane: m = 4/3 pi r^3 rho (kg), J = 2/5 m r^2 (kg m^2)."""
    m = 4.0 / 3.0 * math.pi * radius**3 * density
    return m, 0.4 * m * radius**2


@dataclass
class Model:
    """A scene's static data (numpy, float64, SI units) and its device copies."""

    comps: Components
    scene: SceneConfig
    particles: ParticleArrays
    walls: WallSet
    grid: Grid
    skin: float
    mass: np.ndarray
    inertia: np.ndarray
    charge: np.ndarray
    table: np.ndarray  # (2, nm, nm, columns): [0] particle pairs, [1] particle-wall pairs
    prm: np.ndarray
    iprm: np.ndarray
    aux: np.ndarray
    dev: dict[str, Any] = field(default_factory=dict)
    #: elements of the force scratch arrays xr, xi, xv (see BodyForce.scratch_sizes)
    scratch_sizes: tuple[int, int, int] = (0, 0, 0)
    #: vec2 entries of the State's fcache (n when a force has a prepare stage, else 1)
    field_cache_size: int = 1

    @property
    def lattice(self) -> float:
        """H (m), the spacing of the local frames' lattice (float32)."""
        return lattice_spacing(self.grid)

    @property
    def n(self) -> int:
        return self.particles.n

    @classmethod
    def build(
        cls,
        comps: Components,
        scene: SceneConfig,
        particles: ParticleArrays,
        walls: WallSet,
        grid: Grid,
        skin: float,
    ) -> Model:
        names = list(scene.materials)
        dens = np.array([scene.materials[n].density for n in names])[particles.material]
        mass, inertia = mass_and_inertia(particles.radius, dens)
        lay = comps.layout
        nm = len(names)
        table = np.zeros((2, nm, nm, comps.n_columns))
        for kind in (0, 1):
            for a in range(nm):
                for b in range(nm):
                    ma, mb = scene.materials[names[a]], scene.materials[names[b]]
                    mu = math.nan
                    for key in (f"{names[a]}/{names[b]}", f"{names[b]}/{names[a]}"):
                        if key in scene.friction:
                            mu = scene.friction[key]
                    pair = MaterialPair(ma, mb, kind == 1, mu, scene)
                    for col, val in comps.contact.pair_values(pair).items():
                        table[kind, a, b, lay.columns[col]] = 0.0 if math.isnan(val) else val
        prm = np.zeros(lay.n_params)
        iprm = np.zeros(lay.n_iparams, np.int32)
        core = {
            "dt": scene.simulation.dt,
            "skin": skin,
            "half_skin_sq": (0.5 * skin) ** 2,
            "cell_inv": 1.0 / grid.cell,
            "grid_x0": grid.x0,
            "grid_y0": grid.y0,
            "period": grid.period,
            "lattice": lattice_spacing(grid),
            "lattice_inv": 1.0 / lattice_spacing(grid),
        }
        values: dict[str, float] = dict(core)
        values.update(comps.contact.param_values(scene))
        ivalues: dict[str, int] = {
            "grid_nx": grid.nx,
            "grid_ny": grid.ny,
            "tile_x": grid.tile_x,
            "n_materials": nm,
            "n": particles.n,
            "n_walls": walls.n,
            "particle_material": int(particles.material[0]) if particles.n else 0,
        }
        aux_blocks = []
        offset = 0
        for f in comps.forces:
            values.update(f.param_values(scene))
            ivalues.update(f.iparam_values(scene))
            if f.uses_aux:
                block = np.asarray(f.aux_values(scene), float)
                ivalues[f"aux_{f.name}"] = offset
                aux_blocks.append(block)
                offset += block.size
        for k, v in values.items():
            prm[lay.params[k]] = v
        for k, v in ivalues.items():
            iprm[lay.iparams[k]] = v
        aux = np.concatenate(aux_blocks) if aux_blocks else np.zeros(1)
        charge = particles.charge_to_mass * mass
        model = cls(
            comps, scene, particles, walls, grid, skin, mass, inertia, charge, table, prm, iprm, aux
        )
        sizes = [0, 0, 0]
        for f in comps.forces:
            if f.has_prepare:
                need = f.scratch_sizes(model)
                for slot, key in enumerate("riv"):
                    model.iprm[lay.iparams[f"x_{f.name}_{key}"]] = sizes[slot]
                    sizes[slot] += int(need[slot])
        model.scratch_sizes = (sizes[0], sizes[1], sizes[2])
        if any(f.has_prepare for f in comps.forces):
            model.field_cache_size = model.n
        return model

    def upload(self) -> None:
        """Allocate and fill the device arrays of the static data."""
        real = numpy_real(self.comps.structure.precision)
        tr = self.comps.real
        p = self.particles
        nw = max(self.walls.n, 1)

        def arr(values: np.ndarray, dtype: Any = tr) -> Any:
            a = ti.ndarray(dtype, values.shape)
            a.from_numpy(np.ascontiguousarray(values.astype(numpy_dtype(dtype, real))))
            return a

        def vec(values: np.ndarray) -> Any:
            a = ti.Vector.ndarray(values.shape[-1], tr, values.shape[:-1])
            a.from_numpy(np.ascontiguousarray(values.astype(real)))
            return a

        def ivec(values: np.ndarray) -> Any:
            a = ti.Vector.ndarray(values.shape[-1], ti.i32, values.shape[:-1])
            a.from_numpy(np.ascontiguousarray(values.astype(np.int32)))
            return a

        geom = np.zeros((nw, 4))
        info = np.zeros((nw, 4), np.int32)
        if self.walls.n:
            geom[: self.walls.n, :2] = self.walls.a
            geom[: self.walls.n, 2:] = self.walls.b
            info[: self.walls.n, 0] = self.walls.kind
            info[: self.walls.n, 1] = self.walls.material
            info[: self.walls.n, 2] = self.walls.track
            info[: self.walls.n, 3] = self.walls.group
        prop = np.zeros((len(p.radius), N_PROP))
        prop[:, RADIUS], prop[:, MASS] = p.radius, self.mass
        prop[:, INV_MASS], prop[:, INV_INERTIA] = 1.0 / self.mass, 1.0 / self.inertia
        qmat = np.zeros((len(p.radius), N_QMAT))
        qmat[:, CHARGE], qmat[:, MATERIAL] = self.charge, p.material  # an index, exact
        self.dev = {
            "prop": vec(prop),
            "qmat": vec(qmat),
            "tab": arr(self.table.ravel()),
            "wall_geom": vec(geom),
            "wall_info": ivec(info),
            "prm": arr(self.prm),
            "iprm": arr(self.iprm, ti.i32),
            "aux": arr(self.aux),
        }

    def set_capacity(self, pairs: int, walls: int) -> None:
        """Record the table capacities (slots per particle) in the runtime parameters."""
        lay = self.comps.layout.iparams
        self.iprm[lay["cap_pairs"]] = pairs
        self.iprm[lay["cap_walls"]] = walls
        if "iprm" in self.dev:
            self.dev["iprm"].from_numpy(self.iprm)


def numpy_dtype(tdtype: Any, real: type) -> type:
    """numpy dtype of a Taichi scalar type (real for floats)."""
    if tdtype in (ti.i32,):
        return np.int32
    if tdtype in (ti.i8,):
        return np.int8
    if tdtype in (ti.i64,):
        return np.int64
    return real
