"""A sweep's folder has one owner and its table is merged from the runs on disk (issue 25):
a second sweep into a busy folder is refused; a deleted, damaged or over-optimistic sweep.csv
is rebuilt from the runs' folders; a run folder held by another process is not touched.
Sweeps of the tiny two-bead scene on a module-scoped local cluster (--scheduler)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import faultkit as fk
import pytest
from conftest import skip_unless_required

from taichi_dem.sweep import load_sweep
from taichi_dem.sweep.cli import main

pytestmark = pytest.mark.slow  # a local cluster: seconds to start

try:
    import distributed
except ImportError:  # the sweep extra is not installed
    distributed = None


@pytest.fixture(scope="module")
def address():
    if distributed is None:
        skip_unless_required("sweep", 'dask.distributed missing: pip install -e ".[sweep]"')
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as c:
        yield c.scheduler_address


def _sweep(tmp_path, name, out, steps=400, gravity=(-9.81, -5.0)):
    """A sweep file over gravity of the tiny scene (no frames), results in out."""
    base = fk.write_scene(tmp_path, fk.tiny(steps=steps))
    body = {
        "base": str(base),
        "set": ["output.png=false", "output.video=false", "output.fps=null"],
        "grid": {"forces.gravity": [[0.0, g] for g in gravity]},
        "outputs": ["steps"],
        "plot": False,
        "out": str(out),
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(json.dumps(body))
    return path


def _rows(out):
    with (out / "sweep.csv").open(newline="") as f:
        return {r["run_id"]: r for r in csv.DictReader(f)}


def test_a_second_sweep_into_a_busy_folder_is_refused(tmp_path, address, capsys):
    """Sweep A (a real subprocess, two runs of 5e6 steps) holds its folder; sweep B (another
    sweep file, same out) started meanwhile is refused with exit 2 and one line naming A's
    pid, before it runs anything; A then completes with both its rows in sweep.csv."""
    out = tmp_path / "shared"
    a = _sweep(tmp_path, "a", out, steps=5_000_000)
    b = _sweep(tmp_path, "b", out, gravity=(-1.0,))
    proc = subprocess.Popen(
        [sys.executable, "-m", "taichi_dem.sweep", str(a), "--scheduler", address, "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=fk.env(),
    )  # fmt: skip
    try:
        fk.wait_for(lambda: (out / ".lock").exists() and (out / ".lock").read_text(), proc,
                    what="sweep A's lock")  # fmt: skip
        capsys.readouterr()
        assert main([str(b), "--scheduler", address, "--quiet"]) == 2
        err = capsys.readouterr().err.strip()
        assert f"is in use by another sweep (pid {proc.pid})" in err and len(err.splitlines()) == 1
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    ids = [r.run_id for r in load_sweep(a).runs]
    assert list(_rows(out)) == ids and {r["status"] for r in _rows(out).values()} == {"completed"}
    assert not any((out / "runs" / r.run_id).exists() for r in load_sweep(b).runs)


@pytest.mark.slow
def test_the_table_is_rebuilt_from_the_runs_on_disk(tmp_path, address, capsys):
    """After a sweep of two runs: sweep.csv deleted, or replaced by garbage, is rebuilt from
    the runs' folders (run.json, summary.json) without running them again (a damaged table
    is set aside and named in one line); a run whose summary.json is gone is no longer
    listed as completed but run again.

    Reference: the first invocation's sweep.csv (same rows, same figures)."""
    out = tmp_path / "s"
    path = _sweep(tmp_path, "s", out)
    ids = [r.run_id for r in load_sweep(path).runs]
    assert main([str(path), "--scheduler", address, "--quiet"]) == 0
    first = _rows(out)
    assert list(first) == ids and [first[i]["steps"] for i in ids] == ["400", "400"]

    (out / "sweep.csv").unlink()
    capsys.readouterr()
    assert main([str(path), "--scheduler", address]) == 0
    assert "2 runs, 0 to run, skipping 2 completed before" in capsys.readouterr().err
    assert _rows(out) == first

    (out / "sweep.csv").write_bytes(b"\x00\xff garbage \x00\n\x01")
    assert main([str(path), "--scheduler", address]) == 0
    err = capsys.readouterr().err
    notes = [ln for ln in err.splitlines() if "could not be read" in ln]
    assert len(notes) == 1 and "sweep.csv.damaged" in notes[0]
    assert "0 to run, skipping 2 completed before" in err
    assert _rows(out) == first

    (out / "runs" / ids[0] / "summary.json").unlink()
    assert main([str(path), "--scheduler", address]) == 0
    err = capsys.readouterr().err
    assert f"run {ids[0]} was listed as completed but" in err
    assert "1 to run, skipping 1 completed before" in err
    assert json.loads((out / "runs" / ids[0] / "summary.json").read_text())["steps"] == 400


def test_a_run_folder_held_by_another_process_is_not_touched(tmp_path, address):
    """A run's folder locked by another process (here this test, holding its lock) with a
    summary.json of its own: that run fails with 'in use by another run' and the folder's
    files are unchanged (before, the sweep's overwrite removed them first); the other run
    completes."""
    from taichi_dem.output_folder import FolderLock

    out = tmp_path / "h"
    path = _sweep(tmp_path, "h", out)
    ids = [r.run_id for r in load_sweep(path).runs]
    held = out / "runs" / ids[1]
    held.mkdir(parents=True)
    (held / "summary.json").write_text('{"status": "mine"}')
    with FolderLock(held):
        assert main([str(path), "--scheduler", address, "--quiet"]) == 1
    rows = _rows(out)
    assert rows[ids[0]]["status"] == "completed"
    assert rows[ids[1]]["status"] == "failed" and "in use by another run" in rows[ids[1]]["error"]
    assert (held / "summary.json").read_text() == '{"status": "mine"}'
