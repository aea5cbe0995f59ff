"""The figures of one run by name (octo_casadi.plotting.kinds, Trajectory.plot)."""

from __future__ import annotations

import matplotlib
import pytest

import octo_casadi as oc
from octo_casadi import plotting


def test_trajectory_plot_draws_each_kind(run) -> None:
    traj, _ = run
    for kind in plotting.PLOT_KINDS:
        fig = traj.plot(kind)
        assert isinstance(fig, matplotlib.figure.Figure) and fig.axes
        matplotlib.pyplot.close(fig)
    with pytest.raises(oc.ParameterError, match="kind"):
        traj.plot("spaghetti")
