"""Labels and display units of plotted quantities (taichi_dem.quantities, sweep.png's axes)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from taichi_dem.config import ElectrostaticConfig
from taichi_dem.quantities import axis_label, display_unit, quantity
from taichi_dem.sweep import load_sweep
from taichi_dem.sweep.plot import sweep_figure
from taichi_dem.sweep.table import ResultTable

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "si,values,unit,factor",
    [
        # closed forms of the unit definitions
        ("kg", [3.8e-11], "ng", 1e12),  # 140 toner of 0.27 ng
        ("kg/m^2", [0.0156], "mg/cm²", 100.0),  # 1 kg/m^2 = 1e6 mg / 1e4 cm^2
        ("C/kg", [-0.02], "µC/g", 1e3),  # 20 uC/g = 0.02 C/kg
        ("m", [4e-6, 2.5e-6], "µm", 1e6),
        ("m", [0.2], "mm", 1e3),
        ("m", [1.5], "m", 1.0),
        ("s", [5e-4], "µs", 1e6),
        ("Pa", [4.9e9], "GPa", 1e-9),
        ("V", [600.0, 1500.0], "V", 1.0),  # a unit of its own: shown as it is
        ("m", [], "m", 1.0),  # nothing to scale by
    ],
)
def test_display_unit(si, values, unit, factor):
    """Reference: the SI prefixes; the largest unit in which the largest |value| is >= 1."""
    assert display_unit(si, values) == (unit, pytest.approx(factor, rel=1e-15))


def test_scene_key_name_and_unit_come_from_the_declarations():
    """Reference: the key's own field metadata (doc and unit) in the config dataclasses, read
    here independently; a distribution's mean takes the unit of what it draws (m)."""
    meta = {f.name: f.metadata for f in ElectrostaticConfig.__dataclass_fields__.values()}
    q = quantity("forces.electrostatic.v_high")
    assert q.unit == meta["v_high"]["unit"] == "V"
    assert q.name == "electrostatic.v_high: " + meta["v_high"]["doc"]
    assert quantity("particles.0.radius_distribution.median").unit == "m"
    assert quantity("particles.0.radius_distribution.sigma").unit == ""
    assert quantity("particles.1.charge_to_mass_distribution.mean").unit == "C/kg"
    assert quantity("materials.toner.density").unit == "kg/m^3"


def test_summary_key_unit_from_its_suffix():
    """Reference: summary.json's naming rule (the SI unit as the key's suffix: _kg, _kg_m2,
    _m, _s); counts and ratios have none."""
    assert quantity("development.image_area.mass_kg").unit == "kg"
    assert quantity("development.image_area.mass_per_area_kg_m2").unit == "kg/m^2"
    assert quantity("bed_height_m").unit == "m"
    assert quantity("development.fog.count").unit == ""
    assert quantity("packing_fraction").name == "packing fraction"


def test_sweep_plot_axes_name_and_unit(tmp_path):
    """The shipped sweep's figure: x is v_high in V (its declared unit), y the developed mass
    in ng, and the plotted values are the SI values of sweep.csv times the unit's factor
    (reference: the rows given here; 1 kg = 1e12 ng)."""
    sweep = load_sweep(ROOT / "configs" / "sweeps" / "toner_bias.yaml", out=tmp_path)
    table = ResultTable(sweep)
    y_key = sweep.plot.y
    for k, run in enumerate(sweep.runs):
        table.rows[run.run_id] = {
            "run_id": run.run_id,
            "status": "completed",
            y_key: str(1e-11 * (k + 1)),
        }
    fig = sweep_figure(sweep, table)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "electrostatic.v_high: roll voltage, high level (V)"
    assert ax.get_ylabel() == "development, image area: mass (ng)"
    (line,) = ax.get_lines()
    assert list(line.get_xdata()) == [600.0, 900.0, 1200.0, 1500.0]
    assert list(line.get_ydata()) == pytest.approx([10.0, 20.0, 30.0, 40.0], rel=1e-12)
    assert axis_label("development.image_area.mass_kg", [3.8e-11]) == (
        "development, image area: mass (ng)",
        pytest.approx(1e12),
    )
    json.dumps(ax.get_title())  # a plain string
