"""Tests for taichi_dem.vtk: files read back by independent readers (meshio; vtk when installed).

Values are compared exactly (dtype and bits): the writer only copies bytes, so any difference is a
bug. meshio 5.3 cannot read an UnstructuredGrid with zero cells (its ``_organize_cells`` indexes
``types[0]``; it fails the same way on VTK's own writer output), so empty frames are checked by
parsing the XML and the appended block headers, and by vtk's reader when it is installed.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path
from xml.etree import ElementTree as ET

import meshio
import numpy as np
import pytest
from conftest import skip_unless_required

from taichi_dem import vtk as dv

try:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
except ImportError:
    vtkXMLUnstructuredGridReader = None


@pytest.fixture
def needs_vtk() -> None:
    """Skip without vtk (an optional reader), or fail where TAICHI_DEM_REQUIRE names it (CI)."""
    if vtkXMLUnstructuredGridReader is None:
        skip_unless_required("vtk", 'vtk is not importable (pip install -e ".[vtk]")')


def _particles(n: int = 7, seed: int = 1) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Random particle frame with every dtype/shape the writer is meant to carry."""
    rng = np.random.default_rng(seed)
    arrays = {
        "radius": rng.uniform(1e-4, 2e-4, n).astype(np.float32),
        "velocity": rng.normal(size=(n, 2)),
        "omega": rng.normal(size=n),
        "omega_vec": np.column_stack([np.zeros(n), np.zeros(n), rng.normal(size=n)]).astype("f4"),
        "material": rng.integers(0, 3, n).astype(np.int32),
        "charge": rng.normal(scale=1e-15, size=n),
        "coordination": rng.integers(0, 6, n).astype(np.int32),
        "id": np.arange(n, dtype=np.int64) * 2**40,
        "fixed": rng.integers(0, 2, n).astype(bool),
    }
    return rng.uniform(-1, 1, n), rng.uniform(0, 2, n), arrays


def _expected(a: np.ndarray) -> np.ndarray:
    """What the file must hold: (n, 2) padded with a zero third column, bool as uint8."""
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    if a.ndim == 2 and a.shape[1] == 2:
        a = np.column_stack([a, np.zeros(len(a), a.dtype)])
    return a


def _assert_same(got: np.ndarray, want: np.ndarray, name: str) -> None:
    assert got.dtype == want.dtype, f"{name}: dtype {got.dtype} != {want.dtype}"
    np.testing.assert_array_equal(got, want, err_msg=name)


def _contacts(m: int = 9, n: int = 6, seed: int = 2):
    """Random contact network: n centres, m pairs (i, j) and force arrays."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, (n, 2))
    i = rng.integers(0, n, m).astype(np.int32)
    j = (i + rng.integers(1, n, m)) % n
    arrays = {
        "normal_force": rng.uniform(0, 1e-3, m),
        "tangential_force": rng.normal(scale=1e-4, size=m).astype(np.float32),
        "force": rng.normal(size=(m, 2)),
        "sliding": rng.integers(0, 2, m).astype(np.int32),
    }
    return pts, i, j, arrays


def test_particles_roundtrip_meshio(tmp_path: Path) -> None:
    """meshio reads positions (x, y, 0), one vertex per particle and every array bit-exactly."""
    x, y, arrays = _particles()
    f = tmp_path / "p.vtu"
    dv.write_particles_vtu(f, x, y, arrays)
    m = meshio.read(f)
    _assert_same(m.points, np.column_stack([x, y, np.zeros_like(x)]), "points")
    assert [c.type for c in m.cells] == ["vertex"]
    np.testing.assert_array_equal(m.cells[0].data.ravel(), np.arange(len(x)))
    assert set(m.point_data) == set(arrays)
    for k, v in arrays.items():
        _assert_same(m.point_data[k], _expected(v), k)


def test_float32_positions_kept(tmp_path: Path) -> None:
    """float32 x and y are written as Float32 points, exactly (reference: the input values)."""
    x, y = np.array([0.1, 0.2], np.float32), np.array([0.3, -0.4], np.float32)
    dv.write_particles_vtu(tmp_path / "p.vtu", x, y, {})
    m = meshio.read(tmp_path / "p.vtu")
    _assert_same(m.points, np.column_stack([x, y, np.zeros(2, np.float32)]), "points")


def test_contacts_roundtrip_meshio(tmp_path: Path) -> None:
    """meshio reads line k from centre i[k] to centre j[k] and the cell data bit-exactly.

    Reference: the input centres; each line has its own end points 2k, 2k+1.
    """
    pts, i, j, arrays = _contacts()
    f = tmp_path / "c.vtu"
    dv.write_contacts_vtu(f, pts, i, j, arrays)
    m = meshio.read(f)
    assert [c.type for c in m.cells] == ["line"]
    lines = m.cells[0].data
    np.testing.assert_array_equal(lines, np.arange(2 * len(i)).reshape(-1, 2))
    centres = np.column_stack([pts, np.zeros(len(pts))])
    _assert_same(m.points[lines[:, 0]], centres[i], "start points")
    _assert_same(m.points[lines[:, 1]], centres[j], "end points")
    assert set(m.cell_data) == set(arrays)
    for k, v in arrays.items():
        _assert_same(m.cell_data[k][0], _expected(v), k)


def _xml_and_blocks(path: Path) -> tuple[ET.Element, bytes]:
    """The XML of a raw-appended .vtu (with AppendedData emptied) and its raw data after '_'."""
    raw = path.read_bytes()
    start = raw.index(b'<AppendedData encoding="raw">') + len(b'<AppendedData encoding="raw">')
    stop = raw.rindex(b"</AppendedData>")
    root = ET.fromstring(raw[:start] + raw[stop:])
    return root, raw[start:stop].split(b"_", 1)[1]


def test_empty_frames_are_valid(tmp_path: Path) -> None:
    """0 particles / 0 contacts: well-formed XML, counts 0, every array a zero-length block.

    Reference: VTK XML format, raw appended data = per array a UInt64 byte count then the bytes.
    """
    dv.write_particles_vtu(tmp_path / "p.vtu", np.zeros(0), np.zeros(0), {"radius": np.zeros(0)})
    dv.write_contacts_vtu(tmp_path / "c.vtu", np.zeros((0, 2)), [], [], {"fn": np.zeros(0)})
    for name, n_arrays in [("p.vtu", 5), ("c.vtu", 5)]:
        root, data = _xml_and_blocks(tmp_path / name)
        assert root.get("header_type") == "UInt64" and root.get("byte_order") == "LittleEndian"
        piece = root.find("UnstructuredGrid/Piece")
        assert piece is not None
        assert (piece.get("NumberOfPoints"), piece.get("NumberOfCells")) == ("0", "0")
        offsets = [int(d.get("offset", -1)) for d in root.iter("DataArray")]
        assert offsets == [8 * k for k in range(n_arrays)]
        assert data[: 8 * n_arrays] == bytes(8 * n_arrays)


def test_pvd_lists_times_and_files(tmp_path: Path) -> None:
    """The .pvd parses with xml.etree and lists every added (time, relative file), times exact."""
    times = [0.0, 1e-4, 2.5e-4 + 1e-19, 1.0 / 3.0]
    pvd = dv.PvdIndex(tmp_path / "particles.pvd")
    assert ET.parse(tmp_path / "particles.pvd").getroot().find("Collection") is not None
    for k, t in enumerate(times):
        f = tmp_path / f"particles_{k:04d}.vtu"
        dv.write_particles_vtu(f, [0.0], [0.0], {"radius": [1.0]})
        pvd.add(t, f)
    root = ET.parse(tmp_path / "particles.pvd").getroot()
    assert root.get("type") == "Collection"
    ds = root.findall("Collection/DataSet")
    assert [float(d.get("timestep", "nan")) for d in ds] == times
    assert [d.get("file") for d in ds] == [f"particles_{k:04d}.vtu" for k in range(len(times))]
    resumed = dv.PvdIndex(tmp_path / "particles.pvd", resume=True)
    assert [t for t, _ in resumed.entries] == times


def test_failed_write_leaves_previous_files(tmp_path: Path, monkeypatch) -> None:
    """A write failing before or at os.replace keeps the old .pvd/.vtu and leaves no partial file.

    Reference: the atomic-replace contract (the final name only ever holds complete content).
    """
    x, y, arrays = _particles()
    f0, f1 = tmp_path / "p_0.vtu", tmp_path / "p_1.vtu"
    pvd = dv.PvdIndex(tmp_path / "p.pvd")
    dv.write_particles_vtu(f0, x, y, arrays)
    pvd.add(0.5, f0)
    before = (tmp_path / "p.pvd").read_bytes()

    for target in ("replace", "fsync"):

        def boom(*args, target=target):
            raise OSError(f"simulated {target} failure")

        monkeypatch.setattr(dv.os, target, boom)
        with pytest.raises(OSError, match="simulated"):
            dv.write_particles_vtu(f1, x, y, arrays)
        with pytest.raises(OSError, match="simulated"):
            dv.write_particles_vtu(f0, x + 1.0, y, arrays)  # overwrite attempt
        with pytest.raises(OSError, match="simulated"):
            pvd.add(1.0, f1)
        monkeypatch.undo()

        assert not f1.exists()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["p.pvd", "p_0.vtu"]
        assert (tmp_path / "p.pvd").read_bytes() == before
        assert pvd.entries == [(0.5, "p_0.vtu")]
        np.testing.assert_array_equal(meshio.read(f0).points[:, 0], x)


_WRITER = """
import importlib.util, itertools, sys
from pathlib import Path
import numpy as np
spec = importlib.util.spec_from_file_location("vtkw", sys.argv[1])
m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)
out, n = Path(sys.argv[2]), 20000
pvd = m.PvdIndex(out / "p.pvd")
for k in itertools.count():
    f = out / f"p_{k:05d}.vtu"
    m.write_particles_vtu(f, np.arange(n) * 1.0, np.zeros(n), {"radius": np.full(n, float(k))})
    pvd.add(k * 1e-3, f)
"""


@pytest.mark.parametrize("delay_s", [0.0025 * k for k in range(8)])
def test_killed_run_leaves_readable_index(tmp_path: Path, delay_s: float) -> None:
    """SIGKILL a writer mid-run: the .pvd parses, lists frames 0..K-1, each complete (meshio).

    Reference: every listed frame k must hold n points with radius == k; any further final-name
    .vtu must be complete too. Only hidden ``.*.tmp`` files may be partial. A frame (1 MB .vtu
    plus .pvd, both fsynced) takes ~10-20 ms here, so the kill delays spread over one frame.
    """
    frames = 2
    src = Path(dv.__file__)
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(src), str(tmp_path)])
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            pvd = tmp_path / "p.pvd"
            if pvd.exists() and len(ET.parse(pvd).getroot().findall(".//DataSet")) >= frames:
                break
            time.sleep(0.002)
        time.sleep(delay_s)
    finally:
        proc.kill()
        proc.wait()
    ds = ET.parse(tmp_path / "p.pvd").getroot().findall("Collection/DataSet")
    assert len(ds) >= frames
    listed = [d.get("file") for d in ds]
    assert listed == [f"p_{k:05d}.vtu" for k in range(len(ds))]
    assert [float(d.get("timestep", "nan")) for d in ds] == [k * 1e-3 for k in range(len(ds))]
    finals = sorted(p.name for p in tmp_path.glob("p_*.vtu"))
    assert finals[: len(listed)] == listed and len(finals) <= len(listed) + 1
    for name in finals:
        k = int(re.findall(r"\d+", name)[0])
        mesh = meshio.read(tmp_path / name)
        assert len(mesh.points) == 20000
        np.testing.assert_array_equal(mesh.point_data["radius"], np.full(20000, float(k)))
    assert all(p.name.endswith(".tmp") for p in tmp_path.glob(".*"))


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda d: dv.write_particles_vtu(d / "p.vtu", [0, 1], [0], {}), "x and y"),
        (lambda d: dv.write_particles_vtu(d / "p.vtu", [0], [0], {"r": [1, 2]}), "'r'"),
        (lambda d: dv.write_particles_vtu(d / "p.vtu", [0], [0], {"v": np.ones((1, 4))}), "'v'"),
        (lambda d: dv.write_particles_vtu(d / "p.vtu", [0], [0], {"h": np.ones(1, "f2")}), "f"),
        (lambda d: dv.write_contacts_vtu(d / "c.vtu", np.zeros((2, 2)), [0], [2], {}), "[0, 2)"),
        (lambda d: dv.write_contacts_vtu(d / "c.vtu", np.zeros((2, 2)), [0.0], [1], {}), "integer"),
        (lambda d: dv.write_particles_vtu(d / "no" / "p.vtu", [0], [0], {}), "does not exist"),
        (lambda d: dv.PvdIndex(d / "p.pvd").add(float("nan"), d / "p.vtu"), "finite"),
    ],
)
def test_bad_input_one_clear_line(tmp_path: Path, call, message: str) -> None:
    """Bad input raises one line naming the offending key/value/path (reference: team standard)."""
    with pytest.raises((ValueError, FileNotFoundError)) as info:
        call(tmp_path)
    assert message in str(info.value) and "\n" not in str(info.value)


def _vtk_read(path: Path):
    """Read a .vtu with vtk's XML reader; fail on any error event it raises."""
    errors: list[str] = []
    reader = vtkXMLUnstructuredGridReader()
    reader.AddObserver("ErrorEvent", lambda obj, ev: errors.append(ev))
    reader.SetFileName(str(path))
    reader.Update()
    assert not errors and reader.GetErrorCode() == 0, f"vtk reader errors on {path}"
    return reader.GetOutput()


@pytest.mark.usefixtures("needs_vtk")
def test_vtk_reader_particles_contacts_and_empty(tmp_path: Path) -> None:
    """vtk's XMLUnstructuredGridReader reads the same arrays, cell types and connectivity."""
    x, y, arrays = _particles()
    dv.write_particles_vtu(tmp_path / "p.vtu", x, y, arrays)
    g = _vtk_read(tmp_path / "p.vtu")
    _assert_same(vtk_to_numpy(g.GetPoints().GetData()), np.column_stack([x, y, 0 * x]), "points")
    assert {g.GetCellType(c) for c in range(g.GetNumberOfCells())} == {dv.VTK_VERTEX}
    np.testing.assert_array_equal(
        vtk_to_numpy(g.GetCells().GetConnectivityArray()), np.arange(len(x))
    )
    for k, v in arrays.items():
        _assert_same(vtk_to_numpy(g.GetPointData().GetArray(k)), _expected(v), k)

    pts, i, j, carr = _contacts()
    dv.write_contacts_vtu(tmp_path / "c.vtu", pts, i, j, carr)
    g = _vtk_read(tmp_path / "c.vtu")
    assert {g.GetCellType(c) for c in range(g.GetNumberOfCells())} == {dv.VTK_LINE}
    conn = vtk_to_numpy(g.GetCells().GetConnectivityArray()).reshape(-1, 2)
    ends = vtk_to_numpy(g.GetPoints().GetData())[conn][:, :, :2]
    np.testing.assert_array_equal(ends, np.stack([pts[i], pts[j]], axis=1))
    for k, v in carr.items():
        _assert_same(vtk_to_numpy(g.GetCellData().GetArray(k)), _expected(v), k)

    dv.write_particles_vtu(tmp_path / "e.vtu", [], [], {"radius": np.zeros(0, np.float32)})
    dv.write_contacts_vtu(tmp_path / "ec.vtu", np.zeros((3, 2)), [], [], {"fn": np.zeros(0)})
    e, ec = _vtk_read(tmp_path / "e.vtu"), _vtk_read(tmp_path / "ec.vtu")
    assert (e.GetNumberOfPoints(), e.GetNumberOfCells(), ec.GetNumberOfCells()) == (0, 0, 0)
    assert ec.GetNumberOfPoints() == 0
    assert e.GetPointData().GetArray("radius").GetNumberOfTuples() == 0
    assert ec.GetCellData().GetArray("fn").GetNumberOfTuples() == 0


@pytest.mark.usefixtures("needs_vtk")
def test_vtk_tube_pipeline_keeps_each_contact_force(tmp_path: Path) -> None:
    """docs/user-guide/paraview.md's contacts pipeline, in VTK: surface, cell-to-point data,
    tubes by force.

    Reference: three contacts meeting at one centre with |F_n| = 1, 2, 3 N. Each line owns its end
    points, so after Cell Data to Point Data both ends of line k hold exactly F_k (shared centres
    would hold the mean, 2 N), and each tube has the By Scalar radius of its own force.
    """
    from vtkmodules.vtkFiltersCore import vtkCellDataToPointData, vtkTubeFilter
    from vtkmodules.vtkFiltersGeometry import vtkGeometryFilter

    centres = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    fn = np.array([1.0, 2.0, 3.0])
    dv.write_contacts_vtu(tmp_path / "c.vtu", centres, [0, 0, 0], [1, 2, 3], {"fn": fn})
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(tmp_path / "c.vtu"))
    surface = vtkGeometryFilter()
    surface.SetInputConnection(reader.GetOutputPort())
    c2p = vtkCellDataToPointData()
    c2p.SetInputConnection(surface.GetOutputPort())
    c2p.Update()
    point_fn = vtk_to_numpy(c2p.GetOutput().GetPointData().GetArray("fn"))
    _assert_same(point_fn, np.repeat(fn, 2), "point fn")
    tube = vtkTubeFilter()
    tube.SetInputConnection(c2p.GetOutputPort())
    tube.SetInputArrayToProcess(0, 0, 0, 0, "fn")  # point association
    tube.SetVaryRadiusToVaryRadiusByScalar()
    tube.SetRadius(0.01)
    tube.SetRadiusFactor(3.0)
    tube.SetNumberOfSides(8)
    tube.Update()
    out = tube.GetOutput()
    p = vtk_to_numpy(out.GetPoints().GetData())
    f = vtk_to_numpy(out.GetPointData().GetArray("fn"))
    np.testing.assert_array_equal(np.unique(f), fn)  # every tube ring carries one contact's F
    # By Scalar: r = Radius (1 + (RadiusFactor - 1) (F - Fmin) / (Fmax - Fmin)) = 0.01 F m here;
    # ring points lie at r from their contact's axis (the line from the origin to centre F).
    axis = np.column_stack([centres[f.astype(int)], np.zeros(len(f))])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    dist = np.linalg.norm(p - np.sum(p * axis, axis=1, keepdims=True) * axis, axis=1)
    np.testing.assert_allclose(dist, 0.01 * f, rtol=1e-9)
