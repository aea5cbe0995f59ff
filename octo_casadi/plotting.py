"""Figures: functions that take data and return a matplotlib Figure (they never show it).

* :func:`plot_snapshots`: arm outlines over time coloured by activation (Y05 Figs. 6C-D, 7A).
* :func:`plot_muscle_curves`: the force-length and force-velocity curves as implemented (Y05 Fig. 4).
"""

from __future__ import annotations

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .model.layout import ArmLayout  # noqa: E402
from .model.muscles import active_force_length, force_velocity, passive_force_length  # noqa: E402
from .parameters import MuscleParameters  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

__all__ = ["plot_muscle_curves", "plot_snapshots", "save_figure"]

ACTIVATION_CMAP = "coolwarm"
"""Blue for segments not yet activated, red for fully activated ones (as in Y05 Fig. 6)."""


def snapshot_indices(t: np.ndarray, n_snapshots: int) -> np.ndarray:
    """Indices of ``n_snapshots`` output times spread evenly over the run."""
    return np.unique(np.round(np.linspace(0, len(t) - 1, n_snapshots)).astype(int))


def plot_snapshots(
    trajectory: Trajectory,
    n_snapshots: int = 6,
    *,
    layout: str = "overlay",
    ax=None,
) -> Figure:
    """Arm outlines at evenly spaced times, each compartment coloured by its activation.

    Parameters
    ----------
    trajectory : the run to draw.
    n_snapshots : how many frames.
    layout : 'overlay' draws all frames in one panel (Y05 Fig. 7A); 'panels' one per frame (Fig. 6C-D).
    """
    idx = snapshot_indices(trajectory.t, n_snapshots)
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
            figsize=(3.4 * ncols, (3.4 * aspect + 0.7) * nrows + 0.6),
            sharex=True,
            sharey=True,
            squeeze=False,
            layout="constrained",
        )
        for extra in grid.ravel()[len(idx) :]:
            extra.set_visible(False)
        axes = grid.ravel()[: len(idx)]
    else:
        fig, ax0 = (ax.figure, ax) if ax is not None else plt.subplots(figsize=(7, 5))
        axes = [ax0] * len(idx)
    for k, (i, axk) in enumerate(zip(idx, axes, strict=True)):
        polys = pts[i][corners]
        coll = PolyCollection(
            polys,
            facecolors=cmap(norm(trajectory.activation[i])),
            edgecolors="k",
            linewidths=0.3,
            alpha=0.85 if layout == "panels" else 0.35 + 0.65 * (k + 1) / len(idx),
        )
        axk.add_collection(coll)
        if layout == "panels":
            axk.set_title(f"t = {trajectory.t[i]:.2f} s", fontsize=9)
        else:
            tip = 0.5 * (pts[i, -1] + pts[i, -2])
            axk.annotate(f"{trajectory.t[i]:.2f} s", tip, fontsize=7, xytext=(3, 3), textcoords="offset points")
    for axk in np.atleast_1d(axes):
        axk.set_xlim(lo[0] - pad, hi[0] + pad)
        axk.set_ylim(lo[1] - pad, hi[1] + pad)
        axk.set_aspect("equal")
    for axk in np.atleast_1d(axes):
        if layout != "panels" or axk.get_subplotspec().is_last_row():
            axk.set_xlabel("x [m]")
        if layout != "panels" or axk.get_subplotspec().is_first_col():
            axk.set_ylabel("y [m]")
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=list(np.atleast_1d(axes)) if layout == "panels" else axes[0], label="activation", shrink=0.6)
    fig.suptitle(
        "Arm snapshots"
        + (f" ({trajectory.metadata['params']['muscle']['model']} muscles)" if "params" in trajectory.metadata else "")
    )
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
    ax.set(xlabel="$l / l_0$", ylabel="force / peak active force", title="A: nonlinear force-length", ylim=(-0.05, 1.6))
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(vs, fv)
    ax.set(xlabel="$v / v_{max}$", ylabel="$F_v$", title="B: force-velocity")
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
    ax.set(xlabel="$l / l_0$", title="C: linear model", ylim=(-0.05, 1.6))
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path) -> None:
    """Save a figure atomically and close it."""
    from .trajectory import atomic_write

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format=str(path).rsplit(".", 1)[-1])

    atomic_write(path, write)
    plt.close(fig)
