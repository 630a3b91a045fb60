"""--resume continues every output kind, in every combination a scene can switch on or off
(issue 25), and may change the run length and the outputs (issue 26): a run to T resumed to
2 T equals a run straight to 2 T, bit for bit."""

from __future__ import annotations

import itertools
import json
import re
import signal

import faultkit as fk
import numpy as np
import pytest

from taichi_dem.cli import main

T = 1e-3  # s: 1000 steps of dt = 1e-6 s


def _scene(tmp_path, png=True, video=True, vtk=True):
    out = {"png": png, "video": video, "vtk": vtk, "fps": 10 if video else None}
    s = fk.tiny(output=out)
    s["simulation"].pop("steps")
    s["simulation"]["end_time"] = T
    return fk.write_scene(tmp_path, s)


def _same_outputs(a, b, png, video, vtk):
    """Folder b holds what folder a holds: state_final.npz and timeseries.csv to the bit,
    the same PNG frames byte for byte, a video of as many frames, the same VTK files and
    .pvd indices."""
    sa, sb = np.load(a / "state_final.npz"), np.load(b / "state_final.npz")
    assert sorted(sa.files) == sorted(sb.files)
    for k in sa.files:
        assert np.array_equal(sa[k], sb[k]), k
    assert (a / "timeseries.csv").read_text() == (b / "timeseries.csv").read_text()
    fa, fb = fk.frames(a), fk.frames(b)
    assert [p.name for p in fa] == [p.name for p in fb]
    assert len(fa) == (5 if png else 0)
    for p, q in zip(fa, fb):
        assert p.read_bytes() == q.read_bytes(), p.name
    if video:
        assert fk.video_frames(a / "tiny.mp4") == fk.video_frames(b / "tiny.mp4") == 5
    else:
        assert not (b / "tiny.mp4").exists()
    if vtk:
        for kind in ("particles", "contacts"):
            assert (a / f"{kind}.pvd").read_text() == (b / f"{kind}.pvd").read_text()
        va = sorted(p.name for p in (a / "vtk").iterdir())
        assert va == sorted(p.name for p in (b / "vtk").iterdir()) and len(va) == 10
        for name in va:
            assert (a / "vtk" / name).read_bytes() == (b / "vtk" / name).read_bytes(), name


COMBOS = list(itertools.product([True, False], repeat=3))


@pytest.mark.parametrize(
    "png,video,vtk", COMBOS, ids=[f"png{p:d}-video{v:d}-vtk{k:d}" for p, v, k in COMBOS]
)
def test_run_to_t_resumed_to_2t_equals_a_run_straight_to_2t(tmp_path, capsys, png, video, vtk):
    """Issue 26 (b): a run to T = 1 ms (1000 steps, ends with a checkpoint), resumed with
    --set simulation.end_time=2T, writes the same state_final.npz and timeseries.csv to the
    bit as a run straight to 2 T, and (issue 25) the same frames, video length and VTK files,
    for every combination of PNG frames, video and VTK on or off; nothing is warned. The
    sample and frame periods double (50 -> 100, 250 -> 500 steps): the resumed run keeps the
    earlier samples and frames at the new period and renumbers them.

    Reference: the straight 2 T run (the engine is deterministic; resume is bit-identical)."""
    path = _scene(tmp_path, png, video, vtk)
    twice = ["--set", f"simulation.end_time={2 * T}"]
    a, b = tmp_path / "straight", tmp_path / "resumed"
    assert main([str(path), "--quiet", "--out", str(a), *twice]) == 0
    assert main([str(path), "--quiet", "--out", str(b)]) == 0
    capsys.readouterr()
    assert main([str(path), "--quiet", "--resume", str(b), *twice]) == 0
    err = capsys.readouterr().err
    assert "warning" not in err, err
    summary = json.loads((b / "summary.json").read_text())
    assert summary["resumed_from_step"] == 1000 and summary["steps"] == 2000
    assert "warnings" not in summary
    _same_outputs(a, b, png, video, vtk)


def test_resume_refuses_a_physics_key_and_a_run_ending_before_the_checkpoint(tmp_path, capsys):
    """Only the run length and output.* may change on --resume: a changed friction
    coefficient is refused naming the key, and so is an end before the checkpoint's step
    (naming simulation.end_time and the step); exit 2, nothing changed."""
    path = _scene(tmp_path, png=False, video=False, vtk=False)
    out = tmp_path / "o"
    assert main([str(path), "--quiet", "--out", str(out)]) == 0
    before = fk.snapshot(out)
    capsys.readouterr()
    bad = ["--set", "friction.glass/wall=0.3"]
    assert main([str(path), "--quiet", "--resume", str(out), *bad]) == 2
    err = capsys.readouterr().err
    assert "at friction.glass/wall;" in err and len(err.strip().splitlines()) == 1
    short = ["--set", f"simulation.end_time={T / 2}"]
    assert main([str(path), "--quiet", "--resume", str(out), *short]) == 2
    err = capsys.readouterr().err
    assert "simulation.end_time: the run ends at step 500" in err and "step 1000" in err
    assert fk.snapshot(out) == before


@pytest.mark.slow
def test_sigterm_then_resume_continues_video_and_vtk_without_png(tmp_path):
    """A run of 2e7 steps writing a video and VTK frames (every 1e6 steps) but no PNGs,
    stopped by SIGTERM (real subprocess) and resumed with the same scene: the video holds
    every frame of the run (the earlier part copied from the earlier video) and
    particles.pvd lists every VTK frame once, in order, at the times of its steps.

    Reference: the frame period (total / output.frames steps) and dt."""
    s = fk.forever(output={"png": False, "vtk": True, "frames": 20})
    s["simulation"]["steps"] = 20_000_000  # about 4 s at 5e6 steps/s
    path = fk.write_scene(tmp_path, s)
    out = tmp_path / "v"
    proc = fk.start([str(path), "--quiet", "--out", str(out)])
    try:
        fk.wait_for(
            lambda: len(list((out / "vtk").glob("particles_*.vtu"))) >= 3, proc, what="vtk frames"
        )
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    stopped = json.loads((out / "summary.json").read_text())["steps"]
    assert 0 < stopped < 20_000_000
    r = fk.run([str(path), "--quiet", "--resume", str(out)])
    assert r.returncode == 0, r.stderr
    assert fk.video_frames(out / "tiny.mp4") == 21, (stopped, r.stderr)
    pvd = (out / "particles.pvd").read_text()
    times = [float(t) for t in re.findall(r'timestep="([^"]+)"', pvd)]
    assert times == [k * 1_000_000 * 1e-6 for k in range(21)]
