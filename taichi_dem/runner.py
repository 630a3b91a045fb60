"""Running a scene to its outputs: frames, video, state, time series and summary.

Every output is written as the run goes (time series rows are flushed, frames saved, the
video finalised on any exit), so a run that fails part-way keeps what it already wrote and
adds ``state_last_good.npz`` and a ``summary.json`` whose ``status`` says what happened.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from .render import Band, FrameRenderer, SceneView, VideoWriter, save_png
from .simulation import BlowUpError, Simulation


class Progress:
    """A one-line progress bar on stderr: step, simulated time, rate and ETA."""

    def __init__(self, total: int, dt: float, quiet: bool = False) -> None:
        self.total, self.dt, self.quiet = total, dt, quiet
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def update(self, step: int, force: bool = False) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if not force and now - self.last < (0.2 if self.tty else 5.0):
            return
        self.last = now
        el = max(now - self.t0, 1e-9)
        rate = step / el
        eta = (self.total - step) / rate if rate > 0 else math.inf
        frac = step / max(self.total, 1)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        line = (
            f"[{bar}] step {step}/{self.total}  t = {step * self.dt:.4g} s  "
            f"{rate:,.0f} steps/s  ETA {eta:,.1f} s"
        )
        sys.stderr.write(("\r" + line) if self.tty else (line + "\n"))
        if force and self.tty:
            sys.stderr.write("\n")
        sys.stderr.flush()


def scene_view(sim: Simulation, width: int) -> SceneView:
    """The drawing box, walls and marks of a scene."""
    s = sim.scene
    xlo, xhi, ylo, yhi = sim.box
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = []
    for w in s.all_walls():
        if w.kind == "segment":
            assert w.p0 is not None and w.p1 is not None
            walls.append(((w.p0[0], w.p0[1]), (w.p1[0], w.p1[1])))
        else:
            px, py = w.point  # type: ignore[misc]
            nx, ny = w.normal  # type: ignore[misc]
            if abs(ny) >= abs(nx):  # horizontal-ish: span the box in x
                walls.append(((xlo, py), (xhi, py)))
            else:
                walls.append(((px, ylo), (px, yhi)))
    bands = []
    es = s.forces.electrostatic
    if es is not None:
        b, two_l = es.image_half_width, 2.0 * es.half_period
        # one band per field period inside the box (the image pattern repeats every 2 L)
        for k in range(math.ceil((xlo - b) / two_l), math.floor((xhi + b) / two_l) + 1):
            c = k * two_l
            label = "image area" if k == 0 else ""
            bands.append(Band(max(c - b, xlo), min(c + b, xhi), 0.0, (240, 200, 40), label))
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
    """Colour index by radius (distinct radii, or 4 bins for continuous sizes) and a legend."""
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
    return idx, [(k, f"size quartile {k + 1}") for k in range(4)]


def _bed_metrics(sim: Simulation, st: dict[str, np.ndarray]) -> dict[str, float]:
    """Bed height, area packing fraction and mean coordination of the particles in contact."""
    s = sim.scene
    out: dict[str, float] = {"mean_coordination": float(st["contacts"].mean())}
    if s.vessel is None:
        return out
    inbed = st["contacts"] > 0
    if not inbed.any():
        return out
    top = float((st["y"] + st["radius"])[inbed].max() - s.vessel.floor)
    width = s.vessel.xmax - s.vessel.xmin
    area = float((math.pi * st["radius"][inbed] ** 2).sum())
    out["bed_height_m"] = top
    out["packing_fraction"] = area / (width * top)
    out["mean_coordination_bed"] = float(st["contacts"][inbed].mean())
    return out


def run_scene(
    sim: Simulation,
    out_dir: str | Path | None = None,
    quiet: bool = False,
    gui: bool = False,
) -> dict[str, Any]:
    """Run the scene to its end writing every output; returns the summary dict."""
    s = sim.scene
    o = s.output
    out = Path(out_dir or o.dir or Path("renders") / s.name)
    out.mkdir(parents=True, exist_ok=True)
    frames_dir = out / "frames"
    if o.png:
        frames_dir.mkdir(exist_ok=True)
    if s.forces.electrostatic is not None:
        from .toner_plots import plot_potential, plot_waveform

        plot_potential(sim.field_params, s.forces.electrostatic.v_low, out / "potential.png")
        plot_waveform(sim.waveform, out / "waveform.png")
    total = s.simulation.n_steps
    sample_every = max(1, total // o.timeseries_samples)
    frame_every = max(1, total // o.frames)
    view = scene_view(sim, o.image_width)
    renderer = FrameRenderer(view)
    colour, legend = size_classes(sim.particles.radius)
    live = _LiveView(sim, view) if gui else None

    summary: dict[str, Any] = {
        "scene": s.name,
        "particles": sim.n,
        "dt_s": s.simulation.dt,
        "dt_limit_s": sim.limit.dt_limit,
        "dt_limit_mode": sim.limit.mode,
        "precision": s.simulation.precision,
        "arch": sim.arch,
        "mode": sim.mode,
        "status": "running",
    }
    progress = Progress(total, s.simulation.dt, quiet)
    ts_file = (out / "timeseries.csv").open("w", newline="")
    ts = csv.writer(ts_file)
    ts.writerow(["time_s", "step", "kinetic_energy_J", "contacts", "max_overlap_over_radius"])
    video = VideoWriter(out / f"{s.name}.mp4", fps=o.fps) if o.video else None
    writer = ThreadPoolExecutor(max_workers=1)
    pending: list[Future] = []
    t_start = time.perf_counter()
    compile_s = 0.0
    step_s = 0.0
    max_overlap = 0.0
    frame_no = 0

    def sample() -> None:
        nonlocal max_overlap
        d = sim.diagnostics()
        max_overlap = max(max_overlap, d["max_overlap_ratio"])
        ts.writerow(
            [
                f"{sim.time:.9g}",
                sim.step_count,
                f"{sim.kinetic_energy():.9g}",
                d["contacts"],
                f"{d['max_overlap_ratio']:.6g}",
            ]
        )
        ts_file.flush()

    def frame() -> None:
        nonlocal frame_no
        st = sim.state()
        lines = [f"t = {sim.time * 1e3:.3f} ms   step {sim.step_count}", f"N = {sim.n}"]
        bar = None
        es = s.forces.electrostatic
        if es is not None:
            from .electrostatics import roll_voltage

            vdev = float(roll_voltage(sim.time, sim.waveform))
            bar = (vdev, min(es.v_low, 0.0), max(es.v_high, 0.0), f"roll {vdev:+.0f} V")
        img = renderer.render(st["x"], st["y"], st["radius"], colour, lines, bar, legend)
        # encoding runs on a writer thread, overlapping the next chunk of steps
        if o.png:
            pending.append(
                writer.submit(save_png, img, frames_dir / f"frame_{frame_no:05d}.png", 1)
            )
        if video is not None:
            pending.append(writer.submit(video.append, img))
        if live is not None:
            live.show(st, colour)
        frame_no += 1

    try:
        # compile (and run one step): timed apart from the run
        t0 = time.perf_counter()
        sim.diagnostics()
        frame()
        sample()
        sim.advance(1)
        compile_s = time.perf_counter() - t0
        t_run0 = time.perf_counter()
        next_sample = sample_every
        next_frame = frame_every
        while sim.step_count < total:
            target = min(next_sample, next_frame, total)
            if target > sim.step_count:
                t_adv = time.perf_counter()
                sim.advance(target - sim.step_count)
                step_s += time.perf_counter() - t_adv
            if sim.step_count >= next_sample:
                sample()
                next_sample += sample_every
            if sim.step_count >= next_frame:
                frame()
                next_frame += frame_every
            progress.update(sim.step_count)
        run_s = time.perf_counter() - t_run0
        progress.update(sim.step_count, force=True)
        summary["status"] = "completed"
    except BlowUpError as exc:
        summary["status"] = f"stopped: {exc}"
        _write_state(sim, out / "state_last_good.npz")
        run_s = time.perf_counter() - t_start - compile_s
        raise
    except BaseException as exc:  # keep what was written, then re-raise
        summary["status"] = f"failed: {type(exc).__name__}: {exc}"
        _write_state(sim, out / "state_last_good.npz")
        run_s = time.perf_counter() - t_start - compile_s
        raise
    finally:
        writer.shutdown(wait=True)
        for fut in pending:
            if fut.exception() is not None and summary["status"] == "completed":
                summary["status"] = f"failed writing output: {fut.exception()}"
        ts_file.close()
        if video is not None:
            video.close()
        if live is not None:
            live.close()
        st = sim.state()
        steps_run = max(sim.step_count - 1, 1)
        summary.update(
            {
                "steps": sim.step_count,
                "simulated_time_s": sim.time,
                "wall_time_s": {
                    "compile": compile_s,
                    "run": run_s,
                    "stepping": step_s,
                    "output": max(run_s - step_s, 0.0),
                    "total": time.perf_counter() - t_start,
                },
                "particle_steps_per_s": sim.n * steps_run / max(step_s, 1e-9),
                "final_kinetic_energy_J": sim.kinetic_energy(),
                "max_overlap_over_radius": max_overlap,
                "neighbour_rebuilds": sim.rebuilds,
                "table_growths": sim.growths,
                "table_capacity": sim.capacity,
                "frames": frame_no,
            }
        )
        summary.update(_bed_metrics(sim, st))
        if s.forces.electrostatic is not None:
            from .toner import development_summary

            summary["development"] = development_summary(sim)
        if summary["status"] == "completed":
            _write_state(sim, out / "state_final.npz")
        if max_overlap > s.contact.max_overlap_ratio:
            summary["warning"] = (
                f"largest overlap / radius {max_overlap:.3g} exceeded "
                f"contact.max_overlap_ratio = {s.contact.max_overlap_ratio}, the overlap the dt "
                "limit assumes; consider a smaller dt"
            )
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    if "warning" in summary and not quiet:
        print(f"warning: {summary['warning']}", file=sys.stderr)
    return summary


def _write_state(sim: Simulation, path: Path) -> None:
    st = sim.state()
    np.savez(
        path,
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


class _LiveView:
    """A live Taichi window (ti.GUI); says clearly and carries on headless without a display."""

    def __init__(self, sim: Simulation, view: SceneView) -> None:
        self.gui = None
        self.view = view
        if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
            print(
                "--gui: no display found (DISPLAY is not set); running headless, frames are "
                "still written to the output folder",
                file=sys.stderr,
            )
            return
        try:
            import taichi as ti

            w = view.width_px
            h = int(w * (view.ymax_m - view.ymin_m) / (view.xmax_m - view.xmin_m))
            self.gui = ti.GUI(sim.scene.name, res=(w, h), background_color=0xFFFFFF)
            self.res = (w, h)
        except Exception as exc:  # no usable display
            print(f"--gui: cannot open a window ({exc}); running headless", file=sys.stderr)
            self.gui = None

    def show(self, st: dict[str, np.ndarray], colour: np.ndarray) -> None:
        if self.gui is None or not self.gui.running:
            return
        v = self.view
        sx = 1.0 / (v.xmax_m - v.xmin_m)
        sy = 1.0 / (v.ymax_m - v.ymin_m)
        pos = np.stack([(st["x"] - v.xmin_m) * sx, (st["y"] - v.ymin_m) * sy], 1)
        palette = np.array([(r << 16) + (g << 8) + b for r, g, b in v.palette])
        self.gui.circles(
            pos,
            radius=np.maximum(st["radius"] * sx * self.res[0], 1.0),
            color=palette[colour % len(palette)],
        )
        for a, b in v.walls:
            self.gui.line(
                ((a[0] - v.xmin_m) * sx, (a[1] - v.ymin_m) * sy),
                ((b[0] - v.xmin_m) * sx, (b[1] - v.ymin_m) * sy),
                color=0x222222,
            )
        self.gui.show()

    def close(self) -> None:
        if self.gui is not None:
            self.gui.close()
