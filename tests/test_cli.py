"""The octo-arm command line: runs, writes its files, and fails cleanly on bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from octo_casadi.cli import main
from octo_casadi.trajectory import Trajectory


def test_simulate_writes_trajectory_and_figure(tmp_path, capsys) -> None:
    out, fig = tmp_path / "run.npz", tmp_path / "run.png"
    status = main(
        ["simulate", "--segments", "6", "--duration", "0.4", "--ac-t", "0.3", "--out", str(out), "--plot", str(fig)]
    )
    text = capsys.readouterr().out
    assert status == 0
    assert "max area drift" in text and "straight at" in text and "steps" in text
    traj = Trajectory.load(out)
    assert traj.ventral.shape == (41, 7, 2)
    assert traj.metadata["params"]["geometry"]["n_segments"] == 6
    assert traj.metadata["activation"]["wave"]["ac_t"] == 0.3
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_flags_override_config(tmp_path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        "[geometry]\nn_segments = 5\n[solver]\nsolver = 'cvodes'\nduration = 0.2\n[activation]\nac_a = 0.3\n"
    )
    out = tmp_path / "r.npz"
    assert main(["simulate", "--config", str(cfg), "--segments", "4", "--muscle", "linear", "--out", str(out)]) == 0
    meta = Trajectory.load(out).metadata
    assert meta["params"]["geometry"]["n_segments"] == 4
    assert meta["params"]["muscle"]["model"] == "linear"
    assert meta["solver"]["solver"] == "cvodes"
    assert meta["activation"]["wave"]["ac_a"] == 0.3


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["simulate", "--segments", "1"], "n_segments = 1"),
        (["simulate", "--ac-a", "1.2"], "ac_a = 1.2"),
        (["simulate", "--ac-t", "-1"], "ac_t = -1"),
        (["simulate", "--rtol", "0"], "rtol = 0"),
        (["simulate", "--duration", "0"], "duration = 0"),
        (["simulate", "--muscle", "hill"], "invalid choice"),
        (["simulate", "--segments", "many"], "invalid int value"),
        (["simulate", "--config", "/nonexistent/x.toml"], "does not exist"),
        (["simulate", "--snapshots", "0"], "--snapshots = 0"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, expected, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        status = main(args)
        raise SystemExit(status)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert expected in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_solver_failure_exits_1_and_keeps_partial_run(tmp_path, capsys) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry]\nn_segments = 4\n[solver]\nmax_num_steps = 40\nduration = 0.5\n")
    out = tmp_path / "partial.npz"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "failed" in err and "Try" in err
    traj = Trajectory.load(out)
    assert traj.status == "failed" and traj.t[-1] < 0.5 and np.all(np.isfinite(traj.ventral))


def test_console_script_runs_without_traceback(tmp_path) -> None:
    """The installed entry point behaves like main() (exit status, no traceback)."""
    proc = subprocess.run(
        [sys.executable, "-m", "octo_casadi.cli", "simulate", "--segments", "0"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "n_segments" in proc.stderr and "Traceback" not in proc.stderr


def test_curves_figure(tmp_path) -> None:
    out = tmp_path / "fig4.png"
    assert main(["curves", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
