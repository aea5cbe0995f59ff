"""The local process pool: Ctrl-C stops it promptly, a killed worker fails only its
points (octo_casadi.sweep.pool)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from octo_casadi.sweep import load_sweep, run_sweep
from tests.sweep.helpers import complete_points, resume_computes_only_the_rest, start_sweep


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
    proc, runs = start_sweep(cfg, 2, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    os.killpg(proc.pid, signal.SIGINT)
    sent = time.time()
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err.decode()[-2000:]
    assert time.time() - sent < 30, "the interrupted sweep should stop within seconds (also with every core busy)"
    assert b"Traceback" not in err and b"leaked semaphore" not in err
    finished = complete_points(runs)
    assert 2 <= len(finished) < 10, "the interrupt should land mid-sweep"
    summary = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert len(summary) - 1 == len(finished)  # the summary counts what is on disk
    resume_computes_only_the_rest(cfg, finished, 10)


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
    proc, runs = start_sweep(cfg, 2, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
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
