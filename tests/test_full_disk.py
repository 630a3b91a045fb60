"""A disk that fills up during a run (issue 25): the run stops at the first failed write with
exit 5 and one line; what it wrote is complete; the video is finalised or removed (never left
unplayable); summary.json and state_last_good.npz are written (the space is reserved); no
output of ffmpeg reaches the terminal. Real subprocess runs on a small file system."""

from __future__ import annotations

import json
import subprocess

import faultkit as fk
import numpy as np
import pytest
from PIL import Image

from taichi_dem import checkpoint


def _check_stopped_cleanly(out, r, what):
    assert r.returncode == 5, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and what in errors[0], r.stderr
    assert ("No space left" in errors[0]) or ("too large" in errors[0]), errors
    assert "Traceback" not in r.stderr
    assert fk.our_lines_only(r.stderr) == [], r.stderr  # nothing of ffmpeg's own
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("failed writing output")
    state = np.load(out / "state_last_good.npz")
    assert int(state["step"]) == summary["steps"] > 0
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no temporary files
    return summary


@pytest.mark.slow
def test_full_disk_during_frames_keeps_summary_state_and_a_playable_or_no_video(tmp_path):
    """Frames (PNG and MP4) of a run filling a 1 MiB file system: exit 5 and one error line
    naming the failed file; every PNG left is complete; the MP4 plays (its frames counted
    by decoding it) or was removed with a warning in summary.json saying so; summary.json and
    state_last_good.npz are there; ffmpeg printed nothing to the terminal."""
    s = fk.forever(output={"frames": 1_000_000, "checkpoint_every": None})
    with fk.SmallDisk(tmp_path / "fs", 1 << 20) as disk:
        path = fk.write_scene(tmp_path, s)
        out = disk.folder / "o"
        r = fk.run([str(path), "--out", str(out)], preexec_fn=disk.preexec, timeout=600)
        summary = _check_stopped_cleanly(out, r, "")
        pngs = fk.frames(out)
        assert len(pngs) > 3
        for p in pngs:
            Image.open(p).load()  # complete files only
        video = out / "tiny.mp4"
        warned = [w for w in summary.get("warnings", []) if "tiny.mp4 removed" in w]
        if video.exists():
            assert fk.video_frames(video) > 0 and not warned
        else:  # the warning carries the OS error, through ffmpeg's last line
            assert len(warned) == 1, summary.get("warnings")
            assert "No space left on device" in warned[0] or "too large" in warned[0]


@pytest.mark.slow
def test_full_disk_during_a_checkpoint_keeps_the_older_ones(tmp_path):
    """A run of 600 particles (checkpoints of about 250 kB every 200 steps, no frames) on a
    1.5 MiB file system: the checkpoint that does not fit stops the run with exit 5 and one
    line naming it; the older checkpoints are intact (they read back in full, CRC checked),
    and summary.json and state_last_good.npz are written."""
    s = fk.tiny(output={"png": False, "video": False, "fps": None, "checkpoint_every": 200})
    s["simulation"]["steps"] = 100_000
    s["particles"] = [
        {"kind": "layer", "count": 600, "radii": [0.001], "material": "glass",
         "surface_y": 0.0, "side": "above", "x_range": [-0.3, 0.3], "gap": 1e-4}
    ]  # fmt: skip
    with fk.SmallDisk(tmp_path / "fs", 3 << 19) as disk:
        if not disk.mounted:  # a file-size limit would refuse the first checkpoint already
            pytest.skip("needs a small tmpfs (mount -t tmpfs, as root)")
        path = fk.write_scene(tmp_path, s)
        out = disk.folder / "o"
        r = fk.run([str(path), "--out", str(out)], preexec_fn=disk.preexec, timeout=600)
        _check_stopped_cleanly(out, r, "checkpoint_")
        kept = sorted((out / "checkpoints").glob("checkpoint_*.npz"))
        assert kept
        for ck in kept:
            checkpoint.read(ck)


@pytest.mark.slow
def test_a_killed_renderer_stops_the_run_cleanly(tmp_path):
    """The frame renderer (the run's render process) killed with SIGKILL mid-run: the run
    stops with exit 5 and one line saying the renderer stopped, writes summary.json and
    state_last_good.npz, and its video plays (the encoder finishes it when its input closes)
    or was removed with a warning; it does not hang."""
    import os
    import signal

    path = fk.write_scene(tmp_path, fk.forever())
    out = tmp_path / "k"
    proc = fk.start([str(path), "--quiet", "--out", str(out)])
    try:
        fk.stepping(out, proc)
        kids = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "spawn_main"],
                              capture_output=True, text=True).stdout.split()  # fmt: skip
        assert len(kids) == 1, kids
        os.kill(int(kids[0]), signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 5, err
    errors = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert errors == ["error: the frame renderer stopped unexpectedly"], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("failed writing output")
    assert int(np.load(out / "state_last_good.npz")["step"]) == summary["steps"]
    video = out / "tiny.mp4"
    if video.exists():
        assert fk.video_frames(video) > 0
    else:
        assert any("tiny.mp4 removed" in w for w in summary["warnings"])


def test_a_run_without_space_for_its_last_files_does_not_start(tmp_path):
    """A file system of 256 KiB cannot hold the 512 KiB the run reserves for its summary and
    last-good state: the run does not start (exit 5, one line naming the folder and the space
    it needs) and leaves no partial files behind."""
    with fk.SmallDisk(tmp_path / "fs", 1 << 18) as disk:
        path = fk.write_scene(tmp_path, fk.tiny())
        out = disk.folder / "o"
        r = fk.run([str(path), "--quiet", "--out", str(out)], preexec_fn=disk.preexec)
        assert r.returncode == 5, r.stderr
        errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1 and "no space for the run's final state and summary" in errors[0]
        assert "524,600 bytes" in errors[0]
        assert not (out / ".reserve").exists() and not (out / "summary.json").exists()
