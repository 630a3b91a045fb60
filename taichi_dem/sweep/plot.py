"""sweep.png: a summary figure of the completed runs against a swept value, one line per series.

The axes are labelled with each key's name and unit from the scene's declarations (or a
summary figure's key), in the unit of the field (:mod:`taichi_dem.quantities`: V, um, ng,
mg/cm^2); sweep.csv keeps the SI values. matplotlib's object API on the Agg canvas (no pyplot,
no global backend switch), as in :mod:`taichi_dem.toner_plots`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..quantities import axis_label, quantity
from .spec import Run, Sweep, format_value, is_number
from .table import ResultTable

__all__ = ["plot_sweep", "series_of", "sweep_figure"]


def series_of(sweep: Sweep, table: ResultTable) -> dict[str, list[tuple[Any, float]]]:
    """Completed runs' (x, y) points by series label, each sorted by x where x is numeric.

    The series are the values of plot.series; without it, the values of every other swept
    key (so that a line never joins runs that differ in anything but x).
    """
    p = sweep.plot
    assert p is not None and p.y is not None
    group = [p.series] if p.series else [k for k in sweep.keys if k != p.x]
    lines: dict[str, list[tuple[Any, float]]] = {}
    for run in sweep.runs:
        y = table.value(run, p.y)
        if y is None or not math.isfinite(y) or p.x not in run.values:
            continue
        label = _label(run, group)
        lines.setdefault(label, []).append((run.values[p.x], y))
    for pts in lines.values():
        if all(is_number(x) for x, _ in pts):
            pts.sort(key=lambda xy: xy[0])
    return lines


def _label(run: Run, keys: list[str]) -> str:
    """'name = value, ...' of the run's values of keys (a key the run leaves alone: omitted)."""
    return ", ".join(
        f"{k.rsplit('.', 1)[-1]} = {format_value(run.values[k])}" for k in keys if k in run.values
    )


def sweep_figure(sweep: Sweep, table: ResultTable) -> Figure | None:
    """The figure of plot.y against plot.x of the completed runs; None when none completed."""
    assert sweep.plot is not None and sweep.plot.y is not None
    lines = series_of(sweep, table)
    if not lines:
        return None
    xs_all = [float(x) for pts in lines.values() for x, _ in pts if is_number(x)]
    numeric_x = len(xs_all) == sum(len(p) for p in lines.values())
    if numeric_x:
        xlabel, fx = axis_label(sweep.plot.x, xs_all)
    else:
        xlabel, fx = quantity(sweep.plot.x).name, 1.0
    ylabel, fy = axis_label(sweep.plot.y, [y for pts in lines.values() for _, y in pts])
    fig = Figure(figsize=(6.5, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for label, pts in lines.items():
        xs = [x * fx if numeric_x else format_value(x) for x, _ in pts]
        ax.plot(xs, [y * fy for _, y in pts], marker="o", lw=1.2, ms=4, label=label or None)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.4, alpha=0.5)
    n = sum(len(p) for p in lines.values())
    ax.set_title(f"sweep {sweep.name}: {n} of {len(sweep.runs)} runs completed", fontsize=9)
    if len(lines) > 1 or next(iter(lines)):
        ax.legend(fontsize=8)
    return fig


def plot_sweep(sweep: Sweep, table: ResultTable, path: Path, dpi: int = 150) -> Path | None:
    """Plot plot.y against plot.x of the completed runs to path; None when none completed."""
    fig = sweep_figure(sweep, table)
    if fig is None:
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path
