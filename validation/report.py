"""Assemble report.md and report.json from the cases' results."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import taichi as ti

from taichi_dem.runtime import init_taichi

from .cases import CASES
from .common import clean, elapsed, log, pct, restart_clock

METHOD = (
    "Wall time is the stepping only: the median of the timed runs with (min-max). "
    "Impacts: one Simulation per setting; the step-by-step measurement run compiles the "
    "kernel (once per structure: dt and materials are runtime values), then each timed run "
    "restores the saved start state (`save_state` / `load_state`, exact) and times one "
    "`advance(steps)` call for the whole impact; it must end in the measured state bit for "
    "bit (checked). Scenes: one Simulation per setting (kernels are shared by every setting "
    "of one structure); its start state is saved once and restored before each timed run, "
    "which must reproduce the first run bit for bit (checked); `advance(1)` first (the first "
    "run of a structure compiles there; not timed), then the remaining steps in one "
    "`advance` call. Field: the kernel's first launch compiles, then launches are timed. dt "
    "fractions are of the scene's contact stability limit `sim.limit.dt_limit`. Other "
    "processes share this machine, so the timings are noisy."
)


def _commit() -> str:
    """The checkout's commit (short hash, '+ local changes' when the tree differs), or '?'."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except OSError:
        return "?"
    return f"{head}{' (+ local changes)' if dirty else ''}" if head else "?"


def _meta(command: str, quick: bool, repeats: int, tol: float) -> dict[str, Any]:
    return {
        "command": command,
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "quick": bool(quick),
        "repeats": repeats,
        "tolerance": tol,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}",
        "python": platform.python_version(),
        "taichi": ".".join(map(str, ti.__version__)),
    }


def _head(meta: dict[str, Any], total: float) -> list[str]:
    return [
        "# Speed against error",
        "",
        f"`{meta['command'].strip()}` on {meta['machine']}, Python {meta['python']}, "
        f"Taichi {meta['taichi']}, {meta['date']}, commit {meta.get('commit', '?')}; "
        f"{'quick' if meta['quick'] else 'full'} "
        f"set, {meta['repeats']} timed run(s) per setting, tolerance {pct(meta['tolerance'])}; "
        f"total runtime {total:.0f} s.",
        "",
        METHOD,
        "",
    ]


def write_report(
    out: Path, only: list[str], quick: bool, repeats: int, tol: float, command: str
) -> int:
    """Run the cases named in only (in report order) and write report.md, report.json and
    their plots into out; what was measured is written even when a case fails (which then
    re-raises). Leaves Taichi in float64."""
    restart_clock()
    out.mkdir(parents=True, exist_ok=True)
    data: dict[str, Any] = {"meta": _meta(command, quick, repeats, tol), "cases": {}}
    md: list[str] = []
    plots: dict[str, str] = {}
    try:
        for name, case in CASES.items():
            if name in only:
                res = case.run(case.plan(quick), repeats, tol, out)
                data["cases"][name] = res.data
                md += res.markdown
                plots[name] = res.plot
    except Exception as exc:  # write what was measured before failing, then re-raise
        log(f"failed: {type(exc).__name__}: {exc}")
        md += [f"**The report stopped early: {type(exc).__name__}: {exc}**", ""]
        data["error"] = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        init_taichi("cpu", "float64")
        total = elapsed()
        data["total_runtime_s"] = total
        (out / "report.md").write_text("\n".join(_head(data["meta"], total) + md))
        (out / "report.json").write_text(json.dumps(clean(data), indent=1, allow_nan=False))
        log(f"written {out / 'report.md'}, report.json and {len(plots)} plot(s); {total:.0f} s")
    return 0
