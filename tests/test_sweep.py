"""Sweeps: parallel runs agree with serial ones, resume without recomputing, survive a kill."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from octo_casadi.config import ConfigError, RunConfig
from octo_casadi.parameters import GeometryParameters, ParameterError, SolverOptions
from octo_casadi.sweep import SweepPoint, SweepSpec, apply_overrides, grid_points, load_sweep, rows_as_array, run_sweep
from octo_casadi.trajectory import Trajectory

BASE = RunConfig(
    arm=RunConfig().arm.replace(geometry=GeometryParameters(n_segments=4)),
    solver=SolverOptions(duration=0.3, output_step=0.02),
)
POINTS = tuple(grid_points({"activation.ac_a": [0.3, 0.9], "activation.ac_t": [0.2, 0.25]}))


def spec(tmp_path: Path, points=POINTS, save=True) -> SweepSpec:
    return SweepSpec(BASE, points, tmp_path / "out", save)


def test_overrides_are_validated() -> None:
    cfg = apply_overrides(BASE, {"drag.c_tan": 0.1, "muscle.linear.damping": 1.0, "solver.rtol": 1e-7})
    assert (cfg.arm.drag.c_tan, cfg.arm.muscle.linear.damping, cfg.solver.rtol) == (0.1, 1.0, 1e-7)
    with pytest.raises(ConfigError, match="drag.c_tn"):
        apply_overrides(BASE, {"drag.c_tn": 0.1})
    with pytest.raises(ConfigError, match="ac_a = 2"):
        apply_overrides(BASE, {"activation.ac_a": 2.0})


def test_serial_run_and_resume(tmp_path) -> None:
    """Finished points are found on disk and not recomputed; a removed one is recomputed alone."""
    first = run_sweep(spec(tmp_path), workers=1, progress=False)
    assert len(first.rows) == 4 and len(first.computed) == 4
    assert all(r["status"] == "success" for r in first.rows)
    # stronger activation straightens the arm no later than weaker activation (same ac_t)
    by = {(r["activation.ac_a"], r["activation.ac_t"]): r for r in first.rows}
    assert by[(0.9, 0.2)]["straightness_final"] >= by[(0.3, 0.2)]["straightness_final"] - 1e-3
    again = run_sweep(spec(tmp_path), workers=1, progress=False)
    assert again.computed == [] and again.rows == first.rows
    victim = POINTS[2].key
    (tmp_path / "out" / "runs" / f"{victim}.json").unlink()
    third = run_sweep(spec(tmp_path), workers=1, progress=False)
    assert third.computed == [victim]
    assert np.allclose(rows_as_array(third.rows, "final_length"), rows_as_array(first.rows, "final_length"))
    text = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert len(text) == 5 and text[0].startswith("key,activation.ac_a,activation.ac_t,status")


def test_process_pool_and_dask_agree_with_serial(tmp_path) -> None:
    """The same points give the same numbers on 2 processes and on a local Dask cluster."""
    distributed = pytest.importorskip("dask.distributed")
    serial = run_sweep(spec(tmp_path / "s", save=False), workers=1, progress=False)
    pooled = run_sweep(spec(tmp_path / "p", save=False), workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        with distributed.Client(cl) as client:
            dasked = run_sweep(spec(tmp_path / "d", save=False), client=client, progress=False)
    for other in (pooled, dasked):
        assert [r["key"] for r in other.rows] == [r["key"] for r in serial.rows]
        for name in ("final_length", "straightness_final", "max_area_drift"):
            np.testing.assert_allclose(rows_as_array(other.rows, name), rows_as_array(serial.rows, name), rtol=1e-12)


def test_sweep_file(tmp_path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        '[base.geometry]\nn_segments = 4\n[grid]\n"activation.ac_t" = [0.5, 0.6]\n'
        '[[points]]\n"drag.c_per" = 0.0\n[output]\ndir = "res"\n'
    )
    s = load_sweep(path)
    assert s.base.arm.geometry.n_segments == 4
    assert len(s.points) == 3 and s.output_dir == tmp_path / "res"
    path.write_text('[grid]\n"activation.ac_x" = [1]\n')
    with pytest.raises(ConfigError, match="activation.ac_x"):
        load_sweep(path)
    path.write_text('[grid]\n"activation.ac_t" = 0.5\n')
    with pytest.raises(ConfigError, match="non-empty list"):
        load_sweep(path)
    # a sweep runs simulations: optimizer settings would be silently ignored, so they are refused
    path.write_text('[grid]\n"optimize.threshold" = [0.9]\n')
    with pytest.raises(ConfigError, match="optimize.threshold.*does not use"):
        load_sweep(path)
    path.write_text("[base.optimize]\nthreshold = 0.9\n")
    with pytest.raises(ConfigError, match="base.optimize"):
        load_sweep(path)


def test_killed_sweep_resumes_without_loss(tmp_path) -> None:
    """A sweep killed mid-run leaves only complete files; the rerun computes just the rest."""
    cfg = tmp_path / "kill.toml"
    cfg.write_text(
        "[base.geometry]\nn_segments = 6\n[base.solver]\nduration = 0.5\n"
        '[grid]\n"activation.ac_t" = [0.30, 0.32, 0.34, 0.36, 0.38, 0.40, 0.42, 0.44]\n'
        '[output]\ndir = "out"\n'
    )
    proc, runs = _start_sweep(cfg, 1, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = _complete_points(runs)
    assert 2 <= len(finished) < 8, "the kill should land mid-sweep"
    _resume_computes_only_the_rest(cfg, finished, 8)


def _start_sweep(cfg: Path, workers: int, **popen) -> tuple[subprocess.Popen, Path]:
    """`octo-arm sweep` on ``cfg`` (output dir "out") in a subprocess, returned once 2 points are on disk."""
    runs = cfg.parent / "out" / "runs"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "octo_casadi.cli", "sweep", "--config", str(cfg), "--workers", str(workers)]
    proc = subprocess.Popen([*cmd, "--no-progress"], env=env, **popen)
    deadline = time.time() + 180
    while time.time() < deadline and len(list(runs.glob("[!.]*.json"))) < 2:
        time.sleep(0.05)
    return proc, runs


def _complete_points(runs: Path) -> set[str]:
    """Keys of the points on disk, each checked complete (a successful row and a loadable trajectory)."""
    for path in runs.glob("[!.]*.json"):
        assert json.loads(path.read_text())["row"]["status"] == "success"
        Trajectory.load(runs / f"{path.stem}.npz")
    return {p.stem for p in runs.glob("[!.]*.json")}


def _resume_computes_only_the_rest(cfg: Path, finished: set[str], total: int) -> None:
    result = run_sweep(load_sweep(cfg), workers=1, progress=False)
    assert set(result.computed).isdisjoint(finished)
    assert len(result.rows) == total and len(result.computed) == total - len(finished)


def test_duplicate_points_run_once(tmp_path) -> None:
    p = SweepPoint.from_dict({"activation.ac_a": 0.5})
    result = run_sweep(spec(tmp_path, points=(p, p)), workers=1, progress=False)
    assert len(result.rows) == 1


def test_ctrl_c_stops_a_parallel_sweep_promptly_and_it_resumes(tmp_path) -> None:
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) during a process-pool
    sweep: exit 130 within seconds, every finished point complete on disk and in the summary,
    and the rerun computes only the rest."""
    cfg = tmp_path / "int.toml"
    cfg.write_text(
        '[base.geometry]\nn_segments = 6\n[base.solver]\nduration = 1.0\nbackend = "vm"\n'
        '[grid]\n"activation.ac_t" = [0.30, 0.32, 0.34, 0.36, 0.38, 0.40, 0.42, 0.44, 0.46, 0.48]\n'
        '[output]\ndir = "out"\n'
    )
    proc, runs = _start_sweep(cfg, 2, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    os.killpg(proc.pid, signal.SIGINT)
    sent = time.time()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()[-2000:]
    assert time.time() - sent < 20, "the interrupted sweep should stop within seconds"
    assert b"Traceback" not in err
    finished = _complete_points(runs)
    assert 2 <= len(finished) < 10, "the interrupt should land mid-sweep"
    summary = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert len(summary) - 1 == len(finished)  # the summary counts what is on disk
    _resume_computes_only_the_rest(cfg, finished, 10)


def test_output_directory_of_another_base_is_refused_and_kept(tmp_path) -> None:
    """Keys hash only the overrides: a changed [base] must not pick up the old runs."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert first.computed
    other = RunConfig(arm=BASE.arm.replace(geometry=GeometryParameters(n_segments=5)), solver=BASE.solver)
    with pytest.raises(ConfigError, match="another base configuration.*geometry.n_segments"):
        run_sweep(SweepSpec(other, point, tmp_path / "out", True), workers=1, progress=False)
    again = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)  # the same base resumes
    assert not again.computed and again.rows == first.rows


@pytest.mark.parametrize(
    "text, match",
    [
        ('[points]\n"activation.ac_a" = 0.5\n', "array of tables"),
        ("[output]\ndir = 3\n", "dir = 3"),
        ('[output]\nsave_trajectories = "false"\n', "save_trajectories = 'false'"),
    ],
)
def test_malformed_sweep_files_name_the_entry(tmp_path, text, match) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_sweep(path)


@pytest.mark.parametrize("workers", [0, -2, 1.5, True])
def test_bad_worker_count_is_refused_by_name_before_anything_runs(tmp_path, workers) -> None:
    with pytest.raises(ParameterError, match=rf"workers = {workers!r} is out of range: use an integer >= 1"):
        run_sweep(spec(tmp_path), workers=workers, progress=False)
    assert not (tmp_path / "out").exists()  # refused before the directory is claimed


def test_unreachable_scheduler_is_an_input_error_naming_it(tmp_path) -> None:
    pytest.importorskip("dask.distributed")
    with pytest.raises(ConfigError, match="scheduler = 'notanaddress' cannot be reached"):
        run_sweep(spec(tmp_path), client="notanaddress", progress=False)


def test_unwritable_output_dir_of_a_sweep_file_is_named(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'[grid]\n"activation.ac_a" = [0.5]\n[output]\ndir = "{blocker / "out"}"\n')
    with pytest.raises(ParameterError, match=r"\[output\] dir = .* cannot be written"):
        load_sweep(cfg)


def test_manifest_without_a_later_parameter_resumes_only_at_its_earlier_value(tmp_path) -> None:
    """A sweep directory written before drag.radius existed ran with 'current', today's default: it
    resumes without recomputing. Without solver.state_order it ran in the model's order: refused."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert first.computed
    manifest = tmp_path / "out" / "sweep.json"
    held = json.loads(manifest.read_text())
    del held["base"]["drag"]["radius"]
    manifest.write_text(json.dumps(held))
    again = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert again.computed == [] and len(again.rows) == 1
    del held["base"]["solver"]["state_order"]
    manifest.write_text(json.dumps(held))
    with pytest.raises(ConfigError, match="another base configuration") as refused:
        run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert "solver.state_order" in str(refused.value) and "drag.radius" not in str(refused.value)


def test_cli_sweep_exits_1_when_a_point_fails_and_keeps_its_row(tmp_path, capsys) -> None:
    """`octo-arm sweep`: status 0 when every point succeeds, 1 when one failed; the failed point's
    row (status, the solver's message) is on disk and in the summary, and a rerun does not retry it
    (the same settings would fail the same way; docs/sweeps.md)."""
    from octo_casadi.cli import main

    cfg = tmp_path / "f.toml"
    cfg.write_text(
        '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.2\nbackend = "vm"\n'
        '[grid]\n"solver.max_num_steps" = [20, 100000]\n[output]\ndir = "out"\n'
    )
    args = ["sweep", "--config", str(cfg), "--workers", "1", "--no-progress"]
    assert main(args) == 1
    rows = {r["solver.max_num_steps"]: r for r in csv.DictReader((tmp_path / "out" / "summary.csv").open())}
    assert rows["20"]["status"] == "failed" and rows["20"]["message"]
    assert rows["100000"]["status"] == "success"
    assert "2 of 2 points done (2 computed now" in capsys.readouterr().out
    assert main(args) == 1
    assert "(0 computed now, 2 found on disk), 1 failed" in capsys.readouterr().out
    ok = tmp_path / "ok.toml"
    ok.write_text(cfg.read_text().replace("[20, 100000]", "[100000]").replace('"out"', '"out_ok"'))
    assert main(["sweep", "--config", str(ok), "--workers", "1", "--no-progress"]) == 0
