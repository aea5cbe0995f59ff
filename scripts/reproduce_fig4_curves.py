"""Y05 Fig. 4: the muscle curves as implemented (nonlinear F_a, F_p, F_v; the linear model's lines).

Writes docs/figures/reproduction/fig4_curves.png and docs/reproduction/fig4_curves.json (the
curves' landmark values, to set against Y05's text: F_a peaks at l0, active and passive force
vanish at 0.4 l0 in the linear fit, inactive muscle resists pulling only beyond the relaxed
length 0.8 l0, vmax = 10 l0/s, T_total = 1.34e5 N/m^2). The curves are cheap: --quick changes nothing.
"""

from __future__ import annotations

import sys

import _repro
import casadi as ca
import numpy as np

from octo_casadi.cli import run_guarded
from octo_casadi.model.muscles import FV_MAX, active_force_length, force_velocity, passive_force_length
from octo_casadi.parameters import MuscleParameters
from octo_casadi.plotting import plot_muscle_curves


def landmarks(muscle: MuscleParameters) -> dict:
    nl, lin = muscle.nonlinear, muscle.linear
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [active_force_length(x, nl), passive_force_length(x, nl), force_velocity(x, nl)])
    lam = np.linspace(0.2, 2.0, 3601)
    fa, fp, _ = (np.asarray(v).ravel() for v in f(lam))
    total = fa + fp

    def at(value: float) -> dict:
        a, p, _ = (float(np.asarray(v).ravel()[0]) for v in f(value))
        return {"F_a": a, "F_p": p}

    per_l0 = 1.0 / muscle.relaxed_length_ratio if lin.stiffness_length == "relaxed" else 1.0
    return {
        "F_a_peak_length": float(lam[np.argmax(fa)]),
        "F_a_zero_below": float(lam[np.flatnonzero(fa > 0)[0]]),
        "F_a_zero_above": float(lam[np.flatnonzero(fa > 0)[-1]]),
        "F_p_onset": float(lam[np.flatnonzero(fp > 0)[0]]),
        "values": {str(v): at(v) for v in (0.4, 0.7, 0.8, 1.0, 1.1, 1.2, 1.5)},
        "total_min_after_peak": float(total[lam > 1.0].min()),
        "F_v": {str(v): float(np.asarray(f(v)[2]).ravel()[0]) for v in (-1.0, -0.5, 0.0, 0.5, 0.8, 1.0)},
        "F_v_plateau": FV_MAX,
        "linear_total_stiffness": lin.active_stiffness + lin.passive_stiffness,
        "linear_rest_length": lin.rest_length_ratio,
        "linear_force_at_l0_over_peak_active": (lin.active_stiffness + lin.passive_stiffness)
        / nl.max_stress
        * per_l0
        * (1.0 - lin.rest_length_ratio),
        "linear_stiffness_length": lin.stiffness_length,
    }


def family(muscle: MuscleParameters) -> dict:
    """Landmarks of every member of the curve family (``active_curve``, ``passive_curve``; docs/model.md)."""
    out = {}
    fields = type(muscle.nonlinear).__dataclass_fields__
    for name in ("active_curve", "passive_curve"):
        for choice in fields[name].metadata["choices"]:
            member = muscle.replace(nonlinear=muscle.nonlinear.replace(**{name: choice}))
            marks = landmarks(member)
            keep = ("F_a_peak_length", "F_a_zero_below", "F_a_zero_above") if name == "active_curve" else ("F_p_onset",)
            part = "F_a" if name == "active_curve" else "F_p"
            out[f"{name}={choice}"] = {
                **{k: marks[k] for k in keep},
                "values": {x: v[part] for x, v in marks["values"].items()},
            }
    return out


def plot_family(muscle: MuscleParameters):
    """F_a and F_p of every member over 0.3-1.8 l0 (two panels)."""
    import matplotlib.pyplot as plt

    x = ca.DM(np.linspace(0.3, 1.8, 301))
    fig, (ax_a, ax_p) = plt.subplots(1, 2, figsize=(9, 3.5), constrained_layout=True)
    fields = type(muscle.nonlinear).__dataclass_fields__
    for choice in fields["active_curve"].metadata["choices"]:
        nl = muscle.nonlinear.replace(active_curve=choice)
        ax_a.plot(np.asarray(x).ravel(), np.asarray(active_force_length(x, nl)).ravel(), label=choice)
    for choice in fields["passive_curve"].metadata["choices"]:
        nl = muscle.nonlinear.replace(passive_curve=choice)
        ax_p.plot(np.asarray(x).ravel(), np.asarray(passive_force_length(x, nl)).ravel(), label=choice)
    for ax, title in ((ax_a, "active F_a"), (ax_p, "passive F_p")):
        ax.set_xlabel("l / l0")
        ax.set_title(title)
        ax.axvline(muscle.relaxed_length_ratio, color="grey", lw=0.8, ls=":")
        ax.legend()
    ax_a.set_ylabel("force / peak active force")
    ax_p.set_ylim(0, 2)
    return fig


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    muscle = MuscleParameters()
    figure = _repro.save(plot_muscle_curves(muscle), args.fig_dir, "fig4_curves", args.quick)
    data = {
        "paper": {
            "F_a_peak_length": 1.0,
            "linear_zero_force_length": 0.4,
            "passive_onset": 0.8,
            "vmax_l0_per_s": 10.0,
            "T_total": 1.34e5,
        },
        "ours": landmarks(muscle),
        "family": family(muscle),
        "figure": figure,
        "family_figure": _repro.save(plot_family(muscle), args.fig_dir, "fig4_curve_family", args.quick),
    }
    path = _repro.write_json(args.json_dir, "fig4_curves", data, args.quick)
    print(f"Fig. 4 curves -> {figure}, {path}")
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig4_curves", lambda: main(sys.argv[1:])))
