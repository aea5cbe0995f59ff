"""run_sweep: parallel runs agree with serial ones, resume without recomputing, survive a kill;
`octo-arm sweep` (octo_casadi.sweep.run)."""

from __future__ import annotations

import csv
import signal
import subprocess

import numpy as np
import pytest

from octo_casadi.config import ConfigError
from octo_casadi.parameters import ParameterError
from octo_casadi.sweep import rows_as_array, run_sweep
from tests.sweep.helpers import BASE, POINTS, complete_points, resume_computes_only_the_rest, spec, start_sweep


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


def test_killed_sweep_resumes_without_loss(tmp_path) -> None:
    """A sweep killed mid-run leaves only complete files; the rerun computes just the rest."""
    cfg = tmp_path / "kill.toml"
    cfg.write_text(
        "[base.geometry]\nn_segments = 6\n[base.solver]\nduration = 0.5\n"
        '[grid]\n"activation.ac_t" = [0.30, 0.32, 0.34, 0.36, 0.38, 0.40, 0.42, 0.44]\n'
        '[output]\ndir = "out"\n'
    )
    proc, runs = start_sweep(cfg, 1, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = complete_points(runs)
    assert 2 <= len(finished) < 8, "the kill should land mid-sweep"
    resume_computes_only_the_rest(cfg, finished, 8)


@pytest.mark.parametrize("workers", [0, -2, 1.5, True])
def test_bad_worker_count_is_refused_by_name_before_anything_runs(tmp_path, workers) -> None:
    with pytest.raises(ParameterError, match=rf"workers = {workers!r} is out of range: use an integer >= 1"):
        run_sweep(spec(tmp_path), workers=workers, progress=False)
    assert not (tmp_path / "out").exists()  # refused before the directory is claimed


def test_unreachable_scheduler_is_an_input_error_naming_it(tmp_path) -> None:
    pytest.importorskip("dask.distributed")
    with pytest.raises(ConfigError, match="scheduler = 'notanaddress' cannot be reached"):
        run_sweep(spec(tmp_path), client="notanaddress", progress=False)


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
