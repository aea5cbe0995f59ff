"""The rules of every command's outputs (octo_casadi.cli.outputs), checked before any work: the folder,
the suffix, the figure format, and no output replacing an input or another output."""

from __future__ import annotations

import pytest

from octo_casadi.cli import main
from tests.cli.helpers import one_line_error as _one_line_error


@pytest.mark.parametrize("command", [["simulate", "--plot"], ["curves", "--out"]])
def test_unknown_figure_format_is_refused_before_work(tmp_path, capsys, command) -> None:
    out = tmp_path / "figure.xyz"
    assert main([*command, str(out)]) == 2
    err = capsys.readouterr().err
    assert "figure.xyz" in err and "png" in err and "Traceback" not in err
    assert not out.exists()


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
