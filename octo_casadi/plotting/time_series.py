"""Quantities of one run over time: the bend point's tangential velocity and position (Y05 Figs. 7C, 8),
the segment activations, and the muscle lengths per group."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..analysis import BendPoint, MuscleLengths
from ..trajectory import Trajectory
from .figures import ACTIVATION_CMAP, run_title


def plot_bend_velocity(bend: BendPoint) -> Figure:
    """Tangential velocity of the bend point over time (Y05 footnote 8, Figs. 7C, 8) and its position along the arm."""
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, height_ratios=(2, 1), layout="constrained")
    ax.plot(bend.t, bend.velocity, color="C0")
    t_end = bend.propagation_start_time  # the peak's own rule (BendPoint.peak_velocity), not a second copy
    if t_end is not None and t_end > bend.t[0]:
        for a in (ax, ax2):
            a.axvspan(bend.t[0], t_end, color="0.88", zorder=0, lw=0)
        ax.legend(
            handles=[matplotlib.patches.Patch(color="0.88", label="initial settling (V_tan falling): not counted")],
            loc="upper right",
            fontsize=8,
            title="peak searched after it (docs/analysis.md)",
            title_fontsize=7,
        )
    if bend.peak_velocity is not None:
        ax.plot([bend.peak_velocity_time], [bend.peak_velocity], "o", color="C3")
        late = bend.peak_velocity_time > 0.6 * bend.t[-1]  # then the label goes left of the dot
        ax.annotate(
            f"peak {bend.peak_velocity:.3f} m/s at {bend.peak_velocity_time:.2f} s",
            (bend.peak_velocity_time, bend.peak_velocity),
            fontsize=8,
            xytext=(-6 if late else 6, 4),
            textcoords="offset points",
            ha="right" if late else "left",
        )
    for a in (ax, ax2):
        if bend.disappear_time is not None:
            a.axvline(bend.disappear_time, color="grey", ls=":", lw=1)
    if bend.disappear_time is not None:  # inside the lower panel, left of the line: the bend is near the tip then
        ax2.text(
            bend.disappear_time,
            0.04,
            "bend gone ",
            transform=ax2.get_xaxis_transform(),
            ha="right",
            va="bottom",
            fontsize=8,
            color="0.4",
        )
    ax.set(ylabel="$V_{tan}$ [m/s]", title=f"Bend point tangential velocity (Savitzky-Golay, {bend.window} samples)")
    top = np.nanmax(bend.velocity) if np.isfinite(bend.velocity).any() else 1.0
    ax.set_ylim(0.0, 1.15 * top)  # headroom for the peak's label and the legend above the curve
    ax2.plot(bend.t, bend.fraction, color="C1")
    ax2.set(xlabel="t [s]", ylabel="position / arm length [-]", ylim=(0.0, 1.0))
    return fig


def plot_activation(trajectory: Trajectory, bend: BendPoint | None = None) -> Figure:
    """Segment activations as an image, segment (1 = base) against time; the bend's position drawn over it if given."""
    n = trajectory.n_segments
    t = trajectory.t
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    dt = (t[-1] - t[0]) / max(len(t) - 1, 1)
    im = ax.imshow(
        np.asarray(trajectory.activation).T,
        origin="lower",
        aspect="auto",
        extent=(t[0] - dt / 2, t[-1] + dt / 2, 0.5, n + 0.5),
        cmap=ACTIVATION_CMAP,
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )
    if bend is not None and bend.present.any():
        ax.plot(bend.t, 0.5 + n * bend.fraction, color="k", lw=1.2, label="bend point")
        ax.legend(fontsize=8, loc="upper left")
    fig.colorbar(im, ax=ax, label="activation [-]")
    ax.yaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True, min_n_ticks=2))
    ax.set(xlabel="t [s]", ylabel="segment [1 = base]", title=f"Activation\n{run_title(trajectory)}")
    return fig


PAPER_MUSCLE_RANGE = (0.7, 1.1)
"""Y05 DISCUSSION: muscle lengths 'usually remain between 0.7 l0 and 1.1 l0' (drawn for reference)."""


def plot_muscle_lengths(lengths: MuscleLengths) -> Figure:
    """Muscle lengths over time as fractions of l0, one panel per group: min-max and 5-95% bands over the
    group's muscles at each time, and the median; the 0.7-1.1 l0 range of Y05 shaded."""
    groups = ("longitudinal_dorsal", "longitudinal_ventral", "transverse")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True, layout="constrained")
    for ax, name in zip(axes, groups, strict=True):
        x = lengths.group(name)
        ax.axhspan(*PAPER_MUSCLE_RANGE, color="0.9", zorder=0, label="Y05: 0.7-1.1 $l_0$")
        ax.fill_between(lengths.t, x.min(1), x.max(1), color="C0", alpha=0.2, lw=0, label="min-max")
        ax.fill_between(lengths.t, *np.percentile(x, (5, 95), axis=1), color="C0", alpha=0.4, lw=0, label="5-95%")
        ax.plot(lengths.t, np.median(x, axis=1), color="C0", label="median")
        ax.set(title=name.replace("_", " "), xlabel="t [s]")
    axes[0].set_ylabel("$l / l_0$ [-]")
    axes[0].legend(fontsize=8, loc="lower right")
    return fig
