"""What every figure shares (octo_casadi.plotting.figures): axis labels with units in every figure the
CLI writes, labels that do not collide, no empty bands, the resolution."""

from __future__ import annotations

import re

import matplotlib
import pytest

from octo_casadi import plotting
from octo_casadi.cli import main
from octo_casadi.plotting.figures import separate_labels

UNIT = re.compile(r"\[[^\]]+\]")


def _labelled_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and (ax.get_xlabel() or ax.get_ylabel() or ax.has_data())]


def _assert_units(fig, what: str) -> None:
    """Every visible axis (colourbars included) says what its axes are and in which unit."""
    for ax in _labelled_axes(fig):
        shared_x = ax.get_shared_x_axes().get_siblings(ax)
        shared_y = ax.get_shared_y_axes().get_siblings(ax)
        xs = [a.get_xlabel() for a in shared_x if a.get_xlabel()] or [ax.get_xlabel()]
        ys = [a.get_ylabel() for a in shared_y if a.get_ylabel()] or [ax.get_ylabel()]
        is_colourbar = getattr(ax, "_colorbar", None) is not None
        for label, axis in ((xs[0], "x"), (ys[0], "y")):
            if is_colourbar and not label:
                continue  # a colourbar labels one side only
            assert UNIT.search(label), f"{what}: the {axis} axis of {ax.get_title()!r} says {label!r} (no [unit])"


def test_every_figure_the_cli_writes_has_axis_labels_with_units(run, tmp_path, written_figures) -> None:
    _, path = run
    assert main(["plot", str(path), "--kind", "all", "--out", str(tmp_path / "f.png")]) == 0
    assert main(["plot", str(path), "--kind", "snapshots", "--layout", "panels", "--out", str(tmp_path / "p.png")]) == 0
    assert main(["curves", "--out", str(tmp_path / "c.png")]) == 0
    assert main(["compare", str(path), str(path), "--out", str(tmp_path / "cmp.png")]) == 0
    names = [p for p, _ in written_figures]
    assert len(names) == len(plotting.PLOT_KINDS) + 3
    for kind in plotting.PLOT_KINDS:
        assert str(tmp_path / f"f-{kind}.png") in names and (tmp_path / f"f-{kind}.png").stat().st_size > 0
    for name, fig in written_figures:
        _assert_units(fig, name)


def test_labels_that_start_on_top_of_each_other_are_separated() -> None:
    fig, ax = matplotlib.pyplot.subplots()
    labels = [ax.annotate(f"{k:.2f} s", (0.5, 0.5), xytext=(5, 0), textcoords="offset points") for k in range(5)]
    fig.canvas.draw()
    separate_labels(ax, labels)
    renderer = fig.canvas.get_renderer()
    boxes = [matplotlib.text.Text.get_window_extent(t, renderer) for t in labels]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
    matplotlib.pyplot.close(fig)


def _empty_band(fig, ax) -> float:
    """Height [in] that an equal-aspect axis leaves empty in its layout slot."""
    fig.canvas.draw()
    return (ax.get_position(original=True).height - ax.get_position().height) * fig.get_figheight()


def test_equal_aspect_panels_leave_no_empty_band(run) -> None:
    """The snapshot overlay and the comparison's path panel are only as tall as their data: no band of
    blank space between the title and the axis, or between the path panel and the panels below."""
    from octo_casadi.compare import plot_comparison

    traj, _ = run
    fig = plotting.plot_snapshots(traj)
    assert _empty_band(fig, fig.axes[0]) < 0.1
    matplotlib.pyplot.close(fig)
    fig = plot_comparison([traj, traj], ["a", "b"])
    assert _empty_band(fig, fig.axes[0]) < 0.25
    matplotlib.pyplot.close(fig)


def test_dpi_sets_a_raster_figures_resolution(run, tmp_path) -> None:
    """plot --dpi 300 (what journals ask for) gives 2.5 times the pixels of the default 120."""
    from PIL import Image

    _, path = run
    sizes = []
    for dpi in ("120", "300"):
        out = tmp_path / f"v{dpi}.png"
        assert main(["plot", str(path), "--kind", "velocity", "--out", str(out), "--dpi", dpi]) == 0
        with Image.open(out) as image:
            sizes.append(image.size[0])
    assert sizes[1] / sizes[0] == pytest.approx(2.5, rel=0.02)


@pytest.mark.parametrize("command", [["plot", "RUN", "--kind", "velocity"], ["compare", "RUN", "RUN"]])
def test_a_bad_dpi_is_refused_in_one_line(run, tmp_path, capsys, command) -> None:
    _, path = run
    argv = [str(path) if a == "RUN" else a for a in command] + ["--out", str(tmp_path / "f.png"), "--dpi", "0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--dpi = 0.0" in err
    assert list(tmp_path.iterdir()) == []
