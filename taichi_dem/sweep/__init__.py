"""Parameter sweeps: many runs of one base scene on dask.distributed, gathered into a table.

``python -m taichi_dem.sweep SWEEP.yaml`` (see ``docs/user-guide/sweeps.md``). Modules: :mod:`.spec`
(sweep files), :mod:`.task` (one run, in a worker), :mod:`.table` (sweep.csv), :mod:`.plot`
(sweep.png), :mod:`.execute` (the dask side, needs the ``sweep`` extra) and :mod:`.cli`.
"""

from .spec import PlotSpec, Run, Sweep, check_scenes, load_sweep

__all__ = ["PlotSpec", "Run", "Sweep", "check_scenes", "load_sweep"]
