"""Curves of the model and of its optimal control, not of one run: the muscle laws as implemented
(Y05 Fig. 4) and the minimal amplitude against the target reach time (Y05 part II)."""

from __future__ import annotations

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..model.muscles import active_force_length, force_velocity, passive_force_length
from ..parameters import MuscleParameters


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
