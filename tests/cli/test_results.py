"""The commands on saved results (octo_casadi.cli.results): export-csv, compare, sweep-plot, sweep-index
and cite."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi.cli import main
from octo_casadi.trajectory import Trajectory
from tests.cli.helpers import one_line_error as _one_line_error
from tests.problems import quick_reach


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
