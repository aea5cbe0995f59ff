"""One point in a worker: the simulator it reuses, the move to the compiled model
(octo_casadi.sweep.worker)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from octo_casadi.sweep import SweepPoint, SweepSpec, run_sweep
from octo_casadi.sweep import worker as worker_module
from tests.sweep.helpers import BASE, spec


def test_a_pool_worker_builds_one_simulator_for_the_points_of_one_model(tmp_path) -> None:
    """Points that differ only in the command's values reuse their worker's simulator: each worker
    builds one, however many points it runs."""
    points = tuple(SweepPoint.from_dict({"activation.ac_a": a}) for a in np.linspace(0.3, 0.9, 6))
    run_sweep(spec(tmp_path, points=points, save=False), workers=2, progress=False)
    records = [json.loads(p.read_text()) for p in (tmp_path / "out" / "runs").glob("*.json")]
    assert len(records) == 6
    built = {r["worker"]["pid"]: r["worker"]["simulators_built"] for r in records}
    assert set(built.values()) == {1}, built
    assert sum(1 for r in records if r["worker"]["pid"] in built) == 6


@pytest.mark.skipif(__import__("octo_casadi.codegen").codegen.find_compiler() is None, reason="needs a C compiler")
def test_an_auto_sweep_moves_to_the_compiled_model_once_its_library_is_ready(tmp_path, monkeypatch) -> None:
    """On a cold cache the first points run on the virtual machine; once the library is in the cache
    (here compiled between two points, in place of the background build) the worker's next point
    runs compiled, after one more simulator build."""
    from octo_casadi import codegen
    from octo_casadi.codegen import backend

    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(backend, "build_in_background", lambda *a, **k: None)
    monkeypatch.setattr(worker_module, "_SIMULATORS", {})
    monkeypatch.setattr(worker_module, "SIMULATORS_BUILT", 0)
    monkeypatch.setattr(worker_module, "RECHECK_CACHE_S", 0.0)
    ready = worker_module._library_ready

    def compile_then_look(fn) -> bool:
        codegen.compile_function(fn, progress=False)
        return ready(fn)

    monkeypatch.setattr(worker_module, "_library_ready", compile_then_look)
    points = tuple(SweepPoint.from_dict({"activation.ac_a": a}) for a in (0.3, 0.5, 0.7))
    run_sweep(SweepSpec(BASE, points, tmp_path / "out", False), workers=1, progress=False)
    runs = (tmp_path / "out" / "runs").glob("*.json")
    records = {r["row"]["activation.ac_a"]: r["worker"] for r in map(_read_json, runs)}
    assert [records[a]["backend"] for a in (0.3, 0.5, 0.7)] == ["vm", "compiled", "compiled"]
    assert [records[a]["simulators_built"] for a in (0.3, 0.5, 0.7)] == [1, 2, 2]


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text())
