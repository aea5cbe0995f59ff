"""The CI-sized sweep the tests of octo_casadi.sweep share, and a sweep run as the command in a subprocess."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from octo_casadi.config import RunConfig
from octo_casadi.parameters import GeometryParameters, SolverOptions
from octo_casadi.sweep import SweepSpec, grid_points, load_sweep, run_sweep
from octo_casadi.trajectory import Trajectory

BASE = RunConfig(
    arm=RunConfig().arm.replace(geometry=GeometryParameters(n_segments=4)),
    solver=SolverOptions(duration=0.3, output_step=0.02),
)


POINTS = tuple(grid_points({"activation.ac_a": [0.3, 0.9], "activation.ac_t": [0.2, 0.25]}))


def spec(tmp_path: Path, points=POINTS, save=True, backend="vm") -> SweepSpec:
    """The CI-sized sweep, on the virtual machine unless told (results that compare to 1e-12 need one backend)."""
    return SweepSpec(BASE, points, tmp_path / "out", save, backend)


def start_sweep(cfg: Path, workers: int, **popen) -> tuple[subprocess.Popen, Path]:
    """`octo-arm sweep` on ``cfg`` (output dir "out") in a subprocess, returned once 2 points are on disk."""
    runs = cfg.parent / "out" / "runs"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "octo_casadi.cli", "sweep", "--config", str(cfg), "--workers", str(workers)]
    proc = subprocess.Popen([*cmd, "--no-progress"], env=env, **popen)
    deadline = time.time() + 300  # generous: the suite must hold with every core busy
    while time.time() < deadline and len(list(runs.glob("[!.]*.json"))) < 2 and proc.poll() is None:
        time.sleep(0.05)
    return proc, runs


def complete_points(runs: Path) -> set[str]:
    """Keys of the points on disk, each checked complete (a successful row and a loadable trajectory)."""
    for path in runs.glob("[!.]*.json"):
        assert json.loads(path.read_text())["row"]["status"] == "success"
        Trajectory.load(runs / f"{path.stem}.npz")
    return {p.stem for p in runs.glob("[!.]*.json")}


def resume_computes_only_the_rest(cfg: Path, finished: set[str], total: int) -> None:
    result = run_sweep(load_sweep(cfg), workers=1, progress=False)
    assert set(result.computed).isdisjoint(finished)
    assert len(result.rows) == total and len(result.computed) == total - len(finished)
