"""Y05 RESULTS 'Drag force': tangential vs perpendicular drag integrated over the standard reach.

Y05: "the total tangential and perpendicular drag forces integrated over the entire simulated
reaching movement ... have almost the same magnitude". We report both readings of "integrated":
the time integral of the summed force magnitudes [N s] and the work [J], over the whole run and
until the bend has gone (the reach proper), and the drag power over time
(docs/figures/reproduction/drag_balance.png). Standard reach, 20 segments, 1.5 s (--quick: 16
segments, 1.2 s).
"""

from __future__ import annotations

import sys

import _repro
import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import trapezoid

import octo_casadi as oc
from octo_casadi.analysis import bend_point, drag_work
from octo_casadi.cli import run_guarded


def balance(traj: oc.Trajectory) -> dict:
    dw = drag_work(traj)
    bend = bend_point(traj)
    t = dw.t
    end = bend.disappear_time if bend.disappear_time is not None else float(t[-1])
    upto = t <= end + 1e-12

    def integral(part: str, mask) -> float:
        f = np.asarray(getattr(dw, f"force_{part}"))
        mags = np.linalg.norm(f.reshape(len(t), -1, 2), axis=2).sum(axis=1)
        return float(trapezoid(mags[mask], t[mask]))

    def work(part: str, mask) -> float:
        p = np.asarray(getattr(dw, f"power_{part}"))
        return float(trapezoid(p[mask], t[mask]))

    full = np.ones_like(t, dtype=bool)
    out = {"reach_end_time": end}
    for label, mask in (("run", full), ("reach", upto)):
        fp, ft = integral("perpendicular", mask), integral("tangential", mask)
        wp, wt = work("perpendicular", mask), work("tangential", mask)
        out[label] = {
            "force_integral_perpendicular": fp,
            "force_integral_tangential": ft,
            "force_integral_ratio_tan_over_per": ft / fp,
            "work_perpendicular": wp,
            "work_tangential": wt,
            "work_ratio_tan_over_per": wt / wp,
        }
    out["force_integral_check"] = {
        "perpendicular": dw.force_integral("perpendicular"),
        "tangential": dw.force_integral("tangential"),
    }
    return out, dw


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    n, duration = (16, 1.2) if args.quick else (20, 1.5)
    traj = oc.simulate(_repro.arm(n), oc.TravellingWave(), oc.SolverOptions(duration=duration))
    result, dw = balance(traj)
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    ax.plot(dw.t, -1e3 * np.asarray(dw.power_perpendicular), label="perpendicular")
    ax.plot(dw.t, -1e3 * np.asarray(dw.power_tangential), label="tangential")
    ax.axvline(result["reach_end_time"], color="grey", ls=":", lw=1)
    ax.set(xlabel="t [s]", ylabel="dissipated drag power [mW]", title=f"Drag during the standard reach ({n} segments)")
    ax.legend()
    figure = _repro.save(fig, args.fig_dir, "drag_balance", args.quick)
    data = {
        "paper": {"claim": "integrated tangential and perpendicular drag of almost the same magnitude"},
        "settings": {"n_segments": n, "duration": duration},
        "ours": result,
        "figure": figure,
    }
    path = _repro.write_json(args.json_dir, "drag_balance", data, args.quick)
    r = result["run"]
    print(
        f"force integral tan/per {r['force_integral_ratio_tan_over_per']:.2f}, "
        f"work tan/per {r['work_ratio_tan_over_per']:.2f} -> {path}"
    )
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_drag_balance", lambda: main(sys.argv[1:])))
