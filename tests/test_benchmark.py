"""scripts/benchmark.py: the separately run measurements land in the JSON beside the others."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
sys.path.insert(0, str(SCRIPTS))
benchmark = importlib.import_module("benchmark")


def test_baseline_segments_adds_rk23_and_ours_that_agree_with_the_reference(tmp_path):
    """The RK23 baseline (NumPy model) and the default simulator (CasADi model) are two independent
    implementations: both must land near the tight reference, and the JSON keeps its other cases."""
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"cases": {"standard_reach": {"kept": 1}}}))
    benchmark.baseline_segments(path, repeats=1, cases=[("linear", 4), ("nonlinear", 4)], duration=0.2)
    data = json.loads(path.read_text())
    assert data["cases"]["standard_reach"] == {"kept": 1}
    runs = data["cases"]["baseline_segments"]["runs"]
    assert list(runs) == ["linear/4", "nonlinear/4"]
    for run in runs.values():
        assert run["rk23"]["rhs_evaluations"] > 100
        assert run["rk23"]["error_over_L"] < 1e-5
        assert run["ours"]["error_over_L"] < 2e-5
        assert run["ours"]["steps"] > 10
    lines = benchmark.baseline_segments_section(data)
    rows = [line for line in lines if line.startswith("| linear | 4 |") or line.startswith("| nonlinear | 4 |")]
    assert len(rows) == 2
    assert benchmark.baseline_segments_section({"cases": {}}) == []


def test_every_write_of_a_new_run_carries_the_cases_measured_apart(tmp_path):
    """An interrupted full run must not lose --instructions or --baseline-segments: the recorder writes
    them with its first case already."""
    path = tmp_path / "bench.json"
    kept = {"instructions": {"runs": [1]}, "baseline_segments": {"runs": {"linear/4": {}}}}
    benchmark.Recorder(path, kept).put("standard_reach", "nonlinear/idas/vm", {"wall_time_s": 1.0})
    cases = json.loads(path.read_text())["cases"]
    assert cases["instructions"] == kept["instructions"]
    assert cases["baseline_segments"] == kept["baseline_segments"]
    assert set(cases) == {"instructions", "baseline_segments", "standard_reach"}
