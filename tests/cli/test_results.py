"""The output rules of every octo-arm command, --version, the CSV export and the solvers' noise on Ctrl-C."""

from __future__ import annotations

import csv
import io
import sys

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.cli import main
from octo_casadi.cli.terminal import solver_noise_held
from octo_casadi.trajectory import Trajectory, TrajectoryFileError
from tests.problems import quick_reach


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    """A short 6-segment reach saved as .npz."""
    traj = quick_reach()
    return traj.save(tmp_path_factory.mktemp("run") / "run.npz")


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_version_from_the_package_metadata(capsys) -> None:
    from importlib.metadata import version

    assert oc.__version__ == version("octo_casadi")
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith(f"octo-arm {oc.__version__} (CasADi ")


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "--out"],
        ["simulate", "--plot"],
        ["curves", "--out"],
        ["analyze", "RUN", "--json"],
        ["plot", "RUN", "--kind", "velocity", "--out"],
        ["animate", "RUN", "--out"],
        ["export-csv", "RUN", "--out"],
        ["export", "--out"],
    ],
)
def test_a_missing_output_folder_is_refused_unless_mkdir(saved_run, tmp_path, capsys, command) -> None:
    by_command = {"animate": "a.gif", "export": "card", "export-csv": "r.csv"}
    name = {"--plot": "f.png", "--json": "m.json"}.get(command[-1], by_command.get(command[0], "f.png"))
    if command[0] == "simulate" and command[-1] == "--out":
        name = "r.npz"
    target = tmp_path / "missing" / "deeper" / name
    argv = [str(saved_run) if a == "RUN" else a for a in command] + [str(target)]
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert "does not exist" in err and "--mkdir" in err and command[-1] in err
    assert not (tmp_path / "missing").exists()
    if command[0] in ("curves", "plot", "export-csv"):  # quick ones: --mkdir creates the folder and writes
        assert main([*argv, "--mkdir"]) == 0
        assert target.is_file()


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["simulate", "--out", "reach.png"], "--out"),
        (["simulate", "--out", "reach.json"], "--out"),
        (["analyze", "RUN", "--json", "m.csv"], "--json"),
        (["export-csv", "RUN", "--out", "r.npz"], "--out"),
        (["optimize", "--target-time", "0.5", "--out", "r.csv"], "--out"),
        (["amplitude-curve", "--from", "0.5", "--to", "0.6", "--out", "c.npz"], "--out"),
    ],
)
def test_an_output_suffix_that_is_not_the_format_written_is_refused(saved_run, tmp_path, capsys, argv, option) -> None:
    argv = [str(saved_run) if a == "RUN" else a for a in argv]
    argv[-1] = str(tmp_path / argv[-1])
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert option in err and "end it in" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["analyze", "plot", "animate", "export-csv"])
@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n" + bytes(64), b"not an archive\n"])
def test_a_file_that_is_not_a_trajectory_is_named_so(tmp_path, capsys, command, content) -> None:
    fake = tmp_path / "fake.npz"
    fake.write_bytes(content)
    extra = {"plot": ["--kind", "velocity", "--out", str(tmp_path / "v.png")], "animate": ["--out", "a.gif"]}
    extra["export-csv"] = ["--out", str(tmp_path / "r.csv")]
    assert main([command, str(fake), *extra.get(command, [])]) == 2
    err = _one_line_error(capsys)
    assert "is not an octo_casadi trajectory" in err and "pickle" not in err


def test_wide_csv_holds_the_tip_the_bend_and_every_mass(saved_run, tmp_path, capsys) -> None:
    traj = Trajectory.load(saved_run)
    out = tmp_path / "run.csv"
    assert main(["export-csv", str(saved_run), "--out", str(out)]) == 0
    assert "wide" in capsys.readouterr().out
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(traj.t)
    t = np.array([float(r["t_s"]) for r in rows])
    np.testing.assert_allclose(t, traj.t)
    tip = np.array([[float(r["tip_x_m"]), float(r["tip_y_m"])] for r in rows])
    np.testing.assert_allclose(tip, traj.centreline[:, -1], rtol=1e-12)
    np.testing.assert_allclose([float(r["dorsal_3_y_m"]) for r in rows], traj.dorsal[:, 3, 1], rtol=1e-12)
    np.testing.assert_allclose([float(r["activation_6"]) for r in rows], traj.activation[:, 5], rtol=1e-12, atol=0)
    bend = oc.bend_point(traj)
    present = np.array([r["bend_present"] == "1" for r in rows])
    np.testing.assert_array_equal(present, bend.present)
    assert all(r["bend_x_m"] == "" for r, p in zip(rows, present, strict=True) if not p)
    k = int(np.flatnonzero(present)[0])
    assert float(rows[k]["bend_x_m"]) == pytest.approx(bend.position[k, 0], rel=1e-12)


def test_long_csv_is_tidy(saved_run, tmp_path) -> None:
    traj = Trajectory.load(saved_run)
    out = traj.to_csv(tmp_path / "run.csv", layout="long")
    with open(out, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    assert header == ["t_s", "point", "index", "x_m", "y_m", "vx_m_s", "vy_m_s"]

    def column(point: str, name: str) -> np.ndarray:
        return np.array([float(r[header.index(name)]) for r in rows if r[1] == point]).reshape(len(traj.t), -1)

    np.testing.assert_allclose(column("ventral", "x_m"), traj.ventral[..., 0])
    np.testing.assert_allclose(column("dorsal", "vy_m_s"), traj.dorsal_velocity[..., 1])
    np.testing.assert_allclose(column("tip", "y_m")[:, 0], traj.centreline[:, -1, 1])
    assert sum(r[1] == "bend" for r in rows) == oc.bend_point(traj).present.sum() > 0
    with pytest.raises(oc.ParameterError, match="layout"):
        traj.to_csv(tmp_path / "x.csv", layout="sideways")


def test_simulate_out_csv_writes_a_table(tmp_path, capsys) -> None:
    out = tmp_path / "run.csv"
    assert main(["simulate", "--segments", "4", "--duration", "0.2", "--no-progress", "--out", str(out)]) == 0
    assert out.read_text().startswith("t_s,tip_x_m,tip_y_m,")
    with pytest.raises(TrajectoryFileError, match="not an octo_casadi trajectory"):
        Trajectory.load(out)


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


# --- compare, sweep-plot, sweep-index ---------------------------------------------------------------


@pytest.fixture(scope="module")
def second_run(tmp_path_factory):
    """The same arm as ``saved_run`` with a faster wave (ac_t 0.2 s): it straightens sooner."""
    traj = quick_reach(ac_t=0.2)
    return traj.save(tmp_path_factory.mktemp("fast") / "fast.npz")


def test_compare_prints_writes_and_draws_the_metrics_side_by_side(saved_run, second_run, tmp_path, capsys) -> None:
    import json

    js, cs, fig = tmp_path / "m.json", tmp_path / "m.csv", tmp_path / "cmp.png"
    argv = ["compare", str(saved_run), str(second_run), "--json", str(js), "--csv", str(cs), "--out", str(fig)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith("extension_time"))
    ext = [oc.extension_time(Trajectory.load(p)) for p in (saved_run, second_run)]
    assert line.split()[1:] == ["s", f"{ext[0]:.4g}", f"{ext[1]:.4g}"] and ext[1] < ext[0]
    data = json.loads(js.read_text())
    assert data["runs"]["run"]["extension_time"] == pytest.approx(ext[0])
    assert data["runs"]["fast"]["extension_time"] == pytest.approx(ext[1]) and data["units"]["extension_time"] == "s"
    with open(cs, newline="") as fh:
        rows = {r["metric"]: r for r in csv.DictReader(fh)}
    assert float(rows["bend_peak_velocity"]["fast"]) == pytest.approx(
        oc.bend_point(Trajectory.load(second_run)).peak_velocity
    )
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["compare", "RUN"], "at least two runs"),
        (["compare", "RUN", "RUN", "--out", "f.xyz"], "figure format"),
        (["compare", "RUN", "missing.npz"], "does not exist"),
        (["compare", "RUN", "RUN", "--json", "m.txt"], "--json"),
    ],
)
def test_compare_bad_input_is_one_line_and_status_2(saved_run, tmp_path, monkeypatch, capsys, argv, fragment) -> None:
    monkeypatch.chdir(tmp_path)
    assert main([str(saved_run) if a == "RUN" else a for a in argv]) == 2
    assert fragment in _one_line_error(capsys)


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """A 3-point sweep over ac_t (4 segments, 0.4 s), run on one worker."""
    root = tmp_path_factory.mktemp("sweep")
    config = root / "s.toml"
    config.write_text(
        "[base.geometry]\nn_segments = 4\n[base.solver]\nduration = 0.4\n"
        '[grid]\n"activation.ac_t" = [0.2, 0.25, 0.3]\n[output]\nsave_trajectories = true\n'
    )
    assert main(["sweep", "--config", str(config), "--out", str(root / "out"), "--workers", "1", "--no-progress"]) == 0
    return root / "out"


def test_sweep_plot_draws_the_metric_against_the_swept_parameter(sweep_dir, tmp_path, monkeypatch, capsys) -> None:
    from octo_casadi import plotting

    seen = []
    real = plotting.save_figure
    monkeypatch.setattr(
        plotting, "save_figure", lambda f, p, *d: (seen.append(f.axes[0].lines[0].get_xydata()), real(f, p, *d))
    )
    out = tmp_path / "sweep.png"
    assert main(["sweep-plot", str(sweep_dir), "--metric", "extension_time", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    xy = seen[0]
    np.testing.assert_allclose(xy[:, 0], [0.2, 0.25, 0.3])
    with open(sweep_dir / "summary.csv", newline="") as fh:
        by_t = {float(r["activation.ac_t"]): r["extension_time"] for r in csv.DictReader(fh)}
    np.testing.assert_allclose(xy[:, 1], [float(by_t[t]) if by_t[t] else np.nan for t in (0.2, 0.25, 0.3)])
    for bad, fragment in (
        (["--metric", "speed"], "not in this sweep's summary"),
        (["--metric", "extension_time", "--parameter", "x.y"], "not swept"),
    ):
        assert main(["sweep-plot", str(sweep_dir), *bad, "--out", str(out)]) == 2
        assert fragment in _one_line_error(capsys)
    assert main(["sweep-plot", str(tmp_path), "--metric", "extension_time", "--out", str(out)]) == 2
    assert "no sweep summary" in _one_line_error(capsys)


def test_sweep_index_finds_a_point_by_its_parameters(sweep_dir, capsys) -> None:
    assert main(["sweep-index", str(sweep_dir), "--where", "activation.ac_t=0.25"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "1 of 3 points" in lines[0]
    row = lines[2].split()
    assert row[0] == "0.25" and row[1] == "success" and row[2].endswith(".npz")
    traj = Trajectory.load(row[2])
    assert traj.metadata["activation"]["wave"]["ac_t"] == 0.25
    assert main(["sweep-index", str(sweep_dir), "--where", "ac_t"]) == 2
    assert "NAME=VALUE" in _one_line_error(capsys)


# --- cite ----------------------------------------------------------------------------------------------


def _bib_keys(text: str) -> list[str]:
    import re

    return re.findall(r"^@\w+\{(\w+),", text, flags=re.M)


def test_cite_names_the_model_casadi_and_the_integrator_a_run_used(saved_run, tmp_path, capsys) -> None:
    from octo_casadi.bibliography import BIBTEX, citations

    text = citations()
    assert _bib_keys(text) == ["Yekutieli2005a", "Yekutieli2005b", "Andersson2019", "Hindmarsh2005", "Gardner2022"]
    assert "SUNDIALS (IDAS)" in text and "10.1152/jn.00684.2004" in text and "10.1152/jn.00685.2004" in text
    cvodes = Trajectory.load(saved_run)
    cvodes = Trajectory(**{**cvodes.__dict__, "metadata": {**cvodes.metadata, "solver": {"solver": "cvodes"}}})
    assert "SUNDIALS (IDAS, CVODES)" in citations([Trajectory.load(saved_run), cvodes])
    assert "Waechter2006" in _bib_keys(citations(optimize=True)) and "Waechter2006" not in _bib_keys(text)
    for entry in BIBTEX.values():  # balanced braces: a .bib reader would otherwise swallow what follows
        assert entry.count("{") == entry.count("}")
    assert main(["cite", str(saved_run), "--analysis"]) == 0
    out = capsys.readouterr().out
    assert _bib_keys(out)[-1] == "Savitzky1964" and "SUNDIALS (IDAS)" in out
    bib = tmp_path / "refs.bib"
    assert main(["cite", "--optimize", "--out", str(bib)]) == 0
    assert _bib_keys(bib.read_text())[-1] == "Waechter2006"
    assert main(["cite", "--out", str(tmp_path / "refs.txt")]) == 2
    assert ".bib" in _one_line_error(capsys)


def test_wave_errors_use_the_name_users_construct(capsys) -> None:
    for make in (lambda: oc.TravellingWave(ac_a=3), lambda: oc.WaveParameters(ac_a=3)):
        with pytest.raises(oc.ParameterError, match=r"^TravellingWave\.ac_a = 3 is out of range"):
            make()
    with pytest.raises(oc.ParameterError, match=r"^TravellingWave: unknown parameter\(s\) speed"):
        oc.TravellingWave(speed=1)
    assert main(["simulate", "--ac-t", "-1"]) == 2
    assert "TravellingWave.ac_t = -1 s" in _one_line_error(capsys)


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--segments", "0", "--out", "OUT/r.npz"],
        ["animate", "RUN", "--out", "OUT/a.gif", "--speed", "-1"],
        ["plot", "RUN", "--kind", "velocity", "--snapshots", "0", "--out", "OUT/v.png"],
        ["compare", "RUN", "--out", "OUT/c.png"],
    ],
)
def test_mkdir_creates_no_folder_for_a_refused_command(saved_run, tmp_path, capsys, argv) -> None:
    """--mkdir makes the folders only when the output is written, after every check has passed."""
    out = tmp_path / "new" / "deeper"
    argv = [str(saved_run) if a == "RUN" else a.replace("OUT", str(out)) for a in argv]
    assert main([*argv, "--mkdir"]) == 2
    _one_line_error(capsys)
    assert not (tmp_path / "new").exists()


def test_mkdir_under_a_file_is_refused_in_one_line(saved_run, tmp_path, capsys) -> None:
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "sub" / "r.csv"
    assert main(["export-csv", str(saved_run), "--out", str(out), "--mkdir"]) == 2
    assert "afile" in _one_line_error(capsys)


def test_a_bad_speed_is_refused_before_the_run_is_loaded(tmp_path, capsys) -> None:
    """The --speed check does not wait for the trajectory: a missing run file is not even opened."""
    missing = tmp_path / "absent.npz"
    assert main(["animate", str(missing), "--out", str(tmp_path / "a.gif"), "--speed", "0"]) == 2
    err = _one_line_error(capsys)
    assert "--speed = 0.0" in err and "absent" not in err


def test_a_csv_export_given_as_a_run_says_to_save_the_npz(saved_run, tmp_path, capsys) -> None:
    """simulate --out RUN.csv writes a table; reading it back as a run once said 'give a file written
    by octo-arm simulate --out', the very command that wrote it."""
    table = tmp_path / "run.csv"
    assert main(["export-csv", str(saved_run), "--out", str(table)]) == 0
    capsys.readouterr()
    assert main(["analyze", str(table)]) == 2
    err = _one_line_error(capsys)
    assert "is not an octo_casadi trajectory" in err and "CSV table" in err and "--out RUN.npz" in err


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


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["simulate", "--plot", "f.csv"], "--plot"),
        (["compare", "RUN", "RUN", "--out", "c.txt"], "--out"),
        (["sweep-plot", "DIR", "--metric", "steps", "--out", "s.csv"], "--out"),
        (["curves", "--out", "c.npz"], "--out"),
        (["plot", "RUN", "--kind", "velocity", "--out", "v.json"], "--out"),
    ],
)
def test_a_figure_output_without_a_figure_suffix_names_its_option(saved_run, tmp_path, capsys, argv, option) -> None:
    """Every figure output is refused alike, naming its option (some said only 'figure file ...')."""
    argv = [str(saved_run) if a == "RUN" else str(tmp_path) if a == "DIR" else a for a in argv]
    argv[-1] = str(tmp_path / argv[-1])
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert f"{option} = " in err and "figure format" in err and ".png, .pdf or .svg" in err
    assert list(tmp_path.iterdir()) == []
