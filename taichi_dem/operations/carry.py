"""What a resumed run keeps of the outputs written before its checkpoint.

A resumed run may change its length and output settings (:data:`taichi_dem.checkpoint.
RESUMABLE`), and with them the periods of its samples and frames (``total // count`` steps).
It keeps what a run of the new settings never stopped would have written before the
checkpoint's step S: the samples and frames at multiples of the new period below S, frames
renumbered; what lies at S or beyond is written again. The last frame of an earlier run that
ended at S (drawn at its end, under the index of the period before) shows step S and is drawn
again. Where the earlier outputs lack something the new run would have written before S (the
old period does not divide the new one, or the output was off), the run says so in a warning.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..config import load_scene
from .base import Run


def period(total: int, count: int) -> int:
    """Steps between samples (or frames) of a run of total steps with count of them."""
    return max(1, total // count)


def old_scene(run: Run) -> Any:
    """The scene of the run a resumed run continues (None: not resumed, or not known)."""
    if not run.resumed or not run.origin:
        return None
    return load_scene(run.origin["scene"])


def old_period(run: Run, count: Callable[[Any], int], new: int) -> int:
    """The period the earlier run used for an output (count: its number over a run, from a
    scene); new where the earlier run is not known."""
    old = old_scene(run)
    if old is None:
        return new
    return period(old.simulation.n_steps, count(old))


def index_map(run: Run, p_old: int, p_new: int) -> Callable[[int], int | None]:
    """Old frame index -> new frame index of the frames a resumed run keeps (None: dropped)."""
    step = run.sim.step_count
    old = old_scene(run)
    ended_here = old is not None and old.simulation.n_steps == step and step % p_old != 0
    last_old = step // p_old

    def new_index(k: int) -> int | None:
        s = k * p_old
        if s >= step or s % p_new or (ended_here and k == last_old):
            return None
        return s // p_new

    return new_index


def renumber(
    files: dict[int, Path], new_index: Callable[[int], int | None], name: Callable[[int], Path]
) -> dict[int, Path]:
    """Rename files (by old index) to name(new index), removing those new_index drops; the
    kept files by new index. Renames go in the order that never overwrites a file not yet
    moved (new indices are a monotonic function of the old ones)."""
    moves = {k: new_index(k) for k in files}
    shrinking = all(j is None or j <= k for k, j in moves.items())
    kept: dict[int, Path] = {}
    for k in sorted(files, reverse=not shrinking):
        j = moves[k]
        if j is None:
            files[k].unlink()
            continue
        target = name(j)
        if target != files[k]:
            os.replace(files[k], target)
        kept[j] = target
    return kept


def missing(kept: set[int], first: int) -> list[int]:
    """Indices below first a run never stopped would have, that the kept outputs lack."""
    return [j for j in range(first) if j not in kept]


def first_index(step: int, p: int) -> int:
    """The first frame index at or after step (those below it are kept, the rest redrawn)."""
    return -(-step // p)
