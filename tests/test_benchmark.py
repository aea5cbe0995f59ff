"""scripts/benchmark.py (its package scripts/performance/): the separately run measurements land in the JSON
beside the others."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
sys.path.insert(0, str(SCRIPTS))
from performance import common, hand_written, paper_method, process, targets  # noqa: E402
from performance.markdown import markdown  # noqa: E402


def test_baseline_segments_adds_rk23_and_ours_that_agree_with_the_reference(tmp_path):
    """The RK23 baseline (NumPy model) and the default simulator (CasADi model) are two independent
    implementations: both must land near the tight reference, and the JSON keeps its other cases."""
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"cases": {"standard_reach": {"kept": 1}}}))
    paper_method.baseline_segments(path, repeats=1, cases=[("linear", 4), ("nonlinear", 4)], duration=0.2)
    data = json.loads(path.read_text())
    assert data["cases"]["standard_reach"] == {"kept": 1}
    runs = data["cases"]["baseline_segments"]["runs"]
    assert list(runs) == ["linear/4", "nonlinear/4"]
    for run in runs.values():
        assert run["rk23"]["rhs_evaluations"] > 100
        assert run["rk23"]["error_over_L"] < 1e-5
        assert run["ours"]["error_over_L"] < 2e-5
        assert run["ours"]["steps"] > 10
    lines = paper_method.baseline_segments_section(data)
    rows = [line for line in lines if line.startswith("| linear | 4 |") or line.startswith("| nonlinear | 4 |")]
    assert len(rows) == 2
    assert paper_method.baseline_segments_section({"cases": {}}) == []


def test_every_write_of_a_new_run_carries_the_cases_measured_apart(tmp_path):
    """An interrupted full run must not lose --instructions or --baseline-segments: the recorder writes
    them with its first case already."""
    path = tmp_path / "bench.json"
    kept = {"instructions": {"runs": [1]}, "baseline_segments": {"runs": {"linear/4": {}}}}
    common.Recorder(path, kept).put("standard_reach", "nonlinear/idas/vm", {"wall_time_s": 1.0})
    cases = json.loads(path.read_text())["cases"]
    assert cases["instructions"] == kept["instructions"]
    assert cases["baseline_segments"] == kept["baseline_segments"]
    assert set(cases) == {"instructions", "baseline_segments", "standard_reach"}


def _process(overhead: float, cold: float, vm: float, efficiency: float) -> dict:
    run = {
        "cached": {"whole_s": 0.4 + overhead, "integration_s": 0.4, "overhead_s": overhead},
        "vm_whole_s": vm,
        "cold": {"whole_s": cold, "ran_on": "vm", "library_ready_after_s": 20.0},
        "eager_compiled_cold_s": 25.0,
    }
    sweep = {"points": 64, "cores": 2, "segments": 20, "efficiency": efficiency, "runs_per_s": 1, "ideal_runs_per_s": 1}
    imp = {"ratio": 2.0, "octo_casadi_s": 0.4, "casadi_s": 0.2}
    return {"import": imp, "simulate/20": run, "sweep": sweep}


def test_process_targets_are_computed_from_the_measurements():
    met = process.process_targets(_process(overhead=0.5, cold=4.0, vm=3.5, efficiency=0.8))
    assert len(met) == 4 and all(row.endswith("| yes |") for row in met)
    missed = process.process_targets(_process(overhead=1.5, cold=5.9, vm=3.0, efficiency=0.5))
    verdicts = [row.rsplit("|", 2)[1].strip() for row in missed]
    # import still met; the overhead, the cold run (under 6 s but more than the VM + 2 s) and the sweep are not
    assert verdicts == ["yes", "no", "no", "no"]
    assert process.process_targets({}) == []


def test_restated_targets_on_the_saved_benchmark():
    """The decision's rows (per-step cost per doubling, 300x at every resolution, 500x at equal accuracy
    without the 0.25 s figure) come from the saved measurements, with met computed."""
    data = json.loads((SCRIPTS.parent / "docs" / "benchmark.json").read_text())
    rows = targets.targets(data)
    text = "\n".join(rows)
    assert "< 0.25 s" not in text.replace("withdrawn", "")
    per_step = next(r for r in rows if r.startswith("| cost per step <= 2.2 x per doubling"))
    seg = data["cases"]["segments"]
    ratio = (seg["40"]["nonlinear"]["wall_time_s"] / seg["40"]["nonlinear"]["steps"]) / (
        seg["20"]["nonlinear"]["wall_time_s"] / seg["20"]["nonlinear"]["steps"]
    )
    assert f"20->40: {ratio:.2f}x" in per_step
    every = next(r for r in rows if r.startswith("| >= 300x faster than RK23 at every resolution"))
    runs = data["cases"]["baseline_segments"]["runs"]
    low = min(r["rk23"]["wall_time_s"] / r["ours"]["wall_time_s"] for r in runs.values() if r["model"] == "nonlinear")
    assert every.endswith("| yes |") == (low >= 300) and f"{low:.0f}-" in every


def test_the_document_is_what_the_benchmark_writes_from_its_json():
    """docs/performance.md is generated from docs/benchmark.json (and the hand-written animate section, whose
    numbers the JSON does not hold): it must not drift from them."""
    docs = SCRIPTS.parent / "docs"
    written = markdown(json.loads((docs / "benchmark.json").read_text()), "`docs/benchmark.json`")
    assert written + hand_written.kept_section(docs / "performance.md") == (docs / "performance.md").read_text()


def test_rewriting_the_document_keeps_the_animate_section(tmp_path):
    """``--render`` replaces every generated section and keeps the one measured by benchmark_animate.py."""
    doc = tmp_path / "performance.md"
    hand = "\n## `octo-arm animate` (measured 2026-12-17)\n\n| renderer | wall [s] |\n| before | 53.60 |\n"
    doc.write_text("# Performance\n\nstale numbers\n" + hand)
    saved = SCRIPTS.parent / "docs" / "benchmark.json"
    cmd = [sys.executable, str(SCRIPTS / "benchmark.py"), "--render", str(saved), "--markdown", str(doc)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    text = doc.read_text()
    assert "stale numbers" not in text and text.startswith("# Performance\n\nGenerated by")
    assert text.endswith(hand) and text.count("## `octo-arm animate`") == 1
    assert hand_written.kept_section(tmp_path / "missing.md") == ""
