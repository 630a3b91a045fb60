"""One owner per output folder (issue 25) and the default folder that forgives a rerun (issue
26): every command that cleans or writes a folder takes its lock first, so a second command
is refused with nothing of the first changed. Concurrency with a real run in a subprocess."""

from __future__ import annotations

import json
import signal

import faultkit as fk
import pytest

from taichi_dem.cli import main


@pytest.mark.slow
def test_a_running_run_keeps_its_folder_against_overwrite_resume_and_rerun(
    tmp_path, monkeypatch, capsys
):
    """A run stepping in its default folder (renders/tiny, a real subprocess); while it runs,
    --overwrite, --resume and a plain rerun into that folder are each refused with exit 2
    and one line saying it is in use by the run's pid, and every file the run had written
    is still there, none shorter. The run then stops on SIGTERM with exit 143 (not 5: its
    outputs were not pulled away) and a playable video of every frame.

    Reference: the folder's contents before the second commands (sizes only grow)."""
    path = fk.write_scene(tmp_path, fk.forever())
    out = tmp_path / "renders" / "tiny"
    proc = fk.start([str(path), "--quiet"], cwd=tmp_path)
    try:
        fk.stepping(out, proc)
        before = fk.snapshot(out)
        assert "tiny.mp4" in before and "timeseries.csv" in before
        monkeypatch.chdir(tmp_path)
        capsys.readouterr()
        for extra in (["--overwrite"], ["--resume", "renders/tiny"], []):
            assert main([str(path), "--quiet", *extra]) == 2, extra
            err = capsys.readouterr().err.strip()
            assert f"is in use by another run (pid {proc.pid})" in err, (extra, err)
            assert len(err.splitlines()) == 1
            assert fk.kept(before, out) == [], extra
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted: SIGTERM"
    assert fk.video_frames(out / "tiny.mp4") == len(fk.frames(out)) == summary["frames"]


def _completed(tmp_path, monkeypatch, **sections):
    """A completed run of the tiny scene in its default folder renders/tiny (cwd tmp_path)."""
    monkeypatch.chdir(tmp_path)
    path = fk.write_scene(tmp_path, fk.tiny(**sections))
    assert main([str(path), "--quiet"]) == 0
    return path, tmp_path / "renders" / "tiny"


@pytest.mark.slow
def test_rerun_into_the_default_folder_replaces_the_previous_run(tmp_path, monkeypatch, capsys):
    """Issue 26, defaults that forgive: a scene rerun into its default folder (no --out) with
    fewer frames replaces the previous run's outputs and says so in one line; the folder then
    holds exactly the frames the new summary counts.

    Reference: the new run's summary.json (frames, steps)."""
    path, out = _completed(tmp_path, monkeypatch, output={"frames": 6})
    assert len(fk.frames(out)) == 7
    capsys.readouterr()
    assert main([str(path), "--quiet", "--set", "output.frames=2"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    notes = [ln for ln in err if "replacing the outputs of the previous run of tiny" in ln]
    assert len(notes) == 1 and "renders/tiny" in notes[0], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == len(fk.frames(out)) == 3


@pytest.mark.parametrize(
    "spoil,message",
    [
        (lambda out: (out / "notes.txt").write_text("mine"), "holds files a run does not write"),
        (
            lambda out: _edit_summary(out, status="interrupted: SIGTERM"),
            "holds an unfinished run (its status is 'interrupted: SIGTERM'); --resume",
        ),
        (lambda out: _edit_summary(out, scene="other"), "holds the outputs of scene 'other'"),
    ],
    ids=["unknown-file", "interrupted-run", "other-scene"],
)
@pytest.mark.slow
def test_default_folder_refuses_what_a_rerun_must_not_replace(
    tmp_path, monkeypatch, capsys, spoil, message
):
    """The default folder is not replaced when it holds a file a run does not write (the
    user's notes), an interrupted run (its checkpoints are a restart point) or another
    scene's outputs: exit 2, one line naming what is there and what to do, nothing
    removed."""
    path, out = _completed(tmp_path, monkeypatch)
    spoil(out)
    before = fk.snapshot(out)
    capsys.readouterr()
    assert main([str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert fk.snapshot(out) == before


def _edit_summary(out, **changes):
    p = out / "summary.json"
    p.write_text(json.dumps({**json.loads(p.read_text()), **changes}))


@pytest.mark.slow
def test_explicit_out_with_a_previous_run_is_still_refused(tmp_path, capsys):
    """An explicit --out holding a completed run of the same scene is refused as before
    (exit 2 naming --overwrite and --resume): only the default folder forgives."""
    path = fk.write_scene(tmp_path, fk.tiny())
    out = tmp_path / "o"
    assert main([str(path), "--quiet", "--out", str(out)]) == 0
    before = fk.snapshot(out)
    capsys.readouterr()
    assert main([str(path), "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "is not empty" in err and "--overwrite" in err and "--resume" in err
    assert fk.snapshot(out) == before


@pytest.mark.slow
def test_a_stale_lock_of_a_killed_run_does_not_block(tmp_path, capsys):
    """A run killed by SIGKILL leaves its .lock file (with its pid), but the flock died with
    it: the next run into that folder (--overwrite) runs and completes (exit 0). Its render
    process finishes the video on its own: it plays, with every PNG frame.

    Reference: flock(2) locks are released when the holder's file descriptors close."""
    path = fk.write_scene(tmp_path, fk.forever())
    out = tmp_path / "k"
    proc = fk.start([str(path), "--quiet", "--out", str(out)])
    try:
        fk.stepping(out, proc)
    finally:
        proc.kill()
        proc.communicate(timeout=60)
    assert (out / ".lock").read_text() == str(proc.pid)
    # the render process notices its parent is gone and finishes the video
    from taichi_dem.video import is_complete

    fk.wait_for(lambda: is_complete(out / "tiny.mp4"), _Alive(), timeout=30, what="the video")
    assert fk.video_frames(out / "tiny.mp4") == len(fk.frames(out))
    (tmp_path / "short").mkdir()
    short = fk.write_scene(tmp_path / "short", fk.tiny())
    assert main([str(short), "--quiet", "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


@pytest.mark.slow
def test_a_rerun_refused_for_its_scene_leaves_the_default_folder_alone(tmp_path, monkeypatch):
    """A rerun into the default folder whose scene is refused when the simulation is built
    (dt beyond the stability limit) exits 2 before the folder is touched: the previous run's
    outputs are all still there, unchanged."""
    path, out = _completed(tmp_path, monkeypatch)
    before = fk.snapshot(out)
    assert main([str(path), "--quiet", "--set", "simulation.dt=1e-4"]) == 2
    assert fk.snapshot(out) == before


class _Alive:
    """A stand-in process for fk.wait_for that never ends."""

    returncode = None

    def poll(self):
        return None
