"""The octo-arm command line: runs, writes its files, and fails cleanly on bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from octo_casadi.cli import main, run_guarded
from octo_casadi.parameters import ParameterError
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


def test_shear_viscosity_flag_overrides_config_and_is_announced(tmp_path, capsys) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry]\nn_segments = 4\n[muscle]\nshear_viscosity = 2.0\n[solver]\nduration = 0.2\n")
    out = tmp_path / "r.npz"
    assert main(["simulate", "--config", str(cfg), "--shear-viscosity", "9", "--out", str(out)]) == 0
    assert Trajectory.load(out).metadata["params"]["muscle"]["shear_viscosity"] == 9.0
    assert "shear viscosity 9 N s/m^2 (not the paper's model)" in capsys.readouterr().out
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 0
    assert Trajectory.load(out).metadata["params"]["muscle"]["shear_viscosity"] == 2.0


def test_solver_failure_exits_1_and_keeps_partial_run(tmp_path, capsys) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry]\nn_segments = 4\n[solver]\nmax_num_steps = 40\nduration = 0.5\n")
    out = tmp_path / "partial.npz"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "failed" in err and "Try" in err
    traj = Trajectory.load(out)
    assert traj.status == "failed" and traj.t[-1] < 0.5 and np.all(np.isfinite(traj.ventral))


def test_curves_figure(tmp_path) -> None:
    out = tmp_path / "fig4.png"
    assert main(["curves", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


# --- analyze, plot, animate ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    """A short 6-segment reach saved as .npz (analysed by the commands below)."""
    from tests.problems import quick_reach

    traj = quick_reach()
    return traj.save(tmp_path_factory.mktemp("run") / "run.npz")


def test_analyze_prints_metrics_and_writes_json(saved_run, tmp_path, capsys) -> None:
    import json

    from octo_casadi.analysis import reach_metrics

    out = tmp_path / "sub" / "metrics.json"
    assert main(["analyze", str(saved_run), "--json", str(out), "--mkdir"]) == 0
    text = capsys.readouterr().out
    for label in ("extension time", "bend peak V_tan", "drag dissipated", "l/l0 all", "metrics"):
        assert label in text
    data = json.loads(out.read_text())
    assert data == json.loads(json.dumps(reach_metrics(Trajectory.load(saved_run))))
    for key in (
        "extension_time",
        "straightness_final",
        "final_length",
        "bend_peak_velocity",
        "bend_disappear_time",
        "drag_work_perpendicular",
        "drag_work_tangential",
        "muscle_length_range",
    ):
        assert key in data
    assert data["drag_work_perpendicular"] < 0 and data["drag_work_tangential"] < 0
    assert [p.name for p in out.parent.iterdir()] == ["metrics.json"]  # no temporary file left behind
    # the bend options reach the analysis
    assert main(["analyze", str(saved_run), "--curvature-threshold", "1e6", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["bend_disappear_time"] is None
    assert "bend point          none" in capsys.readouterr().out


@pytest.mark.parametrize("kind", ["snapshots", "bend-path", "velocity", "activation", "muscle-lengths"])
def test_plot_writes_each_kind(saved_run, tmp_path, kind) -> None:
    out = tmp_path / f"{kind}.png"
    assert main(["plot", str(saved_run), "--kind", kind, "--out", str(out), "--snapshots", "4"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_animate_writes_a_gif(saved_run, tmp_path, capsys) -> None:
    out = tmp_path / "run.gif"
    assert main(["animate", str(saved_run), "--out", str(out), "--every", "10", "--no-progress"]) == 0
    assert out.read_bytes()[:6] == b"GIF89a"
    assert "6 frames" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


@pytest.mark.skipif(__import__("shutil").which("ffmpeg") is not None, reason="ffmpeg is on PATH")
def test_animate_mp4_without_ffmpeg_exits_2(saved_run, tmp_path, capsys) -> None:
    assert main(["animate", str(saved_run), "--out", str(tmp_path / "run.mp4")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "ffmpeg" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", [["simulate", "--plot"], ["curves", "--out"]])
def test_unknown_figure_format_is_refused_before_work(tmp_path, capsys, command) -> None:
    out = tmp_path / "figure.xyz"
    assert main([*command, str(out)]) == 2
    err = capsys.readouterr().err
    assert "figure.xyz" in err and "png" in err and "Traceback" not in err
    assert not out.exists()


def test_written_files_get_the_usual_permissions(tmp_path) -> None:
    import os

    from octo_casadi.trajectory import atomic_write

    path = atomic_write(tmp_path / "f.txt", lambda tmp: open(tmp, "w").write("x"))
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_export_command_writes_card_and_functions(tmp_path, capsys) -> None:
    import json

    out = tmp_path / "exp"
    assert main(["export", "--format", "card", "--format", "casadi", "--segments", "3", "--out", str(out)]) == 0
    card = json.loads((out / "model_card.json").read_text())
    assert card["layout"]["n_segments"] == 3 and card["layout"]["n_q"] == 12
    assert {f.stem for f in (out / "casadi").glob("*.casadi")} >= {"octo_arm_dae", "octo_arm_ode"}
    with pytest.raises(SystemExit) as info:
        main(["export", "--format", "pdf", "--out", str(out)])
    assert info.value.code == 2 and "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["analyze", "plot"])
def test_velocity_window_longer_than_the_run_is_refused(saved_run, tmp_path, capsys, command) -> None:
    """It used to be cut to the run's samples without a word (and the peak V_tan then sat at t = 0)."""
    extra = ["--out", str(tmp_path / "f.png"), "--kind", "velocity"] if command == "plot" else []
    assert main([command, str(saved_run), "--velocity-window", "100", *extra]) == 2
    err = capsys.readouterr().err
    assert "--velocity-window = 100 s" in err and "out of range" in err


def test_a_step_that_does_not_divide_the_duration_is_reported(tmp_path, capsys) -> None:
    argv = ["simulate", "--segments", "4", "--duration", "0.01", "--output-step", "0.003", "--backend", "vm"]
    assert main(argv + ["--out", str(tmp_path / "r.npz")]) == 0
    assert "output step       0.0025 s (0.003 s does not divide the duration" in capsys.readouterr().out
    t = Trajectory.load(tmp_path / "r.npz").t
    assert np.allclose(np.diff(t), 0.0025)
    assert main(argv[:-4] + ["--output-step", "0.0025", "--backend", "vm"]) == 0
    assert "does not divide" not in capsys.readouterr().out


# ---------------------------------------------------------------- the guard the CLI and the scripts share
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


def test_an_output_may_not_replace_an_input_or_another_output(tmp_path, capsys) -> None:
    run = tmp_path / "r.npz"
    assert main(["simulate", "--segments", "4", "--duration", "0.05", "--out", str(run)]) == 0
    kept = run.read_bytes()
    assert main(["analyze", str(run), "--json", str(run)]) == 2
    assert "--json" in capsys.readouterr().err
    same = tmp_path / "x.png"
    assert main(["simulate", "--segments", "4", "--duration", "0.05", "--out", str(same), "--plot", str(same)]) == 2
    assert "--plot" in capsys.readouterr().err and not same.exists()
    cfg = tmp_path / "c.toml"
    cfg.write_text("[geometry]\nn_segments = 4\n")
    assert main(["simulate", "--config", str(cfg), "--out", str(cfg)]) == 2
    curve = tmp_path / "curve.csv"
    curve.write_text("target_time\n")
    assert main(["amplitude-curve", "--from", "0.5", "--to", "0.6", "--points", "2", "--segments", "4",
                 "--out", str(tmp_path / "new.csv"), "--plot", str(curve), "--compare", str(curve)]) == 2  # fmt: skip
    assert "--plot" in capsys.readouterr().err and curve.read_text() == "target_time\n"
    assert run.read_bytes() == kept and cfg.read_text() == "[geometry]\nn_segments = 4\n"


def test_optimize_uses_the_backend_of_the_config(tmp_path, monkeypatch, capsys) -> None:
    """[solver] backend = 'vm' reaches the optimal-control problem (it used to compile regardless)."""
    from octo_casadi.optimal_control import AmplitudeProblem, AmplitudeResult

    seen = []

    def solve(self, initial_guess=None, *, verify=True, keep_trajectory=True):
        seen.append((self.backend, self.simulator.options.backend))
        return AmplitudeResult("optimal", self.target_time, 0.3, self.wave.ac_t, 0.95)

    monkeypatch.setattr(AmplitudeProblem, "solve", solve)
    cfg = tmp_path / "vm.toml"
    cfg.write_text('[geometry]\nn_segments = 4\n[solver]\nbackend = "vm"\n')
    assert main(["optimize", "--target-time", "0.5", "--config", str(cfg)]) == 0
    assert seen == [("vm", "vm")]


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
