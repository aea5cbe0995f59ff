"""The snapshot figure of Y05 Figs. 6C-D/7A (octo_casadi.plotting.snapshots): the reach up to the
extension time, and a title that says whether the arm straightened."""

from __future__ import annotations

import matplotlib
import pytest

import octo_casadi as oc
from octo_casadi import plotting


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
