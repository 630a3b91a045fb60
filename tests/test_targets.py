"""The pure logic of benchmarks/targets.py (issue 28's benchmark): no timing here."""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import targets as T  # noqa: E402
from readme_table import (  # noqa: E402
    BEGIN,
    END,
    TARGETS_BEGIN,
    TARGETS_END,
    render_targets,
    replace_block,
)


def test_fit_line_recovers_a_known_line():
    """Reference: closed form. Points on t = 40 us + 60 ns x N (the fixed-cost fit's model)
    give back a and b to round-off; with a fourth point off the line, the fit equals the
    least-squares solution of numpy.linalg.lstsq (an independent solver)."""
    ns = [100.0, 300.0, 1000.0]
    a, b = T.fit_line(ns, [40e-6 + 60e-9 * n for n in ns])
    assert a == pytest.approx(40e-6, rel=1e-12) and b == pytest.approx(60e-9, rel=1e-12)
    xs = np.array([100.0, 300.0, 1000.0, 3000.0])
    ys = 40e-6 + 60e-9 * xs + np.array([0.0, 0.0, 0.0, 5e-6])
    ref = np.linalg.lstsq(np.stack([np.ones(4), xs], 1), ys, rcond=None)[0]
    a, b = T.fit_line(list(xs), list(ys))
    assert a == pytest.approx(ref[0], rel=1e-10) and b == pytest.approx(ref[1], rel=1e-10)


def test_fit_line_needs_two_sizes():
    """Reference: a line needs two distinct abscissae; one size is refused, naming them."""
    with pytest.raises(ValueError, match="two or more distinct"):
        T.fit_line([1000.0, 1000.0], [1.0, 2.0])


def test_targets_and_verdicts():
    """Reference: the issue's wording. 'at least' passes at equality, 'under' does not,
    'at most' does; the 2-thread target is 1.8 at 1e4 and 1e5 and 1.5 at 1e6."""
    assert T.Target(">=", 2.5).passes(2.5) and not T.Target(">=", 2.5).passes(2.49)
    assert not T.Target("<", 50.0).passes(50.0) and T.Target("<", 50.0).passes(49.9)
    assert T.Target("<=", 0.5).passes(0.5) and not T.Target("<=", 0.5).passes(0.51)
    assert [T.two_thread_target(n).bound for n in (10_000, 100_000, 1_000_000)] == [1.8, 1.8, 1.5]
    assert T.verdict(2.33, T.FUSED_VS_LAMMPS1) == "2.33 MISS"
    assert T.verdict(2.6, T.FUSED_VS_LAMMPS1) == "2.60 pass"
    assert T.verdict(None, T.FUSED_VS_LAMMPS1) == "-"
    assert T.verdict(float("nan"), T.FUSED_VS_LAMMPS1) == "-"
    assert T.ratio(3.0, 2.0) == 1.5 and T.ratio(None, 2.0) is None and T.ratio(1.0, 0.0) is None


def test_thread_counts():
    """Reference: the scaling table's definition, 1, 2, 4, ... below the cores, and the cores."""
    assert T.thread_counts(1) == [1]
    assert T.thread_counts(2) == [1, 2]
    assert T.thread_counts(6) == [1, 2, 4, 6]
    assert T.thread_counts(16) == [1, 2, 4, 8, 16]


def test_ceiling_uses_the_copy_bandwidth_of_as_many_processes():
    """Reference: traffic.py's ceiling, 2 x GB/s copied x 1e9 / bytes per particle-step,
    computed here by hand: a 2-thread row takes the 2-process figure, a 4-thread row the
    largest count measured below it; a GPU row (threads None) has no CPU ceiling."""
    best = {1: 14.0, 2: 20.0}
    assert T.ceiling_for(400.0, 1, best) == pytest.approx(2 * 14e9 / 400)
    assert T.ceiling_for(400.0, 2, best) == pytest.approx(2 * 20e9 / 400)
    assert T.ceiling_for(400.0, 4, best) == pytest.approx(2 * 20e9 / 400)
    assert T.ceiling_for(400.0, None, best) is None
    assert T.ceiling_for(400.0, 1, {}) is None


LOG = """LAMMPS (22 Jul 2025 - Update 4)
Step          Time           KinEng         c_erot
         0   0               0              0
    220000   0.55            1.2e-11        4.8e-12
Loop time of 6.62562 on 1 procs for 220000 steps with 149 atoms

Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 2.1        | 2.1        | 2.1        |   0.0 | 31.70
Output  | 0.11104    | 0.11104    | 0.11104    |   0.0 |  1.68
Other   |            | 0.4        |            |       |  6.04

Total # of neighbors = 333
Ave neighs/atom = 2.2348993
Neighbor list builds = 245
Dangerous builds = 0
Total wall time: 0:00:06
"""


def test_lammps_log_figures():
    """Reference: the lines of a LAMMPS 22 Jul 2025 log (copied from a run of
    in.packing149): loop time, the Output section, the steps and the listed neighbours."""
    assert T.lammps_split(LOG) == {"loop_s": 6.62562, "output_s": 0.11104, "steps": 220000}
    assert T.ave_neighs(LOG) == [2.2348993]
    assert T.ave_neighs(LOG + LOG.replace("2.2348993", "2.5")) == [2.2348993, 2.5]
    with pytest.raises(RuntimeError, match="expected one run"):
        T.lammps_split(LOG + LOG)


def test_packing149_starts_where_ours_does(tmp_path):
    """Reference: configs/packing.yaml and our generator (taichi_dem.generate, seed 1). The
    LAMMPS bed holds the same 149 particles, x shifted by the vessel's xmin (-0.1 m) so that
    the vessel is 0 < x < 0.2 m, at rest, with Table 1's materials, the scene's friction, dt
    and gravity; its run has 220,000 steps, a snapshot every 2,000 (110 frames + the first)
    and a thermo row every 400 (550 samples + the first); the data file lists them all."""
    from taichi_dem.config import load_scene
    from taichi_dem.generate import build_particles

    bed, settings = T.packing_bed()
    p = build_particles(load_scene(T.PACKING))
    assert bed.n == 149 and np.array_equal(bed.radius, p.radius)
    assert np.array_equal(bed.x, p.x + 0.1) and np.array_equal(bed.y, p.y)
    assert (bed.width, bed.dt, bed.gravity) == (0.2, 2.5e-6, -9.81)
    assert (bed.E_particle, bed.nu_particle, bed.density_particle) == (4.9e9, 0.23, 2500.0)
    assert (bed.E_wall, bed.nu_wall, bed.mu_pp, bed.mu_pw) == (3.9e9, 0.25, 0.25, 0.17)
    assert settings == {"nsteps": 220_000, "frame_every": 2000, "thermo_every": 400,
                        "skin": 0.25 * 0.01}  # fmt: skip
    data = tmp_path / "p.data"
    T.write_data(bed, data)
    rows = data.read_text().split("Atoms # sphere\n\n", 1)[1].splitlines()
    got = np.array([[float(v) for v in r.split()] for r in rows])
    assert got.shape == (149, 7)
    assert np.array_equal(got[:, 2], 2 * p.radius) and np.array_equal(got[:, 5], p.y)
    assert np.allclose(got[:, 4], p.x + 0.1, rtol=0, atol=1e-15)


def test_targets_block_rewritten_between_its_markers_only():
    """Reference: the page's text outside the targets markers, the bench block included, is
    unchanged byte for byte; the block is render_targets of the document (an independent
    call) with its machine line and each table's run line; a second rewrite changes nothing."""
    t = T.Table("ratios", "Ratios", ["particles", "fused 1T / LAMMPS 1 rank (>= 2.5)"], live=False)
    t.add(["10,000", "2.33 MISS"])
    t.run.update({"date": "2026-01-01 00:00", "commit": "abc", "load_start": 0.5,
                  "load_end": 0.7, "seconds": 3.0})  # fmt: skip
    doc = {"machine": {"cpu": "AMD EPYC", "cpus": 2},
           "run": {"date": "2026-01-01 00:00", "commit": "abc", "load_before": [0.1, 0.2, 0.3],
                   "load_after": [0.4, 0.5, 0.6], "seconds": 10.0},
           "tables": {"ratios": t.as_dict()}}  # fmt: skip
    head = f"# Performance\n\n{BEGIN}\nbench tables\n{END}\n\n## Targets\n\n"
    text = f"{head}{TARGETS_BEGIN}\nold\n{TARGETS_END}\n\ntail\n"
    new = replace_block(text, render_targets(doc), "p.md", TARGETS_BEGIN, TARGETS_END)
    assert new.startswith(head + TARGETS_BEGIN + "\n") and new.endswith(f"{TARGETS_END}\n\ntail\n")
    body = new[len(head) + len(TARGETS_BEGIN) + 1 : -len(f"{TARGETS_END}\n\ntail\n") - 1]
    assert body == render_targets(doc)
    assert "| 10,000 | 2.33 MISS |" in body and "AMD EPYC, 2 logical CPUs" in body
    assert "before 0.10/0.20/0.30, after 0.40/0.50/0.60" in body and "commit abc" in body
    assert replace_block(new, render_targets(doc), "p.md", TARGETS_BEGIN, TARGETS_END) == new
    with pytest.raises(SystemExit, match="targets:begin"):
        replace_block(head, "x", "p.md", TARGETS_BEGIN, TARGETS_END)


def test_crossover_interpolates_in_log_n():
    """The layout rule's crossing: ratios 0.5 at 1e3 and 2 at 1e4 are symmetric about 1 in
    log, so the crossing is at the geometric mean sqrt(1e3 x 1e4) (closed form); a ratio
    that never crosses from below gives None."""
    assert T.crossover([(1_000, 0.5), (10_000, 2.0)]) == pytest.approx(10**3.5, rel=1e-12)
    assert T.crossover([(100, 0.4), (1_000, 0.5), (10_000, 2.0)]) == pytest.approx(10**3.5)
    assert T.crossover([(100, 1.2), (1_000, 1.5)]) is None
    assert T.crossover([(100, 0.2)]) is None
