"""Helpers of the fault tests: tiny scenes written as files, command-line runs in subprocesses
and what their outputs must satisfy (playable videos, readable files)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from conftest import FLOOR, scene

R = 1e-3  # m


def tiny(steps: int = 400, name: str = "tiny", **sections: Any) -> dict[str, Any]:
    """Two glass beads (r = 1 mm) dropping onto a floor under gravity, dt = 1e-6 s: a scene
    that steps at millions of steps per second, so a run of 1e9 steps is 'forever'."""
    items = [{"x": 0.0, "y": 0.0011, "radius": R}, {"x": 0.0025, "y": 0.0013, "radius": R}]
    s = scene(items, 1e-6, steps, walls=[FLOOR], forces={"gravity": [0.0, -9.81]})
    s["name"] = name
    s["output"] = {"frames": 4, "fps": 10, "timeseries_samples": 20, "image_width": 64}
    for k, v in sections.items():
        if isinstance(v, dict) and isinstance(s.get(k), dict):
            s[k].update(v)
        else:
            s[k] = v
    return s


def write_scene(folder: Path, s: dict[str, Any]) -> Path:
    """The scene as a file (JSON is YAML) named after it."""
    path = folder / f"{s['name']}.yaml"
    path.write_text(json.dumps(s))
    return path


#: a run that goes on until it is stopped: 1e9 steps (minutes at ~5e6 steps/s), a frame and a
#: sample every 1e6 steps, a checkpoint every 5e6
FOREVER = {
    "simulation": {"steps": 1_000_000_000},
    "output": {"frames": 1000, "timeseries_samples": 1000, "checkpoint_every": 5_000_000},
}


def forever(name: str = "tiny", **sections: Any) -> dict[str, Any]:
    s = tiny(name=name)
    for k, v in FOREVER.items():
        s[k].update(v)
    for k, v in sections.items():
        s[k].update(v)
    return s


def env() -> dict[str, str]:
    """The environment of a subprocess run: this tree's package first."""
    e = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    e["PYTHONPATH"] = root + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def start(args: list[str], cwd: Path | None = None, **kw: Any) -> subprocess.Popen:
    """python -m taichi_dem ARGS in a subprocess (stdout and stderr captured as text)."""
    return subprocess.Popen(
        [sys.executable, "-m", "taichi_dem", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        env=env(),
        **kw,
    )


def run(args: list[str], cwd: Path | None = None, timeout: float = 300, **kw: Any):
    """python -m taichi_dem ARGS to its end: the CompletedProcess."""
    return subprocess.run(
        [sys.executable, "-m", "taichi_dem", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env(),
        timeout=timeout,
        **kw,
    )


def wait_for(cond: Any, proc: subprocess.Popen, timeout: float = 120, what: str = "") -> None:
    """Wait until cond() holds while proc runs."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return
        if proc.poll() is not None:
            raise AssertionError(f"the run ended ({proc.returncode}) {what}: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def frames(out: Path) -> list[Path]:
    return sorted((out / "frames").glob("frame_*.png"))


def stepping(out: Path, proc: subprocess.Popen, n: int = 3) -> None:
    """Wait until the run in out has written n frames and a checkpoint (it is stepping)."""
    wait_for(
        lambda: len(frames(out)) >= n and any((out / "checkpoints").glob("checkpoint_*.npz")),
        proc,
        what="frames and a checkpoint",
    )


def video_frames(path: Path) -> int:
    """Frames of an MP4 counted by decoding it (ffmpeg through imageio): fails on a file that
    cannot be played."""
    import imageio.v2 as iio2

    reader = iio2.get_reader(path)
    try:
        return int(reader.count_frames())
    finally:
        reader.close()


def snapshot(out: Path) -> dict[str, int]:
    """Every file under out with its size, but the checkpoints (a run keeps its two newest)."""
    return {
        str(p.relative_to(out)): p.stat().st_size
        for p in sorted(out.rglob("*"))
        if p.is_file() and not p.name.startswith(".") and p.parent.name != "checkpoints"
    }


def kept(before: dict[str, int], out: Path) -> list[str]:
    """The files of a snapshot that are gone or shrank (a running run only adds and grows)."""
    now = snapshot(out)
    return [k for k, size in before.items() if now.get(k, -1) < size]


class SmallDisk:
    """A folder on a file system of `size` bytes that fills up: a tmpfs mounted there where
    the machine allows it (root), else a file-size limit for the run (RLIMIT_FSIZE: a write
    beyond `size` in one file fails with EFBIG), also a real OS write failure. Use as a
    context manager; preexec is the subprocess hook that sets the limit (None with tmpfs)."""

    def __init__(self, folder: Path, size: int) -> None:
        self.folder, self.size = folder, size
        self.mounted = False
        self.preexec: Any = None

    def __enter__(self) -> SmallDisk:
        self.folder.mkdir(parents=True)
        r = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={self.size}", "tmpfs", str(self.folder)],
            capture_output=True,
        )
        self.mounted = r.returncode == 0
        if not self.mounted:
            size = self.size

            def limit() -> None:
                import resource
                import signal

                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

            self.preexec = limit
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.mounted:
            subprocess.run(["umount", "-l", str(self.folder)], capture_output=True)


def our_lines_only(stderr: str, name: str = "tiny") -> list[str]:
    """The lines of a run's stderr that are not ours (error:/warning:/interrupted/progress,
    the line of scene `name`): what a subprocess such as ffmpeg printed."""
    ours = ("error:", "warning:", "interrupted", "scene error:", "[", "--resume:", f"{name}: ")
    return [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith(ours)]
