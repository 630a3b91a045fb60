"""The final state: state_final.npz after a completed run, state_last_good.npz otherwise.

x, y, vx, vy, omega, radius, material, contacts per particle, time and step, written
atomically: the file on disk is always complete. (The whole restartable state, with contact
history, is in the checkpoints.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checkpoint import atomic_write
from .base import Operation, OutputError, Run, Trigger


def write_state(sim: Any, path: Any) -> None:
    """Write sim's state (numpy .npz, SI units) to path atomically."""
    st = sim.state()

    def write(fh: Any) -> None:
        np.savez(
            fh,
            x=st["x"],
            y=st["y"],
            vx=st["vx"],
            vy=st["vy"],
            omega=st["omega"],
            radius=st["radius"],
            material=st["material"],
            contacts=st["contacts"],
            time=sim.time,
            step=sim.step_count,
        )

    atomic_write(path, write)


class FinalState(Operation):
    """state_final.npz (completed) or state_last_good.npz (stopped or failed) at the end."""

    files = ("state_final.npz", "state_last_good.npz")
    trigger = Trigger(at_end=True)
    finish_last = True  # written when the disk is full: the space reserve is its

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled

    def finish(self, run: Run) -> None:
        name = "state_final.npz" if run.status == "completed" else "state_last_good.npz"
        if run.status == "completed" and not self.enabled:
            return
        try:
            write_state(run.sim, run.out / name)
        except OSError as exc:
            raise OutputError(f"writing {run.out / name}: {exc.strerror or exc}") from None
