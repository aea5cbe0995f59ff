"""The terminal as the user sees it (octo_casadi.cli.terminal): the solvers' noise on Ctrl-C, and a
reader that leaves early."""

from __future__ import annotations

import io
import sys

import pytest

import octo_casadi as oc
from octo_casadi.cli.terminal import solver_noise_held


def test_solver_noise_is_dropped_on_ctrl_c_and_kept_otherwise(monkeypatch) -> None:
    noise = ["res failed: KeyboardInterrupt\n", "At t = 0.238341, the residual function failed unrecoverably.\n"]
    for interrupted in (True, False):
        fake = io.StringIO()
        monkeypatch.setattr(sys, "stderr", fake)
        try:
            with solver_noise_held():
                sys.stderr.write("\rsimulate:  10%|#  | 0.1/1 s")  # a progress bar passes at once
                assert "simulate:  10%" in fake.getvalue()
                sys.stderr.write("a warning of ours\n")
                sys.stderr.write(noise[1].replace("0.238341", "0.5") if not interrupted else noise[0])
                sys.stderr.write(noise[1])
                if interrupted:
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            pass
        text = fake.getvalue()
        assert "a warning of ours\n" in text
        assert ("the residual function failed" in text) is not interrupted
        assert "res failed" not in text
        assert sys.stderr is fake


def test_a_real_interrupted_integration_leaves_no_solver_noise(capsys) -> None:
    """A Ctrl-C (SIGINT) landing inside IDAS: CasADi's own report never reaches the terminal."""
    import os
    import signal
    import threading

    if not hasattr(signal, "pthread_kill"):
        pytest.skip("needs POSIX signals")
    arm = oc.ArmParameters(geometry=oc.GeometryParameters(n_segments=4))
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt), solver_noise_held():
        oc.simulate(arm, None, oc.SolverOptions(duration=1e5, output_step=1.0, backend="vm"))
    timer.cancel()
    err = capsys.readouterr().err
    assert "failed" not in err and "KeyboardInterrupt" not in err


def test_a_reader_that_leaves_early_costs_only_the_unread_lines(saved_run, tmp_path) -> None:
    """'octo-arm compare A B --out F.png | head -1' once printed 'error: Broken pipe' and lost the
    figure: the command now finishes and writes its files, quietly and with status 0."""
    import subprocess

    out = tmp_path / "c.png"
    code = f"from octo_casadi.cli import main; raise SystemExit(main(['compare', {str(saved_run)!r}, "
    code += f"{str(saved_run)!r}, '--out', {str(out)!r}]))"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first line
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert b"Broken pipe" not in err and b"Traceback" not in err
    assert out.is_file()
