"""``octo-arm simulate`` (octo_casadi.cli.simulate): the run and its files, a solver failure, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from octo_casadi.cli import main
from octo_casadi.codegen import find_compiler
from octo_casadi.trajectory import Trajectory, TrajectoryFileError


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


@pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")
def test_a_cold_simulate_starts_its_background_build_after_the_run_not_beside_it(tmp_path, monkeypatch, capsys) -> None:
    """Backend 'auto' on an empty cache: the run is on the virtual machine, and the build of the
    library for later runs starts once it is done (so the two never compete for the cores)."""
    from octo_casadi.cli import simulate as command
    from octo_casadi.codegen import background

    monkeypatch.setenv("OCTO_CASADI_CACHE", str(tmp_path / "cache"))
    events: list[str] = []
    record = types.SimpleNamespace(**{**vars(subprocess), "Popen": lambda cmd, **kwargs: events.append("build")})
    monkeypatch.setattr(background, "subprocess", record)
    real = command.simulate
    monkeypatch.setattr(command, "simulate", lambda *a, **k: (real(*a, **k), events.append("run"))[0])
    assert main(["simulate", "--segments", "4", "--duration", "0.1", "--no-progress"]) == 0
    assert events == ["run", "build"]
    assert "virtual machine" in capsys.readouterr().err


def test_solver_failure_exits_1_and_keeps_partial_run(tmp_path, capsys) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry]\nn_segments = 4\n[solver]\nmax_num_steps = 40\nduration = 0.5\n")
    out = tmp_path / "partial.npz"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "failed" in err and "Try" in err
    traj = Trajectory.load(out)
    assert traj.status == "failed" and traj.t[-1] < 0.5 and np.all(np.isfinite(traj.ventral))


def test_a_step_that_does_not_divide_the_duration_is_reported(tmp_path, capsys) -> None:
    argv = ["simulate", "--segments", "4", "--duration", "0.01", "--output-step", "0.003", "--backend", "vm"]
    assert main(argv + ["--out", str(tmp_path / "r.npz")]) == 0
    assert "output step       0.0025 s (0.003 s does not divide the duration" in capsys.readouterr().out
    t = Trajectory.load(tmp_path / "r.npz").t
    assert np.allclose(np.diff(t), 0.0025)
    assert main(argv[:-4] + ["--output-step", "0.0025", "--backend", "vm"]) == 0
    assert "does not divide" not in capsys.readouterr().out


def test_simulate_out_csv_writes_a_table(tmp_path, capsys) -> None:
    out = tmp_path / "run.csv"
    assert main(["simulate", "--segments", "4", "--duration", "0.2", "--no-progress", "--out", str(out)]) == 0
    assert out.read_text().startswith("t_s,tip_x_m,tip_y_m,")
    with pytest.raises(TrajectoryFileError, match="not an octo_casadi trajectory"):
        Trajectory.load(out)


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups and SIGINT are POSIX")
@pytest.mark.parametrize(("stop", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["ctrl-c", "sigterm"])
def test_simulate_ctrl_c_keeps_the_finished_pieces_beside_the_untouched_output(tmp_path, stop, status) -> None:
    """Ctrl-C (or SIGTERM) to ``octo-arm simulate`` once a piece has finished: status 130 (143), no
    traceback, the trajectory so far in ``<out>.partial-<UTC>-<pid>.npz`` (loadable, status
    'interrupted'), ``--out`` not written, no temporary file left."""
    import re

    out = tmp_path / "reach.npz"
    # long enough (some 30 s of wall time) for the Ctrl-C to land mid-run however late this reads the bar
    cmd = [sys.executable, "-m", "octo_casadi.cli", "simulate", "--duration", "2000", "--output-step", "1"]
    cmd += ["--backend", "vm", "--restart-every", "0.5", "--out", str(out)]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, env=os.environ
    )
    seen, done = "", 0.0
    deadline = time.time() + 300  # generous: the suite must hold with every core busy
    while time.time() < deadline and proc.poll() is None and done < 0.5:
        seen += proc.stderr.read(1)  # the progress bar, redrawn as pieces finish
        done = max([float(x) for x in re.findall(r"([\d.]+)/2000 s simulated", seen)] or [0.0])
    if done < 0.5:
        proc.kill()
        pytest.fail(f"no piece finished within 300 s (status {proc.poll()}): {seen[-2000:]}")
    os.killpg(proc.pid, stop)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == status, err[-2000:]
    assert "Traceback" not in err
    assert "KeyboardInterrupt" not in err and "failed" not in err  # SUNDIALS' and CasADi's own reports held back
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == []
    (partial,) = tmp_path.glob(f"reach.partial-*-{proc.pid}.npz")
    assert f"is in {partial}; {out} is unchanged" in err
    assert not out.exists()
    kept = Trajectory.load(partial)
    assert kept.status == "interrupted" and "interrupted (Ctrl-C)" in kept.message
    assert done <= kept.t[-1] < 2000.0
    assert kept.t[-1] == pytest.approx(0.5 * round(kept.t[-1] / 0.5))  # whole pieces only
