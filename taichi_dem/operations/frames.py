"""Frames: PNG files and an MP4 video, drawn in a separate process while the run steps.

The render process (numpy and Pillow only, no Taichi) receives each frame's positions through
a bounded queue, draws it with :class:`~taichi_dem.render.FrameRenderer`, saves the PNG and
feeds the video encoder, so drawing and encoding overlap stepping on another core. It ignores
SIGINT/SIGTERM (the main process decides) and finalises the video when told to, also after
an interrupt. A failed write is reported back and stops the run at the next check with one
line naming the file.
"""

from __future__ import annotations

import math
import os
import queue
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import workers
from ..render import Band, SceneView
from ..render_worker import WARNING, render_worker
from . import carry
from .base import Operation, OutputError, Run, Trigger


def scene_view(sim: Any, width: int) -> SceneView:
    """The drawing box, walls and marks of a scene."""
    s = sim.scene
    xlo, xhi, ylo, yhi = sim.box
    walls = sim.walls.drawing_segments(sim.box)
    bands = []
    es = s.forces.electrostatic
    if es is not None:
        from ..latent_image import profile_of

        # each image area of the OPC profile (the paper's |x| < b or the latent image's), once
        # per field period inside the box (the pattern repeats every 2 L)
        prof = profile_of(es)
        two_l = prof.period_m
        for i, (a, b) in enumerate(prof.areas_m):
            for k in range(math.floor((xlo - b) / two_l), math.ceil((xhi - a) / two_l) + 1):
                lo, hi = a + k * two_l, b + k * two_l
                if hi <= xlo or lo >= xhi:
                    continue
                label = "image area" if (k == 0 and i == 0) else ""
                bands.append(Band(max(lo, xlo), min(hi, xhi), 0.0, (240, 200, 40), label))
    pad = 0.02 * (xhi - xlo)
    return SceneView(
        xmin_m=xlo if s.domain.periodic_x else xlo - pad,
        xmax_m=xhi if s.domain.periodic_x else xhi + pad,
        ymin_m=ylo - pad,
        ymax_m=yhi + pad,
        width_px=width,
        walls=walls,
        bands=bands,
        periodic_x=s.domain.periodic_x,
        title=s.name,
    )


def size_classes(radius: np.ndarray) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """Colour index by radius (distinct radii, or the 4 quartiles of continuous sizes, labelled
    with their radius ranges) and a legend."""
    uniq = np.unique(radius)
    if uniq.size <= 6:
        idx = np.searchsorted(uniq, radius)
        legend = [
            (k, f"r = {r * 1e6:.3g} um" if r < 1e-3 else f"r = {r * 1e3:.3g} mm")
            for k, r in enumerate(uniq)
        ]
        return idx, legend
    edges = np.quantile(radius, [0.25, 0.5, 0.75])
    idx = np.searchsorted(edges, radius)
    bounds = [float(radius.min()), *map(float, edges), float(radius.max())]
    scale, unit = (1e6, "um") if bounds[-1] < 1e-3 else (1e3, "mm")
    return idx, [
        (k, f"r {bounds[k] * scale:.3g}-{bounds[k + 1] * scale:.3g} {unit}") for k in range(4)
    ]


class Frames(Operation):
    """PNG frames (frames/frame_NNNNN.png) and the video <scene>.mp4, every `period` steps."""

    def __init__(self, period: int, png: bool, video: bool, gui: bool = False) -> None:
        self.trigger = Trigger(period=period, at_start=True, at_end=True)
        self.png, self.video, self.gui = png, video, gui
        self.count = 0
        self._worker: workers.Worker | None = None
        self._live: Any = None
        self._done = False
        self._from_pngs = False  # a resumed run's video is remade from all PNG frames

    def _video_path(self, run: Run) -> Path:
        return run.out / f"{run.sim.scene.name}.mp4"

    def attach(self, run: Run) -> None:
        sim = run.sim
        o = sim.scene.output
        self.files = ("frames", f"{sim.scene.name}.mp4")
        frames = run.out / "frames"
        if self.png:
            frames.mkdir(exist_ok=True)
        prefix = self._carry(run, frames) if run.resumed else None
        self.view = scene_view(sim, o.image_width)
        colour, legend = size_classes(sim.particles.radius)
        self.colour = colour
        # a resumed run with PNG frames of the whole run remakes its video from them at the end
        video_here = self.video and not (run.resumed and self._from_pngs)
        setup = {
            "view": self.view,
            "radius": sim.particles.radius,
            "colour": colour,
            "legend": legend,
            "png_dir": str(frames) if self.png else None,
            "video": str(self._video_path(run)) if video_here else None,
            "video_prefix": prefix,
            "fps": o.fps,
            "parent_pid": os.getpid(),
        }
        if self.png or video_here:
            self._worker = workers.start(render_worker, (setup,), jobs=8)
        if self.gui:
            from .live_view import LiveView

            self._live = LiveView(sim, self.view)

    def _carry(self, run: Run, frames: Path) -> dict[str, Any] | None:
        """On a resumed run: keep (renumbered) the PNG frames a run never stopped would have
        drawn before the checkpoint, remove the rest; decide where the video's earlier part
        comes from: the PNGs, else the earlier video (the prefix of frames the render worker
        copies from it), else nowhere (a warning says the video starts at the checkpoint)."""
        step = run.sim.step_count
        p_new = self.trigger.period
        p_old = carry.old_period(run, lambda s: s.output.frames, p_new)
        old = carry.old_scene(run)
        old_png = old.output.png if old is not None else self.png
        new_index = carry.index_map(run, p_old, p_new)
        first = carry.first_index(step, p_new)
        if frames.is_dir():
            found = {int(f.stem.split("_")[1]): f for f in frames.glob("frame_*.png")}
            kept = carry.renumber(found, new_index, lambda j: frames / f"frame_{j:05d}.png")
            lack = carry.missing(set(kept), first)
            if self.png and lack:
                why = "output.png was off" if not old_png else "the earlier run did not draw them"
                run.warn(
                    f"frames/ lacks {len(lack)} of the {first} frames before step {step} "
                    f"(first missing: frame_{lack[0]:05d}.png): {why}"
                )
        self._from_pngs = self.png and bool(old_png)
        vp = self._video_path(run)
        if not self.video or self._from_pngs:
            if vp.exists():
                vp.unlink()
            return None
        if not vp.exists():
            if step > 0:
                run.warn(f"{vp.name} starts at step {step}: the earlier run wrote no video")
            return None
        aside = vp.with_name(f".{vp.stem}.before.mp4")
        os.replace(vp, aside)
        n_old = carry.first_index(step, p_old) + 1
        order = sorted((j, k) for k in range(n_old) if (j := new_index(k)) is not None)
        if carry.missing({j for j, _ in order}, first):
            run.warn(
                f"{vp.name}: the earlier video lacks frames a run never stopped would have "
                f"before step {step} (its frames were every {p_old} steps, now {p_new})"
            )
        return {"path": str(aside), "frames": [k for _, k in order], "until": first}

    def index(self, step: int) -> int:
        return step // self.trigger.period if self.trigger.period else 0

    def act(self, run: Run) -> None:
        sim = run.sim
        k = sim.kinematics()
        lines = [f"t = {sim.time * 1e3:.3f} ms   step {sim.step_count}", f"N = {sim.n}"]
        bar = None
        es = sim.scene.forces.electrostatic
        if es is not None and es.enabled:
            from ..electrostatics import roll_voltage

            vdev = float(roll_voltage(sim.time, sim.waveform))
            bar = (vdev, min(es.v_low, 0.0), max(es.v_high, 0.0), f"roll {vdev:+.0f} V")
        if self._worker is not None:
            job = (self.index(sim.step_count), k[:, 0], k[:, 1], lines, bar)
            while True:  # a renderer that died with the queue full must not hang the run
                self.check(run)
                try:
                    self._worker.jobs.put(job, timeout=1.0)
                    break
                except queue.Full:
                    continue
        if self._live is not None:
            self._live.show(k, self.colour)
        self.count += 1

    def check(self, run: Run) -> None:
        if self._worker is None:
            return
        while (msg := self._worker.error()) is not None:
            if msg == "done":
                self._done = True
            elif msg.startswith(WARNING):
                run.warn(msg[len(WARNING) :])
            else:
                raise OutputError(f"writing {msg}")
        if not self._worker.alive() and not self._done:
            raise OutputError("the frame renderer stopped unexpectedly")

    def finish(self, run: Run) -> None:
        if self._live is not None:
            self._live.close()
        w = self._worker
        if w is None:
            self._remake_video(run)
            return
        while w.alive():  # the stop sign, unless the renderer is gone
            try:
                w.jobs.put(None, timeout=1.0)
                break
            except queue.Full:
                continue
        w.stop(600)
        errors = []
        while (msg := w.error()) is not None:
            if msg.startswith(WARNING):
                run.warn(msg[len(WARNING) :])
            elif msg == "done":
                self._done = True
            else:
                errors.append(msg)
        self._worker = None
        if not self._done:
            self._check_orphan_video(run)
        if errors and run.status in ("completed", "running"):
            raise OutputError(f"writing {errors[0]}")
        self._remake_video(run)

    def _check_orphan_video(self, run: Run) -> None:
        """The renderer died (killed): its encoder finishes the file on its own when its
        input closes; a video still incomplete after 10 s is removed with a warning."""
        from ..video import is_complete

        path = self._video_path(run)
        if not self.video or not path.exists():
            return
        t0 = time.monotonic()
        while not is_complete(path) and time.monotonic() - t0 < 10.0:
            time.sleep(0.2)
        if not is_complete(path):
            path.unlink()
            run.warn(f"{path.name} removed: the frame renderer stopped and left it unplayable")

    def _remake_video(self, run: Run) -> None:
        """A resumed run's video, encoded from all PNG frames (the earlier one was partial);
        one that cannot be finished is removed with a warning, never left unplayable."""
        if not (run.resumed and self.video and self._from_pngs):
            return
        from PIL import Image

        from ..video import VideoWriter, is_complete

        path = self._video_path(run)
        frames = sorted((run.out / "frames").glob("frame_*.png"))
        try:
            with VideoWriter(path, fps=run.sim.scene.output.fps) as v:
                for f in frames:
                    v.append(np.asarray(Image.open(f).convert("RGB")))
        except OSError as exc:
            if path.exists() and not is_complete(path):
                path.unlink()
                run.warn(f"{path.name} removed: it could not be finalised ({exc})")
            raise OutputError(f"writing {path}: {exc}") from None

    def report(self, run: Run) -> dict[str, Any]:
        return {"frames": self.count}
