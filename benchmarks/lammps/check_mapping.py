"""Check the contact-law mapping in LAMMPS itself: forces of single contacts against ours.

    python benchmarks/lammps/check_mapping.py bed_1k.npz

Builds, with the bed's materials and the same include files (pair_*.lmp) and values that
run_lammps.py uses, three particle pairs (r = 0.01 m and 0.005 m) and three particles on the
floor at overlap --overlap, with no gravity: one at rest, one approaching at --vn, one sliding
at --vt. A 'run 0' gives LAMMPS's forces (in setup the tangential history is not advanced, so
a sliding contact carries only its dashpot). Each is compared with taichi_dem's law
(:mod:`taichi_dem.contact`): F_n = 4/3 E* sqrt(R*) delta^1.5, eta_n = 2 sqrt(m* K_n) with
K_n = 2 E* sqrt(R* delta), eta_s = sqrt(K_s/K_n) eta_n. Elastic forces must agree to rounding;
the dashpots to the ratio that the mapping states (README.md). Exits 1 if any differs from its
expectation by more than 1e-6 (relative).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lammps_bed import (  # noqa: E402
    ALPHA_OURS,
    Bed,
    BedError,
    gran_hertz_history_params,
    granular_params,
    load_bed,
)
from run_lammps import STYLES, find_tools  # noqa: E402

R_A, R_B = 0.01, 0.005  # m


def lammps_forces(
    bed: Bed, style: str, values: dict[str, float], delta: float, vn: float, vt: float, tools
) -> dict[str, float]:
    """Forces (N) on the probe particles after 'run 0': pair b (x, y) and floor particles."""
    lmp, mpiexec = tools
    rho = bed.density_particle
    atoms = []  # id, diameter, x, y
    for k, x0 in enumerate((0.2, 0.4, 0.6)):
        atoms.append((2 * k + 1, 2 * R_A, x0, 0.5))
        atoms.append((2 * k + 2, 2 * R_B, x0 + R_A + R_B - delta, 0.5))
    for k, x0 in enumerate((0.3, 0.5, 0.7)):
        atoms.append((7 + k, 2 * R_A, x0, R_A - delta))
    with tempfile.TemporaryDirectory(prefix="lammps_check_") as tmp:
        work = Path(tmp)
        data = work / "probe.data"
        body = "\n".join(f"{i} 1 {d!r} {rho!r} {x!r} {y!r} 0.0" for i, d, x, y in atoms)
        data.write_text(
            f"probe contacts\n\n{len(atoms)} atoms\n1 atom types\n\n0.0 1.0 xlo xhi\n"
            f"0.0 1.0 ylo yhi\n-0.01 0.01 zlo zhi\n\nAtoms # sphere\n\n{body}\n"
        )
        lines = [
            "units si",
            "dimension 2",
            "atom_style sphere",
            "atom_modify map array",
            "boundary f f p",
            "comm_modify vel yes",
            f"read_data {data}",
            f"neighbor {0.25 * R_A!r} bin",
            f"timestep {bed.dt!r}",
            f"variable width equal {1.0!r}",
            *[f"variable {k} equal {float(v)!r}" for k, v in values.items()],
            f"include {STYLES[style]}",
            "fix integ all nve/sphere",
            "fix plane all enforce2d",
            f"set atom 4 vx {-vn!r}",  # pair approaching
            f"set atom 6 vy {vt!r}",  # pair sliding
            f"set atom 8 vy {-vn!r}",  # floor approaching
            f"set atom 9 vx {vt!r}",  # floor sliding
            "run 0",
        ]
        for i in (2, 4, 6, 7, 8, 9):
            lines.append(f'print "F {i} $(fx[{i}]:%.17g) $(fy[{i}]:%.17g)"')
        (work / "in.probe").write_text("\n".join(lines) + "\n")
        cmd = [mpiexec, "-n", "1", lmp, "-in", "in.probe", "-log", "none", "-nocite"]
        env = dict(os.environ, OMP_NUM_THREADS="1")
        p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    if p.returncode != 0 or "ERROR" in p.stdout:
        err = [ln for ln in p.stdout.splitlines() if "ERROR" in ln] or [p.stderr[-400:]]
        raise SystemExit(f"LAMMPS failed on the probe contacts ({style}): {err[0]}")
    f = {}
    for ln in p.stdout.splitlines():
        s = ln.split()
        if len(s) == 4 and s[0] == "F":
            f[f"fx{s[1]}"], f[f"fy{s[1]}"] = float(s[2]), float(s[3])
    return f


def ours(e_star: float, r_star: float, m_star: float, delta: float, ks: float) -> dict:
    """Our F_n (N), eta_n and eta_s (N s/m) of one contact (taichi_dem.contact, Eqs. 26-31)."""
    a = math.sqrt(r_star * delta)
    kn = 2.0 * e_star * a
    eta = 2.0 * math.sqrt(m_star * kn)
    return {"fn": 4.0 / 3.0 * e_star * a * delta, "eta_n": eta, "eta_s": math.sqrt(ks) * eta}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("bed", type=Path, help="bed .npz (materials and the damping match)")
    ap.add_argument("--overlap", type=float, default=1e-5, help="probe overlap delta, m")
    ap.add_argument("--vn", type=float, default=1e-3, help="approach speed, m/s")
    ap.add_argument("--vt", type=float, default=1e-5, help="sliding speed, m/s")
    ap.add_argument("--restitution", type=float, default=1e-12, help="as in run_lammps.py")
    ap.add_argument("--lmp", default=None)
    ap.add_argument("--mpiexec", default=None)
    a = ap.parse_args()
    try:
        bed = load_bed(a.bed)
    except BedError as exc:
        raise SystemExit(str(exc)) from None
    tools = find_tools(a.lmp, a.mpiexec)
    d = a.overlap
    m = lambda r: 4.0 / 3.0 * math.pi * r**3 * bed.density_particle  # noqa: E731
    rs_pair = R_A * R_B / (R_A + R_B)
    ms_pair = m(R_A) * m(R_B) / (m(R_A) + m(R_B))
    o_pair = ours(bed.e_star_pp, rs_pair, ms_pair, d, bed.ks_ratio)
    o_wall = ours(bed.e_star_pw, R_A, m(R_A), d, bed.ks_ratio)
    print("| pair style | quantity | ours | LAMMPS | LAMMPS/ours | expected |")
    print("|---|---|---|---|---|---|")
    worst = 0.0
    for style in STYLES:
        if style == "granular":
            values, match = granular_params(bed, a.restitution)
            ratio = match["pp"].value / ALPHA_OURS  # coeff_restitution alpha / ours
            exp = {"pp": ratio, "pw": ratio}
            exp_t = {"pp": 1.0, "pw": 1.0}
        else:
            values, _ = gran_hertz_history_params(bed)
            exp, exp_t = {}, {}
            for kind, rs, ms, e_star in (
                ("pp", rs_pair, ms_pair, bed.e_star_pp),
                ("pw", R_A, m(R_A), bed.e_star_pw),
            ):
                a_c = math.sqrt(rs * d)
                eta = ours(e_star, rs, ms, d, bed.ks_ratio)["eta_n"]
                exp[kind] = values[f"gn_{kind}"] * ms * a_c / eta
                exp_t[kind] = exp[kind]
        f = lammps_forces(bed, style, values, d, a.vn, a.vt, tools)
        checks = [
            ("pair F_n at rest", o_pair["fn"], f["fx2"], 1.0),
            ("pair eta_n", o_pair["eta_n"], (f["fx4"] - f["fx2"]) / a.vn, exp["pp"]),
            ("pair eta_s", o_pair["eta_s"], -f["fy6"] / a.vt, exp_t["pp"]),
            ("floor F_n at rest", o_wall["fn"], f["fy7"], 1.0),
            ("floor eta_n", o_wall["eta_n"], (f["fy8"] - f["fy7"]) / a.vn, exp["pw"]),
            ("floor eta_s", o_wall["eta_s"], -f["fx9"] / a.vt, exp_t["pw"]),
        ]
        for name, o, lm, want in checks:
            ratio = lm / o
            worst = max(worst, abs(ratio / want - 1.0))
            print(f"| {style} | {name} | {o:.6g} | {lm:.6g} | {ratio:.6f} | {want:.6f} |")
    print(f"\nlargest relative departure from the expected ratio: {worst:.1e}")
    sys.exit(0 if worst < 1e-6 else 1)


if __name__ == "__main__":
    main()
