"""Sweeps (taichi_dem.sweep): sweep files, runs on dask.distributed, sweep.csv and restarts.

The runs are the paper's toner scene (configs/toner.yaml) cut to 2,000 steps; each figure in
sweep.csv is checked against the run's own summary.json (written by the worker) and the step
count against end_time / dt.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import pytest
from conftest import skip_unless_required

from taichi_dem.sweep import check_scenes, load_sweep
from taichi_dem.sweep.cli import main

ROOT = Path(__file__).resolve().parents[1]
TONER = ROOT / "configs" / "toner.yaml"
SHORT = [
    "forces.electrostatic.periods=null",
    "simulation.end_time=2e-5",  # 2,000 steps of dt = 1e-8 s
    "output.timeseries_samples=10",
    "output.frames=2",
]
OUTPUTS = ["steps", "development.image_area.count", "development.on_roll.count"]

try:
    import distributed
except ImportError:  # the sweep extra is not installed
    distributed = None


@pytest.fixture
def dask_available():
    if distributed is None:
        skip_unless_required("sweep", 'dask.distributed missing: pip install -e ".[sweep]"')


needs_dask = pytest.mark.usefixtures("dask_available")


def sweep_file(folder: Path, name: str, **keys: object) -> Path:
    """A sweep file of the short toner scene (JSON is YAML) with the given top-level keys."""
    body = {"base": str(TONER), "set": SHORT, "outputs": OUTPUTS, "out": str(folder / name)}
    body.update(keys)
    path = folder / f"{name}.yaml"
    path.write_text(json.dumps(body, indent=1))
    return path


def rows(path: Path) -> dict[str, dict[str, str]]:
    with path.open(newline="") as f:
        return {r["run_id"]: r for r in csv.DictReader(f)}


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 single-threaded worker processes, reached by its address."""
    if distributed is None:
        skip_unless_required("sweep", 'dask.distributed missing: pip install -e ".[sweep]"')
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as c:
        yield c


@needs_dask
def test_sweep_file_errors_name_the_key(tmp_path, capsys):
    """A bad sweep key, a bad swept value and a swept key also fixed in set each give exit 2
    and one line naming the key and what is valid, before any run starts (no out folder)."""
    cases = [
        (sweep_file(tmp_path, "a", gird={"simulation.seed": [1, 2]}), "gird: is not a sweep key"),
        (
            sweep_file(tmp_path, "b", grid={"forces.electrostatic.v_high": [600, "abc"]}),
            "run 1 (forces.electrostatic.v_high=abc): forces.electrostatic.v_high: got 'abc'",
        ),
        (
            sweep_file(tmp_path, "c", grid={"simulation.end_time": [1e-5]}),
            "simulation.end_time: is swept and also fixed by set",
        ),
        (
            sweep_file(tmp_path, "d", runs=[{"simulation.seed": 1}], plot={"x": "simulation.dt"}),
            "plot.x: got 'simulation.dt'; valid: a swept key (simulation.seed)",
        ),
    ]
    for path, message in cases:
        assert main([str(path), "--quiet"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and message in err, err
        assert not (tmp_path / path.stem).exists()
    assert main([str(cases[0][0]), "--check"]) == 2  # --check: the same checks, no dask
    assert cases[0][1] in capsys.readouterr().err


def test_without_dask_says_how_to_install(monkeypatch, capsys):
    """With dask.distributed not importable the command prints the pip line and exits 2."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main([]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and 'pip install -e ".[sweep]"' in err


def test_grid_product_and_stable_ids(tmp_path):
    """A 2 x 3 grid is the Cartesian product in file order (itertools.product); run ids are
    the same on reloading and change when the fixed overrides change; the example sweep's
    scenes are valid and carry its grid values."""
    grid = {"simulation.seed": [1, 2], "forces.electrostatic.v_high": [600, 900, 1200]}
    a = load_sweep(sweep_file(tmp_path, "g", grid=grid))
    assert [tuple(r.values.values()) for r in a.runs] == [
        (s, v) for s in (1, 2) for v in (600, 900, 1200)
    ]
    assert len({r.run_id for r in a.runs}) == 6
    assert [r.run_id for r in load_sweep(a.path).runs] == [r.run_id for r in a.runs]
    b = load_sweep(sweep_file(tmp_path, "g", grid=grid, set=SHORT[:-1]))
    assert not {r.run_id for r in a.runs} & {r.run_id for r in b.runs}
    c = load_sweep(sweep_file(tmp_path, "g", grid=grid, outputs=None))
    check_scenes(c)  # no outputs given: the toner defaults, the first of them plotted
    assert c.outputs[0] == "development.image_area.mass_kg" == c.plot.y

    example = load_sweep(ROOT / "configs" / "sweeps" / "toner_bias.yaml")
    scenes = check_scenes(example)
    assert example.base == TONER
    assert [s.forces.electrostatic.v_high for s in scenes] == [600.0, 900.0, 1200.0, 1500.0]
    assert all(not s.output.png and not s.output.video for s in scenes)


@pytest.mark.slow
def test_local_cluster_sweep_failure_and_restart(tmp_path, capsys, cluster):
    """Three runs on a local cluster of 2 workers: two complete, one blows up (dt = 2e-6 s,
    60x the stability limit) and is a failed row with its BlowUpError; the figures equal the
    runs' summary.json and steps = end_time / dt = 2000. A second invocation runs nothing;
    --rerun-failed (on the cluster started here, by --scheduler) reruns only the failed one."""
    runs = [
        {"forces.electrostatic.v_high": 600},
        {"forces.electrostatic.v_high": 1500},
        {"simulation.dt": 2e-6, "simulation.allow_unstable_dt": True},
    ]
    path = sweep_file(tmp_path, "s", runs=runs, plot={"y": "development.image_area.count"})
    sweep = load_sweep(path)
    ids = [r.run_id for r in sweep.runs]
    assert main([str(path), "--workers", "2", "--no-frames", "--quiet"]) == 1
    out = tmp_path / "s"
    table = rows(out / "sweep.csv")
    assert list(table) == ids
    assert [table[i]["forces.electrostatic.v_high"] for i in ids] == ["600", "1500", ""]
    assert [table[i]["status"] for i in ids] == ["completed", "completed", "failed"]
    assert table[ids[2]]["error"].startswith("BlowUpError: blow-up guard: step ")
    for i in ids[:2]:
        summary = json.loads((out / "runs" / i / "summary.json").read_text())
        assert int(table[i]["steps"]) == summary["steps"] == 2000
        dev = summary["development"]
        assert int(table[i]["development.image_area.count"]) == dev["image_area"]["count"]
        assert int(table[i]["development.on_roll.count"]) == dev["on_roll"]["count"]
        assert float(table[i]["wall_time_s"]) > 0
        assert not list((out / "runs" / i).glob("frames"))  # --no-frames
    assert (out / "sweep.png").stat().st_size > 0
    assert not list(out.glob(".sweep.csv*"))  # the temporary file was renamed
    capsys.readouterr()

    stamps = {i: (out / "runs" / i / "summary.json").stat().st_mtime_ns for i in ids}
    assert main([str(path), "--no-frames"]) == 1
    err = capsys.readouterr().err
    assert "3 runs, 0 to run, skipping 2 completed before, skipping 1 failed before" in err
    assert rows(out / "sweep.csv") == table

    address = cluster.scheduler_address
    assert main([str(path), "--scheduler", address, "--rerun-failed", "--no-frames"]) == 1
    err = capsys.readouterr().err
    assert "3 runs, 1 to run, skipping 2 completed before" in err
    after = {i: (out / "runs" / i / "summary.json").stat().st_mtime_ns for i in ids}
    assert [after[i] == stamps[i] for i in ids] == [True, True, False]
    assert rows(out / "sweep.csv")[ids[2]]["status"] == "failed"


@pytest.mark.slow
def test_scheduler_address(tmp_path, cluster):
    """--scheduler ADDRESS runs a grid on the cluster started here; every run completes with
    steps = end_time / dt = 2000, with its frames, video and field plots (a dask worker is a
    daemonic process, which may not start the render process: they are made in threads)."""
    path = sweep_file(tmp_path, "r", grid={"forces.electrostatic.v_high": [900, 1200]})
    address = cluster.scheduler_address
    assert main([str(path), "--scheduler", address, "--quiet"]) == 0
    table = rows(tmp_path / "r" / "sweep.csv")
    assert [r["forces.electrostatic.v_high"] for r in table.values()] == ["900", "1200"]
    assert {r["status"] for r in table.values()} == {"completed"}
    assert {r["steps"] for r in table.values()} == {"2000"}
    for run_id in table:
        run = tmp_path / "r" / "runs" / run_id
        assert len(list((run / "frames").glob("frame_*.png"))) == 3  # frames 0, 1, 2
        assert (run / "toner.mp4").stat().st_size > 1000
        assert (run / "potential.png").stat().st_size > 0
