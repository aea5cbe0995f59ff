"""The figures of one run by name (``Trajectory.plot``, ``octo-arm plot --kind``)."""

from __future__ import annotations

from matplotlib.figure import Figure

from ..analysis import bend_point
from ..constants import PLOT_KINDS
from ..trajectory import Trajectory
from .snapshots import plot_bend_path, plot_snapshots
from .time_series import plot_activation, plot_bend_velocity, plot_muscle_lengths


def plot_kind(trajectory: Trajectory, kind: str, *, n_snapshots: int = 8, bend_options: dict | None = None) -> Figure:
    """One of :data:`PLOT_KINDS` of ``trajectory``; ``bend_options`` go to :func:`~octo_casadi.analysis.bend_point`."""
    from ..analysis import muscle_lengths
    from ..parameters import ParameterError

    if kind not in PLOT_KINDS:
        raise ParameterError(f"kind = {kind!r} is not allowed: use one of {', '.join(PLOT_KINDS)}")
    opts = bend_options or {}
    if kind == "snapshots":
        return plot_snapshots(trajectory, n_snapshots)
    if kind == "bend-path":
        return plot_bend_path(trajectory, bend_point(trajectory, **opts), n_snapshots)
    if kind == "velocity":
        return plot_bend_velocity(bend_point(trajectory, **opts))
    if kind == "activation":
        return plot_activation(trajectory, bend_point(trajectory, **opts))
    return plot_muscle_lengths(muscle_lengths(trajectory))
