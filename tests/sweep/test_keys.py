"""Run keys hash a point's whole configuration; older directories' keys are taken over
(octo_casadi.sweep.keys)."""

from __future__ import annotations

import json

from octo_casadi.config import RunConfig
from octo_casadi.sweep import (
    SweepPoint,
    SweepSpec,
    apply_overrides,
    keys,
    run_sweep,
)
from tests.sweep.helpers import BASE, POINTS, spec


def test_duplicate_points_run_once(tmp_path) -> None:
    p = SweepPoint.from_dict({"activation.ac_a": 0.5})
    result = run_sweep(spec(tmp_path, points=(p, p)), workers=1, progress=False)
    assert len(result.rows) == 1


def test_a_run_of_another_base_is_never_taken_as_this_points(tmp_path) -> None:
    """Were two sweeps with different bases both to get past the directory's check (a lost race),
    the second must still not take the first's run for its point: keys hash the whole configuration."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    drag_free = RunConfig(arm=BASE.arm.replace(drag=BASE.arm.drag.replace(c_tan=0.0, c_per=0.0)), solver=BASE.solver)
    assert point[0].key_for(drag_free) != point[0].key_for(BASE)
    manifest = tmp_path / "out" / "sweep.json"
    held = json.loads(manifest.read_text())
    held["base"]["drag"].update(c_tan=0.0, c_per=0.0)  # as if the drag-free sweep had claimed the directory
    manifest.write_text(json.dumps(held))
    second = run_sweep(SweepSpec(drag_free, point, tmp_path / "out", True), workers=1, progress=False)
    assert second.computed == [point[0].key_for(drag_free)]
    assert second.rows[0]["final_length"] != first.rows[0]["final_length"]


def test_a_directory_of_override_keys_resumes_under_the_whole_configurations_keys(tmp_path) -> None:
    """A sweep directory written when keys hashed the overrides only: its runs are taken over."""
    first = run_sweep(spec(tmp_path), workers=1, progress=False)
    directory = tmp_path / "out"
    manifest = json.loads((directory / "sweep.json").read_text())
    del manifest["keys"]
    (directory / "sweep.json").write_text(json.dumps(manifest))
    for p in POINTS:  # as the earlier octo_casadi named them
        old = keys.legacy_key(p)
        record = json.loads((directory / "runs" / f"{p.key_for(BASE)}.json").read_text())
        del record["config"], record["npz_bytes"]
        record["row"]["key"] = old
        (directory / "runs" / f"{old}.json").write_text(json.dumps(record))
        (directory / "runs" / f"{p.key_for(BASE)}.json").unlink()
        (directory / "runs" / f"{p.key_for(BASE)}.npz").rename(directory / "runs" / f"{old}.npz")
    again = run_sweep(spec(tmp_path), workers=1, progress=False)
    assert again.computed == [] and again.rows == first.rows
    assert sorted(p.stem for p in (directory / "runs").glob("[!.]*.json")) == sorted(p.key_for(BASE) for p in POINTS)


def test_equal_points_written_differently_are_one_point(tmp_path, capsys) -> None:
    """``1`` and ``1.0`` are the same travelling time: one run, and every rerun says "1 of 1 points"."""
    from octo_casadi.cli import main

    cfg = tmp_path / "eq.toml"
    cfg.write_text(
        '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.2\nbackend = "vm"\n'
        '[grid]\n"activation.ac_t" = [1, 1.0]\n[[points]]\n"activation.ac_t" = 1\n[output]\ndir = "out"\n'
    )
    for computed, found in ((1, 0), (0, 1)):
        assert main(["sweep", "--config", str(cfg), "--workers", "1", "--no-progress"]) == 0
        assert f"1 of 1 points done ({computed} computed now, {found} found on disk)" in capsys.readouterr().out


def test_a_directory_whose_keys_hashed_the_backend_resumes_on_another_backend(tmp_path) -> None:
    """Sweep directories written when the backend was part of a run's key and of the base (sweep.json)
    resume without recomputing, on any backend, and their runs take today's keys."""
    first = run_sweep(spec(tmp_path), workers=1, progress=False)
    directory = tmp_path / "out"
    manifest = json.loads((directory / "sweep.json").read_text())
    manifest["keys"] = "resolved configuration"  # as the earlier octo_casadi wrote it
    manifest["base"]["solver"]["backend"] = "vm"
    (directory / "sweep.json").write_text(json.dumps(manifest))
    for p in POINTS:
        cfg = apply_overrides(BASE, p.as_dict())
        full = keys.config_to_dict(cfg)
        old = keys.key_of(full)
        new = p.key_for(BASE)
        assert old != new
        record = json.loads((directory / "runs" / f"{new}.json").read_text())
        record["config"] = json.loads(json.dumps(full, default=str))
        del record["worker"]
        record["row"]["key"] = old
        (directory / "runs" / f"{old}.json").write_text(json.dumps(record))
        (directory / "runs" / f"{new}.json").unlink()
        (directory / "runs" / f"{new}.npz").rename(directory / "runs" / f"{old}.npz")
    again = run_sweep(spec(tmp_path, backend="auto"), workers=1, progress=False)
    assert again.computed == [] and again.rows == first.rows
    assert sorted(p.stem for p in (directory / "runs").glob("[!.]*.json")) == sorted(p.key_for(BASE) for p in POINTS)
