"""Figures of one run over time (octo_casadi.plotting.time_series): the velocity profile's excluded
settling, its text inside the axes, whole segments on the activation axis."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

import octo_casadi as oc
from octo_casadi import plotting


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
