"""``octo-arm analyze``, ``plot`` and ``animate`` on a saved run (octo_casadi.cli.saved_runs)."""

from __future__ import annotations

import pytest

from octo_casadi.cli import main
from octo_casadi.trajectory import Trajectory
from tests.cli.helpers import one_line_error as _one_line_error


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


@pytest.mark.parametrize("command", ["analyze", "plot"])
def test_velocity_window_longer_than_the_run_is_refused(saved_run, tmp_path, capsys, command) -> None:
    """It used to be cut to the run's samples without a word (and the peak V_tan then sat at t = 0)."""
    extra = ["--out", str(tmp_path / "f.png"), "--kind", "velocity"] if command == "plot" else []
    assert main([command, str(saved_run), "--velocity-window", "100", *extra]) == 2
    err = capsys.readouterr().err
    assert "--velocity-window = 100 s" in err and "out of range" in err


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
