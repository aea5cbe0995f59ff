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
        "figure": figure,
    }
    path = _repro.write_json(args.json_dir, "fig4_curves", data, args.quick)
    print(f"Fig. 4 curves -> {figure}, {path}")
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig4_curves", lambda: main(sys.argv[1:])))
