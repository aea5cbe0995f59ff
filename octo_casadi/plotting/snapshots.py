"""Arm outlines over time coloured by activation: the snapshots of a reach (Y05 Figs. 6C-D, 7A) and the
bend point's path drawn over them (Y05 Fig. 7B)."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from ..analysis import BendPoint, bend_point
from ..model.layout import ArmLayout
from ..trajectory import Trajectory
from .figures import (
    ACTIVATION_CMAP,
    outline_limits,
    reach_indices,
    run_title,
    separate_labels,
    snapshot_indices,
    trim_height,
)


def plot_snapshots(
    trajectory: Trajectory,
    n_snapshots: int = 8,
    *,
    layout: str = "overlay",
    ax=None,
) -> Figure:
    """Arm outlines during the reach, each compartment coloured by its activation.

    Parameters
    ----------
    trajectory : the run to draw.
    n_snapshots : how many frames, spread evenly from t = 0 to the extension time (straightness
        >= 0.95; the whole run if the arm never straightens).
    layout : 'overlay' (default) draws all frames in one axis, later ones more opaque, each labelled
        with its time (Y05 Figs. 6C-D, 7A); 'panels' one small axis per frame.
    ax : draw into this axis ('overlay' only) instead of a new figure.
    """
    from ..parameters import ParameterError

    if layout not in ("overlay", "panels"):
        raise ParameterError(f"layout = {layout!r} is not allowed: use 'overlay' or 'panels'")
    idx = reach_indices(trajectory, n_snapshots)
    corners = ArmLayout(trajectory.n_segments).compartment_corners
    pts = trajectory.points
    norm = matplotlib.colors.Normalize(0.0, 1.0)
    cmap = plt.get_cmap(ACTIVATION_CMAP)
    lo, hi = pts[idx].reshape(-1, 2).min(0), pts[idx].reshape(-1, 2).max(0)
    pad = 0.05 * (hi - lo).max()
    aspect = (hi[1] - lo[1] + 2 * pad) / (hi[0] - lo[0] + 2 * pad)
    if layout == "panels":
        ncols = min(4, len(idx))
        nrows = int(np.ceil(len(idx) / ncols))
        fig, grid = plt.subplots(
            nrows,
            ncols,
            figsize=(3.4 * ncols, max(3.4 * aspect, 1.2) * nrows + 0.9),
            sharex=True,
            sharey=True,
            squeeze=False,
            layout="constrained",
        )
        for extra in grid.ravel()[len(idx) :]:
            extra.set_visible(False)
        axes = grid.ravel()[: len(idx)]
    else:
        # the axis is about 8 in wide; its height follows the data (equal axes, with the labels' margin on the
        # right), plus the title, x label and colourbar: no empty band between them
        drawn = (hi[1] - lo[1] + 2 * pad) / (hi[0] - lo[0] + 2 * pad + 0.12 * (hi[0] - lo[0]))
        size = (9.0, min(max(8.0 * drawn, 1.5), 9.0) + 1.9)
        fig, ax0 = (ax.figure, ax) if ax is not None else plt.subplots(figsize=size, layout="constrained")
        axes = [ax0] * len(idx)
    labels = []
    for k, (i, axk) in enumerate(zip(idx, axes, strict=True)):
        polys = pts[i][corners]
        coll = PolyCollection(
            polys,
            facecolors=cmap(norm(trajectory.activation[i])),
            edgecolors="k",
            linewidths=0.3,
            alpha=0.85 if layout == "panels" else 0.3 + 0.6 * (k + 1) / len(idx),
        )
        axk.add_collection(coll)
        if layout == "panels":
            axk.set_title(f"t = {trajectory.t[i]:.2f} s", fontsize=9)
        else:
            tip = 0.5 * (pts[i, -1] + pts[i, -2])
            labels.append(
                axk.annotate(
                    f"{trajectory.t[i]:.2f} s",
                    tip,
                    fontsize=8,
                    xytext=(6, 0),
                    textcoords="offset points",
                    va="center",
                    arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "0.4", "shrinkA": 0, "shrinkB": 1},
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
                )
            )
    for axk in np.atleast_1d(axes):
        axk.set_xlim(lo[0] - pad, hi[0] + pad + (0 if layout == "panels" else 0.12 * (hi[0] - lo[0])))
        axk.set_ylim(lo[1] - pad, hi[1] + pad)
        axk.set_aspect("equal")
    for axk in np.atleast_1d(axes):
        if layout != "panels" or axk.get_subplotspec().is_last_row():
            axk.set_xlabel("x [m]")
        if layout != "panels" or axk.get_subplotspec().is_first_col():
            axk.set_ylabel("y [m]")
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    if layout == "panels":
        fig.colorbar(sm, ax=list(np.atleast_1d(axes)), label="activation [-]", shrink=0.6)
    else:
        fig.colorbar(sm, ax=axes[0], label="activation [-]", location="bottom", shrink=0.5, aspect=40)
    from ..analysis import DEFAULT_STRAIGHTNESS_THRESHOLD, extension_time

    ext = trajectory.t[idx[-1]]
    straight = len(trajectory.t) > 1 and extension_time(trajectory) is not None
    until = "the run's end: never straight" if not straight else "the extension time"
    until += f" (straightness >= {DEFAULT_STRAIGHTNESS_THRESHOLD:g})"
    fig.suptitle(f"Arm snapshots, 0-{ext:.2f} s: up to {until}\n{run_title(trajectory)}", fontsize=10)
    if layout == "overlay" and ax is None:
        trim_height(fig, axes[0])
    if labels:
        fig.canvas.draw()  # the layout sets where the labels land
        separate_labels(axes[0], labels)
    return fig


def plot_bend_path(trajectory: Trajectory, bend: BendPoint | None = None, n_snapshots: int = 8) -> Figure:
    """The bend point's path in the plane drawn over arm snapshots (Y05 Figs. 7A-B).

    ``bend``: the bend point of ``trajectory`` (:func:`~octo_casadi.analysis.bend_point`); computed
    with the default settings if not given. Snapshots are spread over the time the bend exists
    (the whole run if it never does); a dot marks the bend in each.
    """
    bend = bend if bend is not None else bend_point(trajectory)
    present = np.flatnonzero(bend.present)
    span = present if present.size else np.arange(len(trajectory.t))
    idx = span[snapshot_indices(trajectory.t[span], n_snapshots)]
    corners = ArmLayout(trajectory.n_segments).compartment_corners
    pts = trajectory.points
    cmap, norm = plt.get_cmap(ACTIVATION_CMAP), matplotlib.colors.Normalize(0.0, 1.0)
    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    for k, i in enumerate(idx):
        ax.add_collection(
            PolyCollection(
                pts[i][corners],
                facecolors=cmap(norm(trajectory.activation[i])),
                edgecolors="k",
                linewidths=0.3,
                alpha=0.15 + 0.35 * (k + 1) / len(idx),
            )
        )
    path = bend.position[bend.present]
    if len(path):
        ax.plot(path[:, 0], path[:, 1], "-", color="k", lw=1.5, label="bend point path")
        marks = bend.position[idx][bend.present[idx]]
        ax.plot(marks[:, 0], marks[:, 1], "o", color="gold", mec="k", ms=5, zorder=5, label="bend at snapshot")
        ax.annotate(f"{bend.t[present[0]]:.2f} s", path[0], fontsize=8, xytext=(-4, 6), textcoords="offset points")
        ax.annotate(f"{bend.t[present[-1]]:.2f} s", path[-1], fontsize=8, xytext=(4, 6), textcoords="offset points")
        ax.legend(fontsize=8, loc="best")
    lo, hi = outline_limits(pts[idx], path)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x [m]", ylabel="y [m]", aspect="equal")
    dev = bend.path_deviation()
    ax.set_title(
        "Bend point path" + ("" if dev is None else f" (largest deviation from its chord: {100 * dev:.1f}% of it)")
    )
    return fig
