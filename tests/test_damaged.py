"""Damaged inputs (issue 25): checkpoints that cannot be read are named with what is wrong and
--resume falls back to the newest intact one; never an unsafe load. Each damage is made to a
real checkpoint file of a run."""

from __future__ import annotations

import json
import os

import faultkit as fk
import numpy as np
import pytest

from taichi_dem import Simulation, checkpoint, load_scene
from taichi_dem.cli import main


def _run_with_checkpoints(tmp_path, steps=(100, 200)):
    """A tiny scene of 400 steps and its folder holding checkpoints at the given steps (as a
    run killed after them leaves it)."""
    path = fk.write_scene(tmp_path, fk.tiny(output={"png": False, "video": False, "fps": None}))
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    sim = Simulation(load_scene(path))
    for s in steps:
        sim.advance(s - sim.step_count)
        checkpoint.save(sim, out / "checkpoints" / f"checkpoint_{s:012d}.npz")
    return path, out


def _straight(path):
    sim = Simulation(load_scene(path))
    sim.advance(400)
    return sim.kinematics()


def _truncate(p):
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def _empty(p):
    p.write_bytes(b"")


def _flip(p):
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0xFF
    p.write_bytes(bytes(data))


def _random(p):
    p.write_bytes(np.random.default_rng(1).bytes(5000))


def _pickled(p):
    """A valid npz whose arrays hold pickled objects (np.savez with allow_pickle)."""
    with p.open("wb") as fh:
        np.savez(fh, meta=np.array([{"format": 7}], dtype=object))


DAMAGES = {
    "truncated": (_truncate, "truncated or not a checkpoint"),
    "empty": (_empty, "the file is empty (0 bytes)"),
    "bit-flipped": (_flip, "damaged on disk (CRC-32 mismatch"),
    "random-bytes": (_random, "not a checkpoint: neither a zip archive nor an .npy array"),
    "pickled-npz": (_pickled, "holds pickled Python objects, which a checkpoint never does"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_resume_falls_back_past_a_damaged_newest_checkpoint(tmp_path, capsys, damage):
    """The newest of two checkpoints (step 200) truncated, emptied, with one byte flipped,
    replaced by random bytes or by an npz of pickled objects: --resume says in one line that
    it cannot be read and why, never suggesting allow_pickle, resumes from the intact one at
    step 100 (setting the damaged file aside as *.damaged) and ends, exit 0, in the same
    state as a run never stopped.

    Reference: the uninterrupted 400-step run (resume is bit-identical)."""
    path, out = _run_with_checkpoints(tmp_path)
    spoil, why = DAMAGES[damage]
    newest = out / "checkpoints" / "checkpoint_000000000200.npz"
    spoil(newest)
    capsys.readouterr()
    assert main([str(path), "--quiet", "--resume", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("--resume:")]
    assert len(lines) == 1, err
    assert "checkpoint_000000000200.npz cannot be read" in lines[0] and why in lines[0]
    assert "resuming from checkpoint_000000000100.npz" in lines[0]
    assert "allow_pickle" not in err and "Traceback" not in err
    assert (out / "checkpoints" / "checkpoint_000000000200.npz.damaged").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed_from_step"] == 100 and summary["status"] == "completed"
    final = np.load(out / "state_final.npz")
    k = _straight(path)
    assert np.array_equal(final["x"], k[:, 0]) and np.array_equal(final["vy"], k[:, 3])


def test_no_intact_checkpoint_is_one_line_naming_each(tmp_path, capsys):
    """Both checkpoints damaged (one truncated, one of random bytes): exit 2 and one line
    naming each file and what is wrong with it; nothing in the folder is changed."""
    path, out = _run_with_checkpoints(tmp_path)
    ck = sorted((out / "checkpoints").glob("*.npz"))
    _truncate(ck[1])
    _random(ck[0])
    before = {p.name: p.read_bytes() for p in ck}
    capsys.readouterr()
    assert main([str(path), "--quiet", "--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "none of its 2 checkpoints can be read" in err
    assert "checkpoint_000000000200.npz: truncated" in err
    assert "checkpoint_000000000100.npz: not a checkpoint: neither a zip archive" in err
    assert "allow_pickle" not in err
    assert {p.name: p.read_bytes() for p in ck} == before
    assert sorted(os.listdir(out)) == ["checkpoints"]


def test_api_read_of_a_damaged_checkpoint_names_the_file(tmp_path):
    """checkpoint.restore of a file that is not a checkpoint raises a SceneError naming the
    path and what is wrong (Python API), without the advice to load it unsafely."""
    p = tmp_path / "x.npz"
    _random(p)
    with pytest.raises(ValueError, match="x.npz' is not a readable checkpoint") as info:
        checkpoint.restore(p)
    assert "allow_pickle" not in str(info.value)


def _killed_after(tmp_path, step):
    """A completed 400-step run cut back as a run killed after its checkpoint at `step`
    leaves it: later checkpoints, the summary and the final state removed."""
    path = fk.write_scene(
        tmp_path,
        fk.tiny(output={"png": False, "video": False, "fps": None, "checkpoint_every": 100}),
    )
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main([str(path), "--quiet", "--out", str(whole)]) == 0
    assert main([str(path), "--quiet", "--out", str(cut)]) == 0
    for f in ("state_final.npz", "summary.json"):
        (cut / f).unlink()
    for ck in (cut / "checkpoints").glob("*.npz"):
        if int(ck.stem.split("_")[1]) > step:
            ck.unlink()
    return path, whole, cut


def test_a_partial_last_row_of_a_killed_run_is_dropped_and_written_again(tmp_path, capsys):
    """A run killed while writing a row of timeseries.csv (the last row cut in its first
    cell) and resumed from its checkpoint at step 300: the partial row is dropped with a
    warning naming its line, the resumed file equals that of the run never killed.

    Reference: the uninterrupted run's timeseries.csv."""
    path, whole, cut = _killed_after(tmp_path, 300)
    ts = cut / "timeseries.csv"
    text = ts.read_text()
    ts.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 4])  # '0.0' of the last row
    capsys.readouterr()
    assert main([str(path), "--quiet", "--resume", str(cut)]) == 0
    err = " ".join(json.loads((cut / "summary.json").read_text())["warnings"])
    assert "timeseries.csv: 1 damaged row(s) dropped (line 22: '0.0')" in err, err
    assert ts.read_text() == (whole / "timeseries.csv").read_text()


def test_a_garbage_row_before_the_checkpoint_is_named_and_its_sample_missing(tmp_path, capsys):
    """A row before the checkpoint's step replaced by garbage: the resumed run drops it,
    warns that it was damaged and that the file lacks that sample (it cannot be written
    again), and keeps every other row.

    Reference: the uninterrupted run's rows less the damaged one."""
    path, whole, cut = _killed_after(tmp_path, 300)
    ts = cut / "timeseries.csv"
    lines = ts.read_text().splitlines(keepends=True)
    assert lines[5].split(",")[1] == "80"
    lines[5] = "\x00garbage\n"
    ts.write_text("".join(lines))
    capsys.readouterr()
    assert main([str(path), "--quiet", "--resume", str(cut)]) == 0
    err = " ".join(json.loads((cut / "summary.json").read_text())["warnings"])
    assert "1 damaged row(s) dropped (line 6:" in err
    assert (
        "lacks 1 of the 15 samples before step 300 (every 20 steps; first missing: step 80)" in err
    )
    want = (whole / "timeseries.csv").read_text().splitlines(keepends=True)
    assert ts.read_text() == "".join(want[:5] + want[6:])


@pytest.mark.parametrize(
    "content,message",
    [
        ("x,y,radius\n0.0,0.0011,0.001\n0.0025,0.00", "line 3: has 2 cells, the header has 3"),
        ("x,y,radius\n0.0,0.0011,0.001\n\x00\x00\x01", "line 3: has 1 cells, the header has 3"),
        ("", "has no rows"),
        ("x,y,radius\n0.0,abc,0.001\n", "line 2.y: got 'abc'; expected a number"),
    ],
    ids=["truncated-row", "nul-bytes", "empty", "garbled-cell"],
)
def test_a_damaged_particle_csv_is_one_line_naming_file_and_line(
    tmp_path, capsys, content, message
):
    """A scene's CSV particle file cut mid-row, with NUL bytes, empty, or with a garbled
    cell: exit 2 and one line naming the key, the file and the line."""
    s = fk.tiny(output={"png": False, "video": False, "fps": None})
    (tmp_path / "p.csv").write_text(content)
    s["particles"] = [{"kind": "csv", "file": "p.csv", "material": "glass"}]
    path = fk.write_scene(tmp_path, s)
    assert main([str(path), "--check"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "particles.0.file" in err and message in err, err
