"""benchmarks/trees.lockstep: the order in which it asks workers for timed segments, and its
failure message. Reference: the protocol its docstring states (every worker answers "ready",
then one rate per "go"; rounds alternate A B, B A), checked with stand-in workers that record
the order of the requests instead of stepping a simulation (no Taichi)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from trees import lockstep, ratio_cell  # noqa: E402

WORKER = """
import json, os, sys
assert sys.argv[1:3] == ["--worker", "--lockstep"], sys.argv
tree = os.path.basename(os.environ["PYTHONPATH"])
if tree == "broken":
    sys.exit("no such scene: broken")
print("[Taichi] a banner line that is not JSON", flush=True)
print(json.dumps({"ready": True}), flush=True)
n = 0
for line in sys.stdin:
    n += 1
    with open(os.environ["LOG"], "a") as f:
        f.write(f"{tree} {n}\\n")
    # a rises and b falls from segment to segment: the median of the per-segment ratios
    # (1.083) differs from the ratio of the medians (1.0), so a mispairing shows
    print(json.dumps({"rate": 10.0 * (n if tree == "a" else 5 - n)}), flush=True)
"""


def _trees(tmp_path: Path, *names: str) -> list[Path]:
    out = []
    for name in names:
        (tmp_path / name).mkdir()
        out.append(tmp_path / name)
    return out


def test_segments_alternate_order_and_ratios_pair_them(tmp_path, monkeypatch):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    log = tmp_path / "log"
    monkeypatch.setenv("LOG", str(log))
    rates = lockstep(script, _trees(tmp_path, "a", "b"), [], rounds=4)
    assert log.read_text().split("\n")[:-1] == [
        "a 1", "b 1", "b 2", "a 2", "a 3", "b 3", "b 4", "a 4",
    ]  # fmt: skip
    assert rates == [[10.0, 40.0], [20.0, 30.0], [30.0, 20.0], [40.0, 10.0]]
    # per-segment ratios 4, 1.5, 0.667, 0.25: median (1.5 + 0.667) / 2
    assert ratio_cell(rates, 1) == "x1.083 (0.250-4.000)"


def test_a_failing_worker_is_named_with_its_error(tmp_path):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    with pytest.raises(SystemExit, match=r"broken: the worker failed:\nno such scene: broken"):
        lockstep(script, _trees(tmp_path, "broken"), [], rounds=1)


ARGV_WORKER = """
import json, os, sys
with open(os.environ["LOG"], "a") as f:
    f.write(" ".join(sys.argv[3:]) + "\\n")
print(json.dumps({"ready": True}), flush=True)
for line in sys.stdin:
    print(json.dumps({"rate": 1.0}), flush=True)
"""


def test_one_tree_in_two_layouts_gets_each_workers_own_arguments(tmp_path, monkeypatch):
    """Reference: lockstep's docstring (extra[k] follows argv, for worker k only): one tree
    listed twice, as ``ab_trees.py A@fused:1 A@parallel:2`` does, runs two workers."""
    script = tmp_path / "worker.py"
    script.write_text(ARGV_WORKER)
    log = tmp_path / "log"
    monkeypatch.setenv("LOG", str(log))
    (a,) = _trees(tmp_path, "a")
    extra = [["--mode=fused", "--threads=1"], ["--mode=parallel", "--threads=2"]]
    rates = lockstep(script, [a, a], ["--kind=bed10"], rounds=1, extra=extra)
    assert rates == [[1.0, 1.0]]
    assert sorted(log.read_text().splitlines()) == [
        "--kind=bed10 --mode=fused --threads=1",
        "--kind=bed10 --mode=parallel --threads=2",
    ]
