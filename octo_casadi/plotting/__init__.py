"""Figures: functions that take data and return a matplotlib Figure (they never show it).

* :func:`plot_snapshots`: arm outlines over time coloured by activation (Y05 Figs. 6C-D, 7A).
* :func:`plot_muscle_curves`: the force-length and force-velocity curves as implemented (Y05 Fig. 4).
* :func:`plot_bend_path`: the bend point's path in the plane over arm snapshots (Y05 Fig. 7B).
* :func:`plot_bend_velocity`: the bend point's tangential velocity and position along the arm (Figs. 7C, 8).
* :func:`plot_activation`: segment activations as a segment x time image.
* :func:`plot_muscle_lengths`: muscle lengths over time as fractions of l0, per muscle group.
* :func:`animate_trajectory`: the movement as a GIF (or MP4 with ffmpeg), written atomically.
* :func:`plot_kind`: one of :data:`PLOT_KINDS` by name (``Trajectory.plot``, ``octo-arm plot --kind``).

The package: :mod:`.figures` (what every figure shares, :func:`save_figure`), :mod:`.snapshots`,
:mod:`.time_series`, :mod:`.curves`, :mod:`.animation`, :mod:`.kinds`.
"""

import matplotlib

matplotlib.use("Agg")  # before pyplot is first imported: figures are files, never windows
# ruff: noqa: E402 (the imports follow the backend's choice)

from .animation import MAX_GIF_FPS as MAX_GIF_FPS
from .animation import animate_trajectory, animation_writer, frames_for_speed, gif_frame_rate, playback_speed
from .curves import plot_amplitude_curve as plot_amplitude_curve
from .curves import plot_muscle_curves
from .figures import ACTIVATION_CMAP as ACTIVATION_CMAP
from .figures import FIGURE_DPI as FIGURE_DPI
from .figures import check_dpi as check_dpi
from .figures import figure_format as figure_format
from .figures import run_title, save_figure
from .figures import snapshot_indices as snapshot_indices
from .kinds import PLOT_KINDS, plot_kind
from .snapshots import plot_bend_path, plot_snapshots
from .time_series import PAPER_MUSCLE_RANGE as PAPER_MUSCLE_RANGE
from .time_series import plot_activation, plot_bend_velocity, plot_muscle_lengths

__all__ = [
    "PLOT_KINDS",
    "frames_for_speed",
    "gif_frame_rate",
    "playback_speed",
    "animate_trajectory",
    "animation_writer",
    "plot_activation",
    "plot_bend_path",
    "plot_bend_velocity",
    "plot_kind",
    "plot_muscle_curves",
    "plot_muscle_lengths",
    "plot_snapshots",
    "run_title",
    "save_figure",
]
