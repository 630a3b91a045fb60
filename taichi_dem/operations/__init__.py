"""Writers and analyzers acting on a run at triggers (see :mod:`.base`).

:func:`operations_for` builds the list a scene's ``output`` section asks for.
"""

from __future__ import annotations

from typing import Any

from .analysis import Development, FieldPlots, PackingMetrics
from .base import Operation, OutputError, Run, Trigger
from .checkpoints import Checkpoints
from .development import DevelopmentSeries
from .frames import Frames, scene_view, size_classes
from .lost import LostParticles, LostParticlesError
from .state_files import FinalState, write_state
from .timeseries import TimeSeries
from .vtk_frames import VTKFrames


def operations_for(sim: Any, total: int, gui: bool = False) -> list[Operation]:
    """The operations of a run of `total` steps from the scene's output section."""
    o = sim.scene.output
    sample = max(1, total // o.timeseries_samples)
    frame = max(1, total // o.frames)
    ops: list[Operation] = []
    es = sim.scene.forces.electrostatic
    toner_scene = es is not None and es.enabled
    if toner_scene:
        ops.append(FieldPlots())
    ops.append(TimeSeries(sample))
    ops.append(LostParticles(sample))
    if o.png or o.video or gui:
        ops.append(Frames(frame, o.png, o.video, gui))
    if o.vtk:
        ops.append(VTKFrames(frame))
    ops.append(Checkpoints(o.checkpoint_every or 0, o.checkpoint_interval, sample))
    ops.append(PackingMetrics())
    if toner_scene:
        ops.append(DevelopmentSeries(max(1, total // min(o.timeseries_samples, 200))))
        ops.append(Development())
    ops.append(FinalState(o.state))
    return ops


__all__ = [
    "Checkpoints",
    "Development",
    "DevelopmentSeries",
    "FieldPlots",
    "FinalState",
    "Frames",
    "LostParticles",
    "LostParticlesError",
    "Operation",
    "OutputError",
    "PackingMetrics",
    "Run",
    "TimeSeries",
    "Trigger",
    "VTKFrames",
    "operations_for",
    "scene_view",
    "size_classes",
    "write_state",
]
