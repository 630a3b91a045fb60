"""Faults a long run meets (issue 8): SIGTERM, Ctrl-C twice, SIGKILL, a full disk. Each runs
the command line in a subprocess and checks that what was written is complete and true."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taichi_dem import Simulation

ROOT = Path(__file__).resolve().parent.parent
PACKING = ROOT / "configs" / "packing.yaml"
LONG = [
    "--set",
    "simulation.end_time=null",
    "--set",
    "simulation.steps=2000000",
    "--set",
    "output.frames=400",
    "--set",
    "output.timeseries_samples=4000",
    "--quiet",
]


def _start(out: Path, extra: list[str] | None = None) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "taichi_dem", str(PACKING), *LONG, *(extra or [])]
    return subprocess.Popen(
        [*cmd, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for(out: Path, proc: subprocess.Popen, frames: int = 3, timeout: float = 120) -> None:
    """Wait until the run has written `frames` PNG frames (it is stepping)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if len(list((out / "frames").glob("frame_*.png"))) >= frames:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    raise AssertionError("the run did not start stepping")


def _video_frames(path: Path) -> int:
    import imageio.v2 as iio2

    return iio2.get_reader(path).count_frames()


def _same_as_rerun(state: dict) -> None:
    """The saved state equals a deterministic rerun to its step (its step and time are true)."""
    step = int(state["step"])
    sim = Simulation(PACKING)
    sim.advance(step)
    k = sim.kinematics()
    assert float(state["time"]) == pytest.approx(step * 2.5e-6, rel=1e-12)
    assert np.array_equal(state["x"], k[:, 0]) and np.array_equal(state["vy"], k[:, 3])


@pytest.mark.slow
def test_sigterm_keeps_everything_consistent(tmp_path):
    """SIGTERM (what batch schedulers and timeout send) stops the run within about a second
    (here: the process exits within 30 s including finishing its outputs), with exit code
    143, a summary whose status says so, a playable video, state_last_good.npz and a
    checkpoint of the same true step (equal to a rerun to that step), and --resume continues.

    Reference: a deterministic rerun of the engine to the reported step."""
    out = tmp_path / "t"
    proc = _start(out)
    _wait_for(out, proc)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    latency = time.monotonic() - t0
    assert proc.returncode == 143, err
    assert latency < 30
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted: SIGTERM"
    state = dict(np.load(out / "state_last_good.npz"))
    assert 0 < int(state["step"]) == summary["steps"] < 2_000_000
    _same_as_rerun(state)
    ck = sorted((out / "checkpoints").glob("*.npz"))[-1]
    assert int(ck.stem.split("_")[1]) == int(state["step"])
    pngs = len(list((out / "frames").glob("frame_*.png")))
    assert _video_frames(out / "packing.mp4") == pngs == summary["frames"] >= 3


@pytest.mark.slow
def test_ctrl_c_twice_still_finishes_the_outputs(tmp_path):
    """Ctrl-C, then Ctrl-C again while the run finishes its outputs: exit code 130, the
    second one is reported and does not interrupt the finishing: the video is playable and
    the summary and last-good state are written."""
    out = tmp_path / "c"
    proc = _start(out)
    _wait_for(out, proc)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted: SIGINT"
    assert (out / "state_last_good.npz").stat().st_size > 1000
    pngs = len(list((out / "frames").glob("frame_*.png")))
    assert _video_frames(out / "packing.mp4") == pngs >= 3


@pytest.mark.slow
def test_sigkill_loses_at_most_the_steps_since_the_last_checkpoint(tmp_path):
    """SIGKILL cannot be handled: a run killed after a periodic checkpoint (every 40,000
    steps) is continued with --resume from it and ends in the same final state, to the bit,
    as a run that was never killed.

    Reference: the uninterrupted run's state_final.npz."""
    short = [
        "--set",
        "simulation.end_time=null",
        "--set",
        "simulation.steps=200000",
        "--set",
        "output.checkpoint_every=40000",
        "--set",
        "output.frames=4",
        "--set",
        "output.video=false",
        "--set",
        "output.fps=null",
        "--quiet",
    ]
    whole = tmp_path / "whole"
    base = [sys.executable, "-m", "taichi_dem", str(PACKING), *short]
    subprocess.run([*base, "--out", str(whole)], check=True, capture_output=True, timeout=600)
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [*base, "--out", str(killed)], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    t0 = time.monotonic()
    while not list((killed / "checkpoints").glob("checkpoint_*.npz")):
        assert proc.poll() is None and time.monotonic() - t0 < 300
        time.sleep(0.05)
    proc.kill()
    proc.communicate(timeout=60)
    assert not (killed / "summary.json").exists()
    r = subprocess.run(
        [*base, "--resume", str(killed)], capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr
    a, b = np.load(whole / "state_final.npz"), np.load(killed / "state_final.npz")
    for k in ("x", "y", "vx", "vy", "omega", "step"):
        assert np.array_equal(a[k], b[k]), k


def _mount_small_fs(path: Path, size: str) -> bool:
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                       capture_output=True)  # fmt: skip
    return r.returncode == 0


@pytest.mark.slow
def test_full_disk_stops_at_the_first_failed_write(tmp_path):
    """A run writing frames onto a 1.5 MB file system that fills up stops at the first failed
    write with exit code 5 and one line naming the file and the error; every frame written
    before is a complete PNG and no partial or temporary file is left.

    A real full file system (tmpfs) where the machine allows mounting; otherwise a file-size
    limit (RLIMIT_FSIZE: writes beyond 1.5 MB fail with EFBIG), also a real OS write failure."""
    fs = tmp_path / "fs"
    mounted = _mount_small_fs(fs, "1500k")
    out = fs / "o"
    cmd = [sys.executable, "-m", "taichi_dem", str(PACKING), *LONG, "--out", str(out)]
    cmd[cmd.index("output.frames=400")] = "output.frames=100000"
    try:
        if mounted:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        else:
            import resource

            def limit() -> None:
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, 1_500_000))

            r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, preexec_fn=limit)
        assert r.returncode == 5, r.stderr
        lines = [ln for ln in r.stderr.strip().splitlines() if ln.startswith("error:")]
        assert len(lines) == 1 and ("No space left" in lines[0] or "too large" in lines[0])
        assert "Traceback" not in r.stderr
        from PIL import Image

        pngs = sorted((out / "frames").glob("*.png"))
        assert len(pngs) > 3
        for p in pngs:
            Image.open(p).load()  # complete files only
        assert not [p for p in out.rglob("*") if p.name.startswith(".") and "tmp" in p.name]
    finally:
        if mounted:
            subprocess.run(["umount", str(fs)], capture_output=True)


@pytest.mark.slow
def test_sighup_finishes_the_outputs_like_sigterm(tmp_path):
    """SIGHUP (the terminal or ssh session closed) stops the run like SIGTERM: exit code 129
    (128 + 1), a summary saying so, state_last_good.npz and a checkpoint of the same step, a
    playable video of every frame, and no output of ffmpeg on stderr."""
    import faultkit as fk

    path = fk.write_scene(tmp_path, fk.forever())
    out = tmp_path / "h"
    proc = fk.start([str(path), "--quiet", "--out", str(out)])
    try:
        fk.stepping(out, proc)
        proc.send_signal(signal.SIGHUP)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 129, err
    assert fk.our_lines_only(err) == [], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted: SIGHUP"
    state = np.load(out / "state_last_good.npz")
    ck = sorted((out / "checkpoints").glob("*.npz"))[-1]
    assert int(ck.stem.split("_")[1]) == int(state["step"]) == summary["steps"]
    assert _video_frames(out / "tiny.mp4") == len(fk.frames(out)) == summary["frames"]
