"""The guard the CLI and the scripts share (octo_casadi.cli.guard): exit statuses, one-line errors, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from octo_casadi.cli import run_guarded
from octo_casadi.parameters import ParameterError
from octo_casadi.trajectory import Trajectory

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"


def test_run_guarded_turns_input_errors_and_interrupts_into_statuses(capsys) -> None:
    def fails(exc: BaseException):
        def body():
            raise exc

        return body

    assert run_guarded("prog", fails(ParameterError("n_segments = 0 is out of range: use >= 2"))) == 2
    assert capsys.readouterr().err == "prog: error: n_segments = 0 is out of range: use >= 2\n"
    assert run_guarded("prog", fails(FileNotFoundError(2, "No such file or directory", "x.npz"))) == 2
    assert capsys.readouterr().err == "prog: error: No such file or directory: x.npz\n"
    assert run_guarded("prog", fails(KeyboardInterrupt("sweep s interrupted; run again to resume (d)"))) == 130
    assert capsys.readouterr().err == "prog: interrupted: sweep s interrupted; run again to resume (d)\n"
    assert run_guarded("prog", fails(KeyboardInterrupt())) == 130
    assert capsys.readouterr().err == "prog: interrupted\n"
    assert run_guarded("prog", lambda: {"data": 1}) == 0  # the reproduction scripts return their numbers
    assert run_guarded("prog", lambda: 3) == 3
    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback
        run_guarded("prog", lambda: 1 / 0)


def test_run_guarded_keeps_every_traceback_when_asked(monkeypatch) -> None:
    def body():
        raise ParameterError("raised by a script's own call, not by the user's input")

    monkeypatch.setenv("OCTO_CASADI_TRACEBACK", "1")
    with pytest.raises(ParameterError):
        run_guarded("prog", body)
    assert run_guarded("prog", lambda: 3) == 3


def test_every_script_runs_under_the_guard() -> None:
    """A script's entry point goes through run_guarded, so bad input and Ctrl-C never end in a traceback."""
    unguarded = [
        p.name
        for p in SCRIPTS.glob("*.py")
        if 'if __name__ == "__main__":' in (text := p.read_text())
        and "run_guarded(" not in text.split('if __name__ == "__main__":')[1]
        and p.name != "parameter_table.py"  # prints a table, takes no input
    ]
    assert unguarded == []


def test_script_bad_input_is_one_line_and_status_2(tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "lateral_ringing.py"), "--segments", "0", "--out", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "lateral_ringing: error: GeometryParameters.n_segments = 0 is out of range" in proc.stderr
    assert not (tmp_path / "r.json").exists()


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups and SIGINT are POSIX")
def test_script_ctrl_c_keeps_the_finished_runs_and_says_how_to_resume(tmp_path) -> None:
    """Ctrl-C to a reproduction script mid-sweep: status 130, a message naming the sweep directory,
    no traceback; every run already on disk is complete."""
    cmd = [sys.executable, str(SCRIPTS / "reproduce_fig8_velocity_profiles.py"), "--quick", "--workers", "1"]
    cmd += [a for d in ("sweep", "fig", "json") for a in (f"--{d}-dir", str(tmp_path))] + ["--no-progress"]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, env=os.environ
    )
    deadline = time.time() + 300  # generous: the suite must hold with every core busy
    while time.time() < deadline and not list(tmp_path.glob("*/runs/[!.]*.json")) and proc.poll() is None:
        time.sleep(0.05)
    if not list(tmp_path.glob("*/runs/[!.]*.json")):
        proc.kill()
        pytest.fail(f"no sweep point finished within 300 s (status {proc.poll()}): {proc.communicate()[1][-2000:]}")
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    assert "interrupted" in err and "run again to resume" in err and str(tmp_path) in err
    runs = list(tmp_path.glob("*/runs/[!.]*.json"))
    assert runs
    for path in runs:
        assert json.loads(path.read_text())["row"]["status"] == "success"
        Trajectory.load(path.with_suffix(".npz"))
    assert not list(tmp_path.glob("fig8_velocity_profiles_quick.json"))  # stopped before the figure's numbers
