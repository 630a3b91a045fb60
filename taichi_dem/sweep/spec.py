"""Sweep files: a base scene, fixed overrides and a grid (or list) of runs, checked on load.

A sweep file is YAML::

    base: ../toner.yaml                 # scene file, relative to the sweep file
    set: [output.png=false]             # key.path=value overrides applied to every run
    grid: {forces.electrostatic.v_high: [600, 900]}   # Cartesian product; or
    runs: [{simulation.dt: 1.0e-8}, ...]              # an explicit list of runs
    outputs: [development.image_area.mass_kg]         # summary.json figures to collect
    plot: {x: forces.electrostatic.v_high, y: development.image_area.mass_kg, series: ...}
    out: renders/sweeps/toner_bias      # folder (default renders/sweeps/<file name>)

Errors are :class:`~taichi_dem.config.SceneError` naming the sweep key and what is valid.
Every run's scene is loaded (and so validated) by :func:`check_scenes` before any run starts.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..config import SceneConfig, SceneError, load_scene
from ..config.yaml_io import load_yaml_file

__all__ = ["PlotSpec", "Run", "Sweep", "check_scenes", "default_outputs", "load_sweep"]

KEYS = {
    "base": "the scene file (relative to the sweep file)",
    "set": "a list of key.path=value overrides applied to every run",
    "grid": "a mapping key.path -> list of values (every combination is a run)",
    "runs": "a list of mappings key.path -> value (one run each)",
    "outputs": "a list of summary.json figures (dotted paths, e.g. development.fog.mass_kg)",
    "plot": "a mapping with x (a swept key), y (a summary figure), series (a swept key)",
    "out": "the output folder",
}
#: columns of sweep.csv that are not swept keys or figures
RESERVED = ("run_id", "status", "wall_time_s", "worker", "error", "warning")
#: --no-frames: the scene overrides that switch PNG frames and the video off
NO_FRAMES = ("output.png=false", "output.video=false", "output.fps=null")


@dataclass(frozen=True)
class Run:
    """One run: its swept values, their override strings and its id (hash of its overrides)."""

    index: int
    values: dict[str, Any]
    overrides: tuple[str, ...]
    run_id: str

    def label(self) -> str:
        """'key=value, key=value' of the swept values."""
        return ", ".join(f"{k}={format_value(v)}" for k, v in self.values.items())


@dataclass(frozen=True)
class PlotSpec:
    """sweep.png: the summary figure y against the swept key x, one line per series value."""

    x: str
    y: str | None  # None: the first output (filled in by check_scenes)
    series: str | None


@dataclass
class Sweep:
    """A loaded, checked sweep file."""

    path: Path
    name: str
    base: Path
    fixed: tuple[str, ...]
    keys: tuple[str, ...]
    runs: list[Run]
    outputs: list[str]
    plot: PlotSpec | None
    out: Path

    def overrides(self, run: Run, extra: tuple[str, ...] = ()) -> list[str]:
        """Every override of run: the fixed ones, the extra (CLI) ones, then its own values."""
        return [*self.fixed, *extra, *run.overrides]


def format_value(value: Any) -> str:
    """A swept value as text: strings as they are, everything else as JSON (YAML-readable)."""
    return value if isinstance(value, str) else json.dumps(value)


def _override(key: str, value: Any, where: str) -> str:
    """``key=value`` with the value written as one-line YAML (JSON is YAML)."""
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        raise SceneError(
            where, f"value {value!r} is not a number, string, boolean, list or mapping"
        ) from None
    return f"{key}={text}"


def _run_id(fixed: tuple[str, ...], values: dict[str, Any]) -> str:
    """10 hex digits of the SHA-256 of the fixed overrides and the run's values."""
    blob = json.dumps({"set": sorted(fixed), "values": values}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def _key_path(key: Any, where: str) -> str:
    if not isinstance(key, str) or not key or not all(key.split(".")) or "=" in key:
        raise SceneError(where, f"got key {key!r}; valid: a dotted scene key like simulation.dt")
    return key


def _str_list(raw: Any, where: str, what: str) -> list[str]:
    if not isinstance(raw, list) or not all(isinstance(s, str) and s for s in raw):
        raise SceneError(where, f"got {raw!r}; valid: {what}")
    return list(raw)


def _fixed(raw: Any) -> tuple[str, ...]:
    items = _str_list(raw, "set", "a list of key.path=value strings, e.g. [simulation.dt=1e-8]")
    for item in items:
        if "=" not in item:
            raise SceneError("set", f"got {item!r}; valid: key.path=value, e.g. simulation.dt=1e-8")
    return tuple(items)


def _grid(raw: Any) -> list[dict[str, Any]]:
    if not isinstance(raw, dict) or not raw:
        raise SceneError("grid", f"got {raw!r}; valid: {KEYS['grid']}")
    axes = []
    for key, values in raw.items():
        key = _key_path(key, "grid")
        if not isinstance(values, list) or not values:
            raise SceneError(f"grid.{key}", f"got {values!r}; valid: a non-empty list of values")
        seen: set[str] = set()
        for v in values:
            text = json.dumps(v, sort_keys=True, default=repr)
            if text in seen:
                raise SceneError(f"grid.{key}", f"value {v!r} is given twice; give each once")
            seen.add(text)
        axes.append([(key, v) for v in values])
    return [dict(combo) for combo in itertools.product(*axes)]


def _runs(raw: Any) -> list[dict[str, Any]]:
    if not isinstance(raw, list) or not raw:
        raise SceneError("runs", f"got {raw!r}; valid: {KEYS['runs']}")
    out = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict) or not item:
            raise SceneError(f"runs.{i}", f"got {item!r}; valid: a mapping key.path -> value")
        out.append({_key_path(k, f"runs.{i}"): v for k, v in item.items()})
    return out


def _plot(raw: Any, keys: tuple[str, ...]) -> PlotSpec | None:
    if raw is False:
        return None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise SceneError("plot", f"got {raw!r}; valid: {KEYS['plot']}, or false for no plot")
    for k in raw:
        if k not in ("x", "y", "series"):
            raise SceneError(f"plot.{k}", "is not a plot key; valid: x, y, series")
    x = raw.get("x", keys[0])
    if x not in keys:
        raise SceneError("plot.x", f"got {x!r}; valid: a swept key ({', '.join(keys)})")
    series = raw.get("series")
    if series is not None and (series not in keys or series == x):
        others = [k for k in keys if k != x]
        raise SceneError(
            "plot.series",
            f"got {series!r}; valid: a swept key other than x ({', '.join(others) or 'none'})",
        )
    y = raw.get("y")
    if y is not None and (
        not isinstance(y, str) or not all(y.split(".")) or y in RESERVED or y in keys
    ):
        raise SceneError(
            "plot.y", f"got {y!r}; valid: a figure of summary.json, e.g. final_kinetic_energy_J"
        )
    return PlotSpec(x, y, series)


def default_outputs(scene: SceneConfig) -> list[str]:
    """Figures collected when the sweep file names none: the development result of toner
    scenes, the bed of vessel scenes, the final kinetic energy and the largest overlap."""
    out = []
    if scene.forces.electrostatic is not None:
        out += [f"development.{k}.{q}" for k in ("image_area", "fog") for q in ("mass_kg", "count")]
        out += ["development.on_roll.count", "development.in_flight.count"]
    if scene.vessel is not None:
        out += ["bed_height_m", "packing_fraction", "mean_coordination_bed"]
    return out + ["final_kinetic_energy_J", "max_overlap_over_radius"]


def load_sweep(
    path: str | Path, out: str | Path | None = None, overrides: list[str] | None = None
) -> Sweep:
    """Read and check a sweep file (not yet its scenes: see :func:`check_scenes`).

    out replaces the file's ``out``; overrides (``key.path=value``, the CLI's ``--set``) are
    added to its ``set``, and so are part of the run ids. Raises SceneError naming the key.
    """
    path = Path(path)
    raw = load_yaml_file(path, "sweep file")
    if not isinstance(raw, dict):
        raise SceneError("", f"a sweep file is a mapping with the keys {', '.join(KEYS)}")
    for key in raw:
        if key not in KEYS:
            raise SceneError(str(key), f"is not a sweep key; valid: {', '.join(KEYS)}")
    base = raw.get("base")
    if not isinstance(base, str) or not base:
        raise SceneError("base", f"got {base!r}; valid: {KEYS['base']}, e.g. ../toner.yaml")
    fixed = _fixed(raw.get("set") or []) + _fixed(overrides or [])
    if ("grid" in raw) == ("runs" in raw):
        raise SceneError("grid", "give either grid (every combination) or runs (a list), once")
    combos = _grid(raw["grid"]) if "grid" in raw else _runs(raw["runs"])
    keys = tuple(dict.fromkeys(k for c in combos for k in c))
    fixed_keys = {item.split("=", 1)[0].strip() for item in fixed}
    for k in keys:
        for f in fixed_keys:
            if k == f or k.startswith(f + ".") or f.startswith(k + "."):
                raise SceneError(
                    k, f"is swept and also fixed by set or --set ({f}=...); give it once"
                )
    runs: list[Run] = []
    ids: dict[str, int] = {}
    for i, values in enumerate(combos):
        where = f"runs.{i}" if "runs" in raw else "grid"
        rid = _run_id(fixed, values)
        if rid in ids:
            raise SceneError(where, f"runs {ids[rid]} and {i} are the same run; give each once")
        ids[rid] = i
        ov = tuple(_override(k, v, f"{where}.{k}") for k, v in values.items())
        runs.append(Run(i, values, ov, rid))
    outputs = _str_list(raw.get("outputs") or [], "outputs", KEYS["outputs"])
    for o in outputs:
        if o in RESERVED or o in keys or outputs.count(o) > 1:
            raise SceneError(
                "outputs",
                f"{o!r} is given twice, swept or a column of its own ({', '.join(RESERVED)})",
            )
    out_raw = raw.get("out", str(Path("renders") / "sweeps" / path.stem))
    if not isinstance(out_raw, str) or not out_raw:
        raise SceneError("out", f"got {out_raw!r}; valid: {KEYS['out']}")
    base_path = (path.parent / base).resolve()
    if not base_path.is_file():
        raise SceneError("base", f"scene file {str(base_path)!r} ({base!r}) does not exist")
    return Sweep(
        path=path,
        name=path.stem,
        base=base_path,
        fixed=fixed,
        keys=keys,
        runs=runs,
        outputs=outputs,
        plot=_plot(raw.get("plot"), keys),
        out=Path(out if out is not None else out_raw).resolve(),
    )


def check_scenes(sweep: Sweep, extra: tuple[str, ...] = ()) -> list[SceneConfig]:
    """Load every run's scene (raising SceneError on the first bad one, naming the run), and
    fill in the default outputs (and the plot's y) from the first run's scene."""
    scenes = []
    for run in sweep.runs:
        try:
            scenes.append(load_scene(sweep.base, sweep.overrides(run, extra)))
        except SceneError as exc:
            what = f"run {run.index} ({run.label()})"
            raise SceneError("", f"{what}: {exc}") from None
    if not sweep.outputs:
        sweep.outputs = default_outputs(scenes[0])
    if sweep.plot is not None:
        if sweep.plot.y is None:
            sweep.plot = replace(sweep.plot, y=sweep.outputs[0])
        elif sweep.plot.y not in sweep.outputs:
            sweep.outputs.append(sweep.plot.y)
    return scenes


def is_number(value: Any) -> bool:
    """Whether value is a real number (not a bool) that is finite."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
