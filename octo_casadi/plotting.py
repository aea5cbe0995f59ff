"""Figures: functions that take data and return a matplotlib Figure (they never show it).

* :func:`plot_snapshots`: arm outlines over time coloured by activation (Y05 Figs. 6C-D, 7A).
* :func:`plot_muscle_curves`: the force-length and force-velocity curves as implemented (Y05 Fig. 4).
* :func:`plot_bend_path`: the bend point's path in the plane over arm snapshots (Y05 Fig. 7B).
* :func:`plot_bend_velocity`: the bend point's tangential velocity and position along the arm (Figs. 7C, 8).
* :func:`plot_activation`: segment activations as a segment x time image.
* :func:`plot_muscle_lengths`: muscle lengths over time as fractions of l0, per muscle group.
* :func:`animate_trajectory`: the movement as a GIF (or MP4 with ffmpeg), written atomically.
* :func:`plot_kind`: one of :data:`PLOT_KINDS` by name (``Trajectory.plot``, ``octo-arm plot --kind``).
"""

from __future__ import annotations

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .analysis import BendPoint, MuscleLengths, bend_point  # noqa: E402
from .model.layout import ArmLayout  # noqa: E402
from .model.muscles import active_force_length, force_velocity, passive_force_length  # noqa: E402
from .parameters import MuscleParameters  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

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

ACTIVATION_CMAP = "coolwarm"
"""Blue for segments not yet activated, red for fully activated ones (as in Y05 Fig. 6)."""


def snapshot_indices(t: np.ndarray, n_snapshots: int) -> np.ndarray:
    """Indices of ``n_snapshots`` output times spread evenly over the run."""
    _check_snapshot_count(n_snapshots)
    return np.unique(np.round(np.linspace(0, len(t) - 1, n_snapshots)).astype(int))


def run_title(trajectory: Trajectory) -> str:
    """The run's parameters in one line (muscle model, segments, wave, front, shear viscosity, status)."""
    meta = trajectory.metadata
    parts = []
    params = meta.get("params") if isinstance(meta.get("params"), dict) else {}
    if "muscle" in params:
        parts.append(f"{params['muscle'].get('model', '?')} muscles")
    parts.append(f"{trajectory.n_segments} segments")
    wave = (meta.get("activation") or {}).get("wave") if isinstance(meta.get("activation"), dict) else None
    if isinstance(wave, dict):
        parts.append(f"ac_a {wave.get('ac_a', float('nan')):g}, ac_t {wave.get('ac_t', float('nan')):g} s")
        parts.append(f"{wave.get('profile', '?')} front")
    elif isinstance(meta.get("activation"), dict):
        parts.append(f"{meta['activation'].get('kind', 'custom')} activation")
    shear = params.get("muscle", {}).get("shear_viscosity", 0.0) if params else 0.0
    if shear:
        parts.append(f"shear viscosity {shear:g} N s/m$^2$")
    if trajectory.status != "success":
        parts.append(f"{trajectory.status} at {trajectory.t[-1]:.3g} s")
    return ", ".join(parts)


def _check_snapshot_count(n_snapshots: int) -> None:
    """Refuse a frame count that is not a count >= 1 (0 would draw an empty figure without a word)."""
    if isinstance(n_snapshots, bool) or not isinstance(n_snapshots, int | np.integer) or n_snapshots < 1:
        from .parameters import ParameterError

        raise ParameterError(f"n_snapshots = {n_snapshots!r} is out of range: use an integer >= 1")


def _reach_indices(trajectory: Trajectory, n_snapshots: int) -> np.ndarray:
    """``n_snapshots`` output times from 0 to the extension time (Y05 Fig. 7A shows the reach, not the
    straight arm after it), or over the whole run if the arm never straightens."""
    from .analysis import extension_time

    _check_snapshot_count(n_snapshots)
    ext = extension_time(trajectory) if len(trajectory.t) > 1 else None
    last = len(trajectory.t) - 1 if ext is None else int(np.searchsorted(trajectory.t, ext - 1e-12))
    return np.unique(np.round(np.linspace(0, last, n_snapshots)).astype(int))


def _text_box(label, renderer):
    """The label's own text box on the canvas (an annotation's extent would include its leader line)."""
    return matplotlib.text.Text.get_window_extent(label, renderer).expanded(1.08, 1.25)


def _separate_labels(ax, labels: list, max_tries: int = 60) -> None:
    """Shift annotation labels up or down (alternately, further each try) until no two overlap on the canvas."""
    renderer = ax.figure.canvas.get_renderer()
    placed = []
    for label in labels:
        x0, y0 = label.xyann
        step = _text_box(label, renderer).height * 72.0 / ax.figure.dpi
        for k in range(max_tries):
            shift = (k + 1) // 2 * step * (1 if k % 2 else -1)
            label.xyann = (x0, y0 + shift)
            box = _text_box(label, renderer)
            if not any(box.overlaps(other) for other in placed):
                break
        placed.append(_text_box(label, renderer))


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
    from .parameters import ParameterError

    if layout not in ("overlay", "panels"):
        raise ParameterError(f"layout = {layout!r} is not allowed: use 'overlay' or 'panels'")
    idx = _reach_indices(trajectory, n_snapshots)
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
    from .analysis import DEFAULT_STRAIGHTNESS_THRESHOLD, extension_time

    ext = trajectory.t[idx[-1]]
    straight = len(trajectory.t) > 1 and extension_time(trajectory) is not None
    until = "the run's end: never straight" if not straight else "the extension time"
    until += f" (straightness >= {DEFAULT_STRAIGHTNESS_THRESHOLD:g})"
    fig.suptitle(f"Arm snapshots, 0-{ext:.2f} s: up to {until}\n{run_title(trajectory)}", fontsize=10)
    if layout == "overlay" and ax is None:
        _trim_height(fig, axes[0])
    if labels:
        fig.canvas.draw()  # the layout sets where the labels land
        _separate_labels(axes[0], labels)
    return fig


def plot_muscle_curves(muscle: MuscleParameters | None = None) -> Figure:
    """Force-length (active, passive, total) and force-velocity curves of both muscle models (Y05 Fig. 4).

    Forces are normalised to the peak active force, lengths to l0, velocities to vmax.
    The linear model is drawn as its fully activated and passive lines through l_rest.
    """
    muscle = muscle or MuscleParameters()
    nl, lin = muscle.nonlinear, muscle.linear
    x = ca.SX.sym("x")
    fl = ca.Function("fl", [x], [active_force_length(x, nl), passive_force_length(x, nl), force_velocity(x, nl)])
    lam = np.linspace(0.3, 1.7, 400)
    fa, fp, _ = (np.asarray(v).ravel() for v in fl(lam))
    vs = np.linspace(-1.5, 1.5, 400)
    fv = np.asarray(fl(vs)[2]).ravel()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    ax = axes[0]
    ax.plot(lam, fa, label="active $F_a$")
    ax.plot(lam, fp, label="passive $F_p$")
    ax.plot(lam, fa + fp, "k--", label="total")
    ax.axvline(muscle.relaxed_length_ratio, color="grey", lw=0.8, ls=":")
    ax.text(muscle.relaxed_length_ratio, 1.45, " relaxed", fontsize=8, color="grey")
    ax.set(xlabel="$l / l_0$ [-]", ylabel="force / peak active force [-]", title="A: nonlinear force-length")
    ax.set_ylim(-0.05, 1.6)
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(vs, fv)
    ax.axvspan(vs[0], 0.0, color="0.93", zorder=0)
    ax.text(0.03, 0.95, "shortening\n(v < 0)", transform=ax.transAxes, va="top", fontsize=8)
    ax.text(0.97, 0.05, "lengthening\n(v > 0)", transform=ax.transAxes, ha="right", fontsize=8)
    ax.set(
        xlabel="$v / v_{max}$ [-], v = dl/dt, $v_{max}$ in $l_0$/s",
        ylabel="$F_v$ = active force / isometric active force [-]",
        title="B: force-velocity",
    )
    ax = axes[2]
    rest = lin.rest_length_ratio
    # stiffness per strain, normalised to sigma_max; strain is per relaxed length l_r = relaxed_ratio l0 (Y05 Eq. 11)
    sigma = muscle.nonlinear.max_stress
    per_l0 = 1.0 / muscle.relaxed_length_ratio if lin.stiffness_length == "relaxed" else 1.0
    ax.plot(lam, fa + fp, "k--", lw=0.8, label="nonlinear total")
    ax.plot(lam, fp, color="C1", lw=0.8, alpha=0.6, label="nonlinear passive")
    ax.plot(
        lam, (lin.active_stiffness + lin.passive_stiffness) / sigma * per_l0 * (lam - rest), "C0", label="linear, a = 1"
    )
    ax.plot(lam, lin.passive_stiffness / sigma * per_l0 * (lam - rest), "C1", label="linear, a = 0")
    ax.set(xlabel="$l / l_0$ [-]", ylabel="force / peak active force [-]", title="C: linear model", ylim=(-0.05, 1.6))
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure_format(path) -> str:
    """The image format named by a file's extension; ParameterError if matplotlib cannot write it."""
    from .parameters import ParameterError

    fmt = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    supported = sorted(matplotlib.figure.Figure().canvas.get_supported_filetypes())
    if fmt not in supported:
        raise ParameterError(
            f"figure file {str(path)!r} has no known image extension: use one of {', '.join(supported)}"
        )
    return fmt


FIGURE_DPI = 120
"""Default resolution of raster figures [dots per inch] (screen and docs; journals ask for 300, see ``--dpi``)."""


def check_dpi(dpi: float) -> None:
    """Refuse a resolution outside 10-1200 dots per inch, naming ``--dpi``."""
    from .parameters import ParameterError

    if not 10 <= dpi <= 1200:
        raise ParameterError(f"--dpi = {dpi!r} is out of range: use a number >= 10 and <= 1200 (journals: 300)")


def save_figure(fig: Figure, path, dpi: float = FIGURE_DPI) -> None:
    """Save a figure atomically (format from the extension) at ``dpi`` dots per inch (raster formats) and close it."""
    from .trajectory import atomic_write

    try:
        check_dpi(dpi)
        fmt = figure_format(path)
    except Exception:
        plt.close(fig)
        raise

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=fmt)

    atomic_write(path, write)
    plt.close(fig)


def _emptiest_corner(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    """The corner of the box ``lo``-``hi`` that the arm visits least over ``points`` (T, N, 2), for a
    legend that does not hide it (the upper left holds the animation's clock)."""
    xy = (points.reshape(-1, 2) - lo) / np.maximum(hi - lo, 1e-12)  # [0, 1] across the axis
    corners = {"lower left": (0, 0), "lower right": (1, 0), "upper right": (1, 1)}

    def visits(corner: tuple[int, int]) -> int:
        near_x = xy[:, 0] <= 0.35 if corner[0] == 0 else xy[:, 0] >= 0.65
        near_y = xy[:, 1] <= 0.3 if corner[1] == 0 else xy[:, 1] >= 0.7
        return int(np.count_nonzero(near_x & near_y))

    return min(corners, key=lambda name: visits(corners[name]))


def _trim_height(fig: Figure, ax) -> None:
    """Shorten ``fig`` by the height its equal-aspect axis ``ax`` leaves empty in its slot (the band
    the layout would otherwise put between the title and the axis)."""
    for _ in range(2):  # the layout is redone at the new height; twice is enough to settle
        fig.canvas.draw()
        slot, box = ax.get_position(original=True), ax.get_position()
        spare = (slot.height - box.height) * fig.get_figheight()  # [in]
        if spare < 0.05:
            return
        fig.set_figheight(fig.get_figheight() - 0.95 * spare)


def _outline_limits(points: np.ndarray, extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    xy = points.reshape(-1, 2)
    if extra is not None and np.isfinite(extra).any():
        xy = np.vstack([xy, extra[np.all(np.isfinite(extra), axis=1)]])
    lo, hi = xy.min(0), xy.max(0)
    pad = 0.05 * float((hi - lo).max() or 1.0)
    return lo - pad, hi + pad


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
    lo, hi = _outline_limits(pts[idx], path)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x [m]", ylabel="y [m]", aspect="equal")
    dev = bend.path_deviation()
    ax.set_title(
        "Bend point path" + ("" if dev is None else f" (largest deviation from its chord: {100 * dev:.1f}% of it)")
    )
    return fig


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


def plot_amplitude_curve(rows: list[dict], free_rows: list[dict] | None = None) -> Figure:
    """Minimal amplitude a* against target reach time T* (one marker per solved point).

    ``rows`` (and optionally ``free_rows``, the curve with ac_t optimised too) are the
    points' result dicts; infeasible targets are drawn as crosses at the top axis.
    """
    fig, ax = plt.subplots(figsize=(5.0, 3.6), constrained_layout=True)
    for data, label, style in ((rows, "ac_t fixed" if free_rows else "a*", "o-"), (free_rows, "ac_t optimised", "s--")):
        if not data:
            continue
        ok = [r for r in data if r.get("status") in ("optimal", "passive") and r.get("ac_a") is not None]
        ax.plot([r["target_time"] for r in ok], [r["ac_a"] for r in ok], style, label=label)
        bad = [r for r in data if r.get("status") == "infeasible"]
        if bad:
            ax.plot([r["target_time"] for r in bad], [1.0] * len(bad), "x", color="C3", label="not reachable")
    ax.set_xlabel("target reach time T* [s]")
    ax.set_ylabel("minimal amplitude ac_a [-]")
    ax.set_ylim(bottom=0.0)
    ax.legend()
    return fig


def animation_writer(path, fps: float):
    """The matplotlib writer for an animation file: Pillow for .gif, ffmpeg for .mp4 (if on PATH)."""
    import shutil

    from matplotlib import animation

    suffix = str(path).rsplit(".", 1)[-1].lower() if "." in str(path) else ""
    if suffix == "gif":
        return animation.PillowWriter(fps=fps)
    if suffix == "mp4":
        if shutil.which("ffmpeg") is None:
            raise ValueError(f"{str(path)!r}: writing .mp4 needs ffmpeg on PATH; use a .gif")
        return animation.FFMpegWriter(fps=fps)
    raise ValueError(f"{str(path)!r}: an animation is written as .gif (or .mp4 with ffmpeg on PATH)")


def playback_speed(trajectory: Trajectory, fps: float, every: int = 1) -> float:
    """How fast an animation plays relative to real time: simulated seconds per second of playback [-]
    (1 is real time, 0.2 five times slower)."""
    step = float(np.median(np.diff(trajectory.t))) if len(trajectory.t) > 1 else 0.0
    return fps * every * step


MAX_GIF_FPS = 25.0
"""Fastest frame rate :func:`frames_for_speed` picks (a GIF's delays are whole hundredths of a second;
browsers slow down anything under 0.02 s)."""


def gif_frame_rate(fps: float) -> float:
    """The frame rate [1/s] a GIF written at ``fps`` plays at: its frame delays are whole hundredths
    of a second, and browsers slow anything under 0.02 s down to 0.1 s, so at most 50 frames/s."""
    return 100.0 / max(2, round(100.0 / fps))


def frames_for_speed(trajectory: Trajectory, speed: float) -> tuple[float, int]:
    """``(fps, every)`` that play ``trajectory`` at ``speed`` times real time (1: real time), at most
    :data:`MAX_GIF_FPS` frames/s and with a frame delay of whole hundredths of a second, so the
    stated speed is the one a GIF plays at (:func:`playback_speed` gives it exactly)."""
    from .parameters import ParameterError

    if not speed > 0:
        raise ParameterError(f"--speed = {speed!r} is out of range: use a number > 0 (1: real time)")
    step = float(np.median(np.diff(trajectory.t))) if len(trajectory.t) > 1 else 0.01
    every = 1
    while True:
        delay = max(1, round(100.0 * every * step / speed))  # [1/100 s]
        if 100.0 / delay <= MAX_GIF_FPS or every >= len(trajectory.t):
            return 100.0 / delay, every
        every += 1


def _rendered_frames(trajectory: Trajectory, frames: np.ndarray, bend: BendPoint, fps: float, every: int, dpi: int):
    """Yield each frame as an (H, W, 3) uint8 array: the static parts (axes, colourbar, title) are drawn
    once, then per frame only the arm, the bend point and the clock are drawn over a copy of them (blitting)."""
    corners = ArmLayout(trajectory.n_segments).compartment_corners
    pts = trajectory.points
    cmap, norm = plt.get_cmap(ACTIVATION_CMAP), matplotlib.colors.Normalize(0.0, 1.0)
    lo, hi = _outline_limits(pts)
    height = 8.0 * (hi[1] - lo[1]) / (hi[0] - lo[0])
    fig, ax = plt.subplots(figsize=(9.0, min(max(height, 2.5), 9.0) + 2.0), dpi=dpi, layout="constrained")
    try:
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x [m]", ylabel="y [m]")
        ax.set_aspect("equal", adjustable="box")
        speed = playback_speed(trajectory, fps, every)
        how = "real time" if abs(speed - 1) < 1e-9 else f"{speed:.2g} x real time"
        ax.set_title(f"{run_title(trajectory)}\nplayback {how} ({fps:g} frames/s)", fontsize=10)
        fig.colorbar(
            matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap),
            ax=ax,
            label="activation [-]",
            location="bottom",
            shrink=0.5,
            aspect=40,
        )
        coll = PolyCollection(pts[0][corners], edgecolors="k", linewidths=0.4, animated=True)
        ax.add_collection(coll)
        (trail,) = ax.plot([], [], "-", color="k", lw=1.0, animated=True, label="bend point path")
        (dot,) = ax.plot([], [], "o", color="gold", mec="k", ms=7, zorder=5, animated=True, label="bend point")
        ax.legend(handles=[trail, dot], loc=_emptiest_corner(pts[frames], lo, hi), fontsize=8)
        clock = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=11, animated=True)
        _trim_height(fig, ax)  # every frame has this size: no empty band above the title
        canvas = fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for i in frames:
            canvas.restore_region(background)
            coll.set_verts(pts[i][corners])
            coll.set_facecolor(cmap(norm(trajectory.activation[i])))
            seen = bend.present[: i + 1]
            trail.set_data(bend.position[: i + 1][seen, 0], bend.position[: i + 1][seen, 1])
            shown = bend.position[i : i + 1] if bend.present[i] else np.empty((0, 2))
            dot.set_data(shown[:, 0], shown[:, 1])
            clock.set_text(f"t = {trajectory.t[i]:.2f} s")
            for artist in (coll, trail, dot, clock):
                ax.draw_artist(artist)
            yield np.asarray(canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)


def _write_gif(frames, tmp: str, fps: float) -> None:
    """Frames to a GIF with one palette (taken from the first frame, which holds every static colour)."""
    from PIL import Image

    images = []
    palette = None
    for rgb in frames:
        image = Image.fromarray(rgb)
        if palette is None:
            palette = image.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        images.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
    duration = 10 * round(100.0 / gif_frame_rate(fps))  # [ms], whole 1/100 s: what a GIF stores
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)


def _write_mp4(frames, tmp: str, fps: float) -> None:
    """Frames to an H.264 MP4 through ffmpeg's standard input (raw RGB)."""
    import shutil
    import subprocess

    proc = None
    try:
        for rgb in frames:
            if proc is None:
                h, w = rgb.shape[:2]
                cmd = [shutil.which("ffmpeg") or "ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo"]
                cmd += ["-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-"]
                cmd += ["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-f", "mp4", tmp]
                proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
            proc.stdin.write(rgb.tobytes())
    finally:
        if proc is not None:
            proc.stdin.close()
            if proc.wait() != 0:
                raise OSError(f"ffmpeg failed writing {tmp} (status {proc.returncode})")


def animate_trajectory(
    trajectory: Trajectory,
    path,
    *,
    fps: float = 20.0,
    every: int = 1,
    bend: BendPoint | None = None,
    progress: bool = True,
    dpi: int = 90,
):
    """Write the movement as an animation, atomically: arm outline coloured by activation, the bend point
    (``bend``, computed if not given) and its path so far, one frame per ``every`` output times; the title
    gives the run's parameters and the playback speed relative to real time (:func:`playback_speed`).

    ``path`` ends in .gif (Pillow) or .mp4 (ffmpeg, if on PATH); a tqdm bar counts the frames unless
    ``progress`` is False. Returns the path.
    """
    from pathlib import Path

    from tqdm import tqdm

    from .trajectory import atomic_write

    if every < 1:
        raise ValueError(f"every = {every!r} is out of range: use an integer >= 1")
    if not fps > 0:
        raise ValueError(f"fps = {fps!r} is out of range: use a number > 0")
    animation_writer(path, fps)  # refuses an unknown suffix, or .mp4 without ffmpeg
    bend = bend if bend is not None else bend_point(trajectory)
    frames = np.arange(0, len(trajectory.t), every)
    mp4 = str(path).lower().endswith(".mp4")
    if not mp4:
        fps = gif_frame_rate(fps)  # the title states the rate the GIF plays at
    with tqdm(total=len(frames), desc="octo-arm animate", unit="frame", disable=not progress) as bar:

        def counted():
            for rgb in _rendered_frames(trajectory, frames, bend, fps, every, dpi):
                bar.update(1)
                yield rgb

        atomic_write(path, lambda tmp: (_write_mp4 if mp4 else _write_gif)(counted(), tmp, fps))
    return Path(path)


PLOT_KINDS = ("snapshots", "bend-path", "velocity", "activation", "muscle-lengths")
"""The figures :func:`plot_kind` draws of one run (``octo-arm plot --kind``)."""


def plot_kind(trajectory: Trajectory, kind: str, *, n_snapshots: int = 8, bend_options: dict | None = None) -> Figure:
    """One of :data:`PLOT_KINDS` of ``trajectory``; ``bend_options`` go to :func:`~octo_casadi.analysis.bend_point`."""
    from .analysis import muscle_lengths
    from .parameters import ParameterError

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
