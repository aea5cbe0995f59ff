"""Figures: what every figure the CLI writes says (axis labels with units), the snapshot figure of
Y05 Figs. 6C-D/7A, the velocity profile's excluded settling, the animation's speed and frames."""

from __future__ import annotations

import re

import matplotlib
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import plotting
from octo_casadi.cli import main
from tests.problems import quick_reach


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 6-segment reach that straightens within its 0.5 s, saved as .npz."""
    traj = quick_reach()
    return traj, traj.save(tmp_path_factory.mktemp("run") / "run.npz")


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


@pytest.fixture
def written_figures(monkeypatch):
    """The matplotlib Figures the CLI saves, captured before they are closed."""
    seen: list = []
    real = plotting.save_figure

    def capture(fig, path, *dpi):
        seen.append((str(path), fig))
        for ax in fig.axes:  # keep what the test inspects (save_figure closes the figure)
            ax._test_labels = (ax.get_xlabel(), ax.get_ylabel())
        real(fig, path, *dpi)

    monkeypatch.setattr(plotting, "save_figure", capture)
    return seen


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


def test_default_snapshots_overlay_the_reach_up_to_the_extension_time(run) -> None:
    traj, _ = run
    ext = oc.extension_time(traj)
    assert ext is not None and ext < traj.t[-1] - 0.05  # the run goes on after the reach: that part is left out
    fig = plotting.plot_snapshots(traj, 6)
    axes = [ax for ax in fig.axes if getattr(ax, "_colorbar", None) is None]
    assert len(axes) == 1  # one axis, as Y05 Fig. 7A
    labels = [t for t in axes[0].texts if t.get_text().endswith(" s")]
    times = [float(t.get_text()[:-2]) for t in labels]
    assert times[0] == 0.0 and times[-1] == pytest.approx(ext, abs=0.006) and len(times) == 6
    title = fig._suptitle.get_text()
    assert "6 segments" in title and "ac_t 0.3 s" in title and "nonlinear muscles" in title
    renderer = fig.canvas.get_renderer()
    boxes = [matplotlib.text.Text.get_window_extent(t, renderer) for t in labels]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), "two time labels collide"
    grid = plotting.plot_snapshots(traj, 6, layout="panels")
    assert sum(getattr(ax, "_colorbar", None) is None and ax.get_visible() for ax in grid.axes) == 6
    with pytest.raises(oc.ParameterError, match="layout"):
        plotting.plot_snapshots(traj, 6, layout="strips")
    matplotlib.pyplot.close("all")


def test_labels_that_start_on_top_of_each_other_are_separated() -> None:
    fig, ax = matplotlib.pyplot.subplots()
    labels = [ax.annotate(f"{k:.2f} s", (0.5, 0.5), xytext=(5, 0), textcoords="offset points") for k in range(5)]
    fig.canvas.draw()
    plotting._separate_labels(ax, labels)
    renderer = fig.canvas.get_renderer()
    boxes = [matplotlib.text.Text.get_window_extent(t, renderer) for t in labels]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
    matplotlib.pyplot.close(fig)


def test_velocity_profile_shades_the_settling_excluded_from_the_peak(run) -> None:
    traj, _ = run
    bend = oc.bend_point(traj)
    fig = plotting.plot_bend_velocity(bend)
    ax = fig.axes[0]
    spans = [p for p in ax.patches if isinstance(p, matplotlib.patches.Rectangle) and p.get_width() > 0]
    first_counted = bend.propagation_start_time
    if first_counted > bend.t[0]:
        assert spans and spans[0].get_x() + spans[0].get_width() == pytest.approx(first_counted)
        assert bend.peak_velocity_time >= first_counted
        legend = ax.get_legend()
        assert legend is not None and "not counted" in legend.get_texts()[0].get_text()
    matplotlib.pyplot.close(fig)


def test_activation_axis_counts_whole_segments(run) -> None:
    traj, _ = run
    fig = plotting.plot_activation(traj)
    fig.canvas.draw()
    ticks = fig.axes[0].get_yticks()
    inside = ticks[(ticks >= 0.5) & (ticks <= traj.n_segments + 0.5)]
    assert len(inside) >= 2 and np.allclose(inside, np.round(inside))
    matplotlib.pyplot.close(fig)


def test_trajectory_plot_draws_each_kind(run) -> None:
    traj, _ = run
    for kind in plotting.PLOT_KINDS:
        fig = traj.plot(kind)
        assert isinstance(fig, matplotlib.figure.Figure) and fig.axes
        matplotlib.pyplot.close(fig)
    with pytest.raises(oc.ParameterError, match="kind"):
        traj.plot("spaghetti")


def test_animation_states_its_playback_speed_and_holds_every_frame(run, tmp_path, capsys) -> None:
    from PIL import Image

    traj, path = run
    out = tmp_path / "run.gif"
    assert main(["animate", str(path), "--out", str(out), "--every", "5", "--fps", "10", "--no-progress"]) == 0
    text = capsys.readouterr().out
    speed = 10 * 5 * 0.01  # frames/s x output steps per frame x output step [s]
    assert f"plays at {speed:.3g} x real time" in text
    assert plotting.playback_speed(traj, 10, 5) == pytest.approx(speed)
    with Image.open(out) as gif:
        assert gif.n_frames == len(range(0, len(traj.t), 5))
        assert gif.size[0] >= 700  # no longer a thumbnail
        assert gif.info["duration"] == 100
        gif.seek(0)
        first = np.asarray(gif.convert("RGB")).copy()
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    assert (first != last).any(axis=2).mean() > 0.005  # the arm moved between the first and last frame


@pytest.mark.parametrize("speed", [1.0, 0.25, 0.33])
def test_speed_picks_a_frame_rate_a_gif_can_play(run, speed) -> None:
    traj, _ = run
    fps, every = plotting.frames_for_speed(traj, speed)
    assert fps <= plotting.MAX_GIF_FPS and 1000.0 / fps == pytest.approx(round(1000.0 / fps / 10) * 10)
    assert plotting.playback_speed(traj, fps, every) == pytest.approx(speed, rel=0.05)


def test_animate_at_real_time(run, tmp_path, capsys) -> None:
    from PIL import Image

    traj, path = run
    out = tmp_path / "rt.gif"
    assert main(["animate", str(path), "--out", str(out), "--speed", "1", "--no-progress"]) == 0
    assert "plays at 1 x real time" in capsys.readouterr().out
    with Image.open(out) as gif:
        played = gif.n_frames * gif.info["duration"] / 1000.0  # [s]
    assert played == pytest.approx(traj.t[-1] - traj.t[0], abs=0.05)
    assert main(["animate", str(path), "--out", str(out), "--speed", "0"]) == 2
    assert "--speed" in capsys.readouterr().err


@pytest.mark.parametrize("fps", [30.0, 60.0, 7.0])
def test_a_gif_states_the_frame_rate_it_plays_at(run, tmp_path, capsys, fps) -> None:
    """GIF delays are whole hundredths of a second (and browsers slow anything under 0.02 s down), so
    --fps 30 plays at 100/3 frames/s and --fps 60 at 50: the stated speed is the stored delay's."""
    traj, path = run
    out = tmp_path / "r.gif"
    assert main(["animate", str(path), "--out", str(out), "--fps", str(fps), "--every", "10", "--no-progress"]) == 0
    from PIL import Image

    with Image.open(out) as gif:
        delay = gif.info["duration"] / 1000.0  # [s]
    assert delay >= 0.02 and round(delay * 100) == pytest.approx(delay * 100)
    played = 10 * float(np.median(np.diff(traj.t))) / delay  # simulated seconds per second of playback
    assert f"plays at {played:.3g} x real time" in capsys.readouterr().out


PUBLIC_STDLIB_UNDERSCORE_NAMES = {"os._exit"}
"""Documented standard-library names that start with an underscore (os._exit: leave at once)."""


def test_no_module_reads_another_objects_private_attributes() -> None:
    """The package's rule against importing underscore names, for attribute access too (e.g. the
    velocity figure used BendPoint._phase2_start): only self and cls reach their own private names."""
    import ast
    from pathlib import Path

    offenders = []
    for path in sorted(Path(oc.__file__).parent.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                    if ast.unparse(node) in PUBLIC_STDLIB_UNDERSCORE_NAMES:
                        continue
                    offenders.append(f"{path.name}:{node.lineno} {ast.unparse(node)}")
    assert offenders == []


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


def test_velocity_figure_keeps_its_text_inside_the_axes(run) -> None:
    """'bend gone' once ran over the axis frame: every text of the figure lies inside its axis."""
    traj, _ = run
    bend = oc.bend_point(traj)
    assert bend.disappear_time is not None
    fig = plotting.plot_bend_velocity(bend)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        frame = ax.get_window_extent(renderer)
        for text in ax.texts:
            box = text.get_window_extent(renderer)
            assert frame.x0 - 1 <= box.x0 and box.x1 <= frame.x1 + 1, text.get_text()
            assert frame.y0 - 1 <= box.y0 and box.y1 <= frame.y1 + 1, text.get_text()
    matplotlib.pyplot.close(fig)


def test_animation_frames_have_no_empty_band_and_the_legend_avoids_the_arm(run, tmp_path) -> None:
    """The frame starts at its title (it once had a 0.8 in blank band above it), and the legend goes
    into the corner the arm visits least (it sat on the reached arm's tip in the lower right)."""
    from PIL import Image

    traj, path = run
    out = tmp_path / "r.gif"
    assert main(["animate", str(path), "--out", str(out), "--every", "10", "--no-progress"]) == 0
    with Image.open(out) as gif:
        first = np.asarray(gif.convert("RGB"))
    ink_rows = np.flatnonzero((first < 200).any(axis=(1, 2)))
    assert ink_rows[0] < 0.15 * 90  # [px] at the animation's 90 dpi: within 0.15 in of the top
    lo, hi = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    reached = np.array([[[x, 0.05] for x in np.linspace(0.3, 1.0, 8)]])  # along the bottom, to the right
    assert plotting._emptiest_corner(reached, lo, hi) == "upper right"
    curled = np.array([[[0.1, 0.9], [0.9, 0.1], [0.95, 0.95]]])
    assert plotting._emptiest_corner(curled, lo, hi) == "lower left"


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


def test_the_snapshot_title_says_whether_the_arm_straightened(run) -> None:
    """A run cut short before it straightens once had the same title as a complete reach."""
    traj, _ = run
    full = plotting.plot_snapshots(traj)
    assert "up to the extension time" in full.get_suptitle()
    short = oc.Trajectory(**{**traj.__dict__, **{k: getattr(traj, k)[:8] for k in TIME_SERIES}})
    assert oc.extension_time(short) is None
    cut = plotting.plot_snapshots(short)
    assert "never straight" in cut.get_suptitle()
    matplotlib.pyplot.close(full)
    matplotlib.pyplot.close(cut)


TIME_SERIES = ("t", "ventral", "dorsal", "ventral_velocity", "dorsal_velocity", "pressure", "activation")
