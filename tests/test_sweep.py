"""Sweeps: parallel runs agree with serial ones, resume without recomputing, survive a kill."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from octo_casadi import sweep as sweep_module
from octo_casadi.config import ConfigError, RunConfig
from octo_casadi.parameters import GeometryParameters, ParameterError, SolverOptions
from octo_casadi.sweep import SweepPoint, SweepSpec, apply_overrides, grid_points, load_sweep, rows_as_array, run_sweep
from octo_casadi.trajectory import Trajectory

BASE = RunConfig(
    arm=RunConfig().arm.replace(geometry=GeometryParameters(n_segments=4)),
    solver=SolverOptions(duration=0.3, output_step=0.02),
)
POINTS = tuple(grid_points({"activation.ac_a": [0.3, 0.9], "activation.ac_t": [0.2, 0.25]}))


def spec(tmp_path: Path, points=POINTS, save=True, backend="vm") -> SweepSpec:
    """The CI-sized sweep, on the virtual machine unless told (results that compare to 1e-12 need one backend)."""
    return SweepSpec(BASE, points, tmp_path / "out", save, backend)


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
    victim = POINTS[2].key_for(BASE)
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
    deadline = time.time() + 300  # generous: the suite must hold with every core busy
    while time.time() < deadline and len(list(runs.glob("[!.]*.json"))) < 2 and proc.poll() is None:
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
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err.decode()[-2000:]
    assert time.time() - sent < 30, "the interrupted sweep should stop within seconds (also with every core busy)"
    assert b"Traceback" not in err and b"leaked semaphore" not in err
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
        (  # a grid too large to run: refused with its size before its points are built
            '[grid]\n"activation.ac_t" = [' + ", ".join(["0.5"] * 10000) + ']\n"activation.ac_a" = ['
            + ", ".join(["0.5"] * 10000) + "]\n",
            r"has 100,000,000 points \(\[grid\] 10000 x 10000 and 0 \[\[points\]\]\); a sweep takes at most 100,000",
        ),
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


# ------------------------------------------------ one sweep per directory, keys of the whole configuration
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


_AT_THE_SIGNALS = """
import sys, time
from pathlib import Path
from octo_casadi.cli import main
here, name, config = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
for attempt in range(int(sys.argv[4])):
    (here / f"ready{attempt}-{name}").touch()
    while not (here / f"go{attempt}").exists():
        time.sleep(0.0005)
    out = str(here / f"out{attempt}")
    status = main(["sweep", "--config", config, "--out", out, "--workers", "1", "--no-progress"])
    print(f"attempt {attempt} status {status}", flush=True)
"""
"""Imports octo_casadi once, then for each attempt: says it is ready, waits for the signal, runs a sweep."""


def test_two_sweeps_with_different_bases_started_together_cannot_both_be_accepted(tmp_path) -> None:
    """Two processes start sweeps of different bases on one directory at the same instant (twice
    over): one runs, the other is refused with status 2, and the directory holds the accepted
    sweep's run only."""
    attempts = 2
    procs = {}
    for name, drag in (("drag", ""), ("free", "[base.drag]\nc_tan = 0.0\nc_per = 0.0\n")):
        cfg = tmp_path / f"{name}.toml"
        cfg.write_text(
            '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.1\nbackend = "vm"\n'
            + drag
            + '[grid]\n"activation.ac_a" = [0.5]\n'
        )
        cmd = [sys.executable, "-c", _AT_THE_SIGNALS, str(tmp_path), name, str(cfg), str(attempts)]
        procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for attempt in range(attempts):
        ready = [tmp_path / f"ready{attempt}-{name}" for name in procs]
        deadline = time.time() + 300
        while time.time() < deadline and not all(r.exists() for r in ready):
            assert all(p.poll() is None for p in procs.values()), [p.communicate() for p in procs.values()]
            time.sleep(0.005)
        (tmp_path / f"go{attempt}").touch()
    outputs = {name: p.communicate(timeout=300) for name, p in procs.items()}
    for attempt in range(attempts):
        status = {n: int(re.search(rf"attempt {attempt} status (\d+)", o).group(1)) for n, (o, _) in outputs.items()}
        assert sorted(status.values()) == [0, 2], outputs
        (accepted,) = [n for n, s in status.items() if s == 0]
        runs = list((tmp_path / f"out{attempt}" / "runs").glob("[!.]*.json"))
        assert len(runs) == 1
        c_tan = json.loads(runs[0].read_text())["config"]["drag"]["c_tan"]
        assert (c_tan == 0.0) == (accepted == "free")
    refusals = "".join(err for _, err in outputs.values())
    assert refusals.count("in use by another sweep") + refusals.count("another base configuration") == attempts


def test_a_directory_in_use_by_a_running_sweep_is_refused_and_resumes_afterwards(tmp_path) -> None:
    """While a sweep runs (another process), a second one on its directory, even with the same base,
    is refused at once; once the first has finished, the second resumes without recomputing."""
    cfg = tmp_path / "busy.toml"
    cfg.write_text(
        '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.3\nbackend = "vm"\n'
        '[grid]\n"activation.ac_t" = [0.20, 0.21, 0.22, 0.23, 0.24, 0.25]\n[output]\ndir = "out"\n'
    )
    proc, runs = _start_sweep(cfg, 1, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        if proc.poll() is None:
            with pytest.raises(ConfigError, match="is in use by another sweep"):
                run_sweep(load_sweep(cfg), workers=1, progress=False)
    finally:
        _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    again = run_sweep(load_sweep(cfg), workers=1, progress=False)
    assert again.computed == [] and len(again.rows) == 6


def test_a_directory_of_override_keys_resumes_under_the_whole_configurations_keys(tmp_path) -> None:
    """A sweep directory written when keys hashed the overrides only: its runs are taken over."""
    first = run_sweep(spec(tmp_path), workers=1, progress=False)
    directory = tmp_path / "out"
    manifest = json.loads((directory / "sweep.json").read_text())
    del manifest["keys"]
    (directory / "sweep.json").write_text(json.dumps(manifest))
    for p in POINTS:  # as the earlier octo_casadi named them
        old = sweep_module._legacy_key(p)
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


def _pool_workers(driver: int) -> list[int]:
    """Process ids of the spawn workers of ``driver`` (its children that run multiprocessing's spawn_main)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == driver and b"spawn_main" in cmdline:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the pool's workers through /proc")
def test_a_killed_pool_worker_fails_its_point_the_sweep_goes_on_and_the_rerun_computes_it(tmp_path) -> None:
    """SIGKILL of a pool worker (as the out-of-memory killer sends it) mid-sweep: no hang; the points
    it (and its fellow) were running are 'crashed' with the reason, the rest are computed, status 1;
    the next run computes just the crashed ones and exits 0."""
    cfg = tmp_path / "oom.toml"
    cfg.write_text(
        '[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.5\nbackend = "vm"\n'
        '[grid]\n"activation.ac_t" = [0.30, 0.32, 0.34, 0.36, 0.38, 0.40]\n[output]\ndir = "out"\n'
    )
    proc, runs = _start_sweep(cfg, 2, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(workers := _pool_workers(proc.pid)) < 2 and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before a worker could be killed"
    os.kill(workers[0], signal.SIGKILL)
    out, err = proc.communicate(timeout=300)  # a lost task awaited for ever would time out here
    assert proc.returncode == 1, err[-2000:]
    assert "Traceback" not in err and "worker process pool broke" in err
    assert "leaked semaphore" not in err  # the pools are shut down, also the broken one
    rows = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    crashed = [r for r in rows if r["status"] == "crashed"]
    assert len(rows) == 6 and 1 <= len(crashed) <= 2
    assert all("out-of-memory killer" in r["message"] for r in crashed)
    assert {r["status"] for r in rows} == {"success", "crashed"}
    again = run_sweep(load_sweep(cfg), workers=1, progress=False)
    assert sorted(again.computed) == sorted(r["key"] for r in crashed)
    assert [r["status"] for r in again.rows] == ["success"] * 6



# ---------------------------------------------------------------- damaged sweep state
def _cut(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:200])


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda r: r.write_text("[1, 2]"), id="record-a-list"),
        pytest.param(lambda r: r.write_text('"row"'), id="record-a-string"),
        pytest.param(lambda r: r.write_text('{"row": [1]}'), id="row-a-list"),
        pytest.param(lambda r: r.write_text('{"row": '), id="record-truncated"),
        pytest.param(lambda r: _cut(r.with_suffix(".npz")), id="npz-cut"),
        pytest.param(lambda r: r.with_suffix(".npz").unlink(), id="npz-missing"),
    ],
)
def test_a_damaged_run_is_computed_again_not_trusted(tmp_path, damage) -> None:
    """A record of the wrong JSON type, or a truncated trajectory, is not a finished point: the next
    sweep computes it again (and only it) and the summary is whole."""
    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}), SweepPoint.from_dict({"activation.ac_a": 0.6}))
    first = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    record = tmp_path / "out" / "runs" / f"{point[0].key_for(BASE)}.json"
    damage(record)
    again = run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    assert again.computed == [point[0].key_for(BASE)]
    timeless = [[{k: v for k, v in r.items() if k != "wall_time"} for r in rs] for rs in (first.rows, again.rows)]
    assert timeless[0] == timeless[1]
    Trajectory.load(record.with_suffix(".npz"))


@pytest.mark.parametrize(
    ("manifest", "match"),
    [
        ("[1, 2]", r"not a sweep manifest \(a JSON object with a 'base' table; found list\)"),
        ('{"base": 3}', r"not a sweep manifest .*found int"),
        ('"base"', r"not a sweep manifest .*found str"),
        ('{"base": ', r"not a sweep manifest"),
    ],
)
def test_a_damaged_manifest_is_refused_and_the_runs_kept(tmp_path, manifest, match, capsys) -> None:
    """sweep.json of the wrong JSON type: one line naming it (status 2 from the command), runs untouched."""
    from octo_casadi.cli import main

    point = (SweepPoint.from_dict({"activation.ac_a": 0.5}),)
    run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    (tmp_path / "out" / "sweep.json").write_text(manifest)
    kept = sorted(p.name for p in (tmp_path / "out" / "runs").iterdir())
    with pytest.raises(ConfigError, match=match):
        run_sweep(spec(tmp_path, points=point), workers=1, progress=False)
    cfg = tmp_path / "s.toml"
    cfg.write_text('[base.geometry]\nn_segments = 4\n[grid]\n"activation.ac_a" = [0.5]\n')
    assert main(["sweep", "--config", str(cfg), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "sweep.json" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert sorted(p.name for p in (tmp_path / "out" / "runs").iterdir()) == kept


def test_sweeps_run_on_auto_by_default_and_the_backend_is_not_a_point_parameter(tmp_path, monkeypatch) -> None:
    """A sweep's default backend is 'auto' (compiled when cached), whatever the API's default of the
    base; a sweep file's [base.solver] backend chooses it; a point cannot vary it."""
    assert SweepSpec(BASE, POINTS, tmp_path / "out").backend == "auto"
    path = tmp_path / "s.toml"
    path.write_text('[base.geometry]\nn_segments = 4\n[grid]\n"activation.ac_t" = [0.5, 0.6]\n')
    assert load_sweep(path).backend == "auto"
    path.write_text('[base.solver]\nbackend = "vm"\n[grid]\n"activation.ac_t" = [0.5, 0.6]\n')
    assert load_sweep(path).backend == "vm"
    with pytest.raises(ConfigError, match="solver.backend"):
        apply_overrides(BASE, {"solver.backend": "compiled"})
    with pytest.raises(ParameterError, match="backend = 'fast'"):
        SweepSpec(BASE, POINTS, tmp_path / "out", backend="fast")
    from octo_casadi import codegen

    monkeypatch.setattr(codegen, "find_compiler", lambda: None)  # 'auto' then runs on the VM, builds nothing
    monkeypatch.setattr(sweep_module, "_SIMULATORS", {})
    run_sweep(SweepSpec(BASE, POINTS[:1], tmp_path / "out", False), workers=1, progress=False)
    [(_, _, solver)] = sweep_module._SIMULATORS
    assert solver.backend == "auto" and BASE.solver.backend == "vm"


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
        full = sweep_module._config_to_dict(cfg)
        old = sweep_module._key_of(full)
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


@pytest.mark.skipif(__import__("octo_casadi.codegen").codegen.find_compiler() is None, reason="needs a C compiler")
def test_an_auto_sweep_moves_to_the_compiled_model_once_its_library_is_ready(tmp_path, monkeypatch) -> None:
    """On a cold cache the first points run on the virtual machine; once the library is in the cache
    (here compiled between two points, in place of the background build) the worker's next point
    runs compiled, after one more simulator build."""
    from octo_casadi import codegen

    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(codegen, "build_in_background", lambda *a, **k: None)
    monkeypatch.setattr(sweep_module, "_SIMULATORS", {})
    monkeypatch.setattr(sweep_module, "SIMULATORS_BUILT", 0)
    monkeypatch.setattr(sweep_module, "RECHECK_CACHE_S", 0.0)
    ready = sweep_module._library_ready

    def compile_then_look(fn) -> bool:
        codegen.compile_function(fn, progress=False)
        return ready(fn)

    monkeypatch.setattr(sweep_module, "_library_ready", compile_then_look)
    points = tuple(SweepPoint.from_dict({"activation.ac_a": a}) for a in (0.3, 0.5, 0.7))
    run_sweep(SweepSpec(BASE, points, tmp_path / "out", False), workers=1, progress=False)
    runs = (tmp_path / "out" / "runs").glob("*.json")
    records = {r["row"]["activation.ac_a"]: r["worker"] for r in map(_read_json, runs)}
    assert [records[a]["backend"] for a in (0.3, 0.5, 0.7)] == ["vm", "compiled", "compiled"]
    assert [records[a]["simulators_built"] for a in (0.3, 0.5, 0.7)] == [1, 2, 2]


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text())
