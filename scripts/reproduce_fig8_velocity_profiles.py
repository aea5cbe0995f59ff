"""Y05 Fig. 8C-F: families of bend-point velocity profiles.

C: 20 segments, constant-velocity wave, ac_a = 0.625, ac_t = 0.6-1.2 s in steps of 0.1 s;
D: the same with 40 segments; E: the same with the bell-shaped (minimum-jerk) front; F: ac_t =
0.58 s with the wave terminated at 0.5-1.0 of the arm (and not terminated). --quick: 20 and 40
segments, ac_t 0.6, 0.9, 1.2 s, terminations 0.5, 0.75, 1.0. All families run through
:func:`octo_casadi.sweep.run_sweep` (out/reproduction/fig8_*; one compiled model per family in the
full version). Writes docs/reproduction/fig8_velocity_profiles.json and
docs/figures/reproduction/fig8_velocity_profiles.png.
"""

from __future__ import annotations

import sys

import _repro
import matplotlib.pyplot as plt
import numpy as np

from octo_casadi.analysis import bend_point
from octo_casadi.cli import run_guarded

AC_T = [0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2]
QUICK_AC_T = [0.6, 0.9, 1.2]
TERMINATIONS = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, None]
QUICK_TERMINATIONS = [0.5, 0.75, 1.0, None]
PAPER = {
    "C": "3-phase profiles; the maximal velocity and the time to peak differ with ac_t (top curve 0.6 s)",
    "D_vs_C": "maximal velocities almost identical; 40-segment profiles shifted right by ~0.05 s, slightly lower "
    "minima, third phase 0.05-0.1 s longer; ~2x computing time",
    "E": "higher maximal velocities, large shift of the time to peak; often the arm not fully straightened",
    "F": "third phase from a large decrease (early termination) to a plateau (late or no termination)",
}


def family(args, name, n, duration, backend, points, profile="constant", ac_t=None):
    wave = {"ac_a": 0.625, "profile": profile}
    if ac_t is not None:
        wave["ac_t"] = ac_t
    base = _repro.run_config(n, duration, backend, **wave)
    runs = _repro.sweep(args, name, base, points)
    out = []
    for p, row, tr in runs:
        summary = _repro.reach_summary(tr) if tr is not None else {"status": row.get("status")}
        summary["wall_time"] = row.get("wall_time")
        bend = bend_point(tr) if tr is not None else None
        out.append({"point": p, "summary": summary, "bend": bend})
    return out


def _peaks(fam):
    return [f["summary"].get("peak_velocity") for f in fam]


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    if args.quick:
        n1, n2, ac_ts, terms, backend = 20, 40, QUICK_AC_T, QUICK_TERMINATIONS, "auto"
    else:
        n1, n2, ac_ts, terms, backend = 20, 40, AC_T, TERMINATIONS, "compiled"
    duration = max(ac_ts) + 0.6
    pts = [{"activation.ac_t": t} for t in ac_ts]
    fams = {
        "C": family(args, f"fig8C_n{n1}", n1, duration, backend, pts),
        "D": family(args, f"fig8D_n{n2}", n2, duration, backend, pts),
        "E": family(args, f"fig8E_n{n1}", n1, duration, backend, pts, profile="bell"),
        "F": family(
            args, f"fig8F_n{n1}", n1, 1.2, backend, [{"activation.termination_position": x} for x in terms], ac_t=0.58
        ),
    }
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), layout="constrained")
    titles = {
        "C": f"C: {n1} segments, constant front",
        "D": f"D: {n2} segments, constant front",
        "E": f"E: {n1} segments, bell-shaped front",
        "F": f"F: ac_t = 0.58 s, terminated waves ({n1} segments)",
    }
    for ax, (key, fam) in zip(axes.ravel(), fams.items(), strict=True):
        cmap = plt.get_cmap("viridis")
        for k, f in enumerate(fam):
            b = f["bend"]
            if b is None:
                continue
            label = ", ".join(f"{name.split('.')[-1]}={v}" for name, v in f["point"].items())
            ax.plot(b.t, b.velocity, color=cmap(k / max(len(fam) - 1, 1)), lw=1.2, label=label)
        ax.set(xlabel="t [s]", ylabel="$V_{tan}$ [m/s]", title=titles[key])
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=6)
    figure = _repro.save(fig, args.fig_dir, "fig8_velocity_profiles", args.quick)

    def table(fam):
        return [{**f["point"], **f["summary"]} for f in fam]

    c, d, e, f = (table(fams[k]) for k in "CDEF")
    cmp_cd = []
    for rc, rd in zip(c, d, strict=True):
        pc, pd = rc.get("peak_velocity"), rd.get("peak_velocity")
        cmp_cd.append(
            {
                "ac_t": rc["activation.ac_t"],
                "peak_ratio_n2_over_n1": pd / pc if pc and pd else None,
                "peak_time_shift": rd["peak_time"] - rc["peak_time"] if pc and pd else None,
                "min_velocity_n1": rc.get("phase1_min_velocity"),
                "min_velocity_n2": rd.get("phase1_min_velocity"),
                "disappear_shift": (rd["disappear_time"] - rc["disappear_time"])
                if rc.get("disappear_time") and rd.get("disappear_time")
                else None,
                "phase3_duration_change": (rd["phase3_duration"] - rc["phase3_duration"])
                if rc.get("phase3_duration") and rd.get("phase3_duration")
                else None,
            }
        )
    wall = {k: float(np.nansum([r.get("wall_time") or np.nan for r in t])) for k, t in (("C", c), ("D", d))}
    cmp_ce = []
    for rc, re_ in zip(c, e, strict=True):
        cmp_ce.append(
            {
                "ac_t": rc["activation.ac_t"],
                "peak_ratio_bell_over_constant": (re_["peak_velocity"] / rc["peak_velocity"])
                if rc.get("peak_velocity") and re_.get("peak_velocity")
                else None,
                "peak_time_shift": (re_["peak_time"] - rc["peak_time"])
                if rc.get("peak_velocity") and re_.get("peak_velocity")
                else None,
                "bell_straightened": re_.get("extension_time") is not None,
                "bell_straightness_final": re_.get("straightness_final"),
                "constant_straightened": rc.get("extension_time") is not None,
            }
        )
    ratios_cd = [x["peak_ratio_n2_over_n1"] for x in cmp_cd if x["peak_ratio_n2_over_n1"]]
    shifts_cd = [x["peak_time_shift"] for x in cmp_cd if x["peak_time_shift"] is not None]
    ours = {
        "C": c,
        "D": d,
        "E": e,
        "F": f,
        "C_vs_D": {
            "per_ac_t": cmp_cd,
            "peak_ratio_range": [min(ratios_cd), max(ratios_cd)] if ratios_cd else None,
            "mean_peak_time_shift": float(np.mean(shifts_cd)) if shifts_cd else None,
            "wall_time_n1": wall["C"],
            "wall_time_n2": wall["D"],
            "wall_time_ratio": wall["D"] / wall["C"],
            "backend": backend,
        },
        "C_vs_E": {
            "per_ac_t": cmp_ce,
            "bell_not_straightened": sum(not x["bell_straightened"] for x in cmp_ce),
            "constant_not_straightened": sum(not x["constant_straightened"] for x in cmp_ce),
        },
        "C_peak_decreases_with_ac_t": bool(np.all(np.diff([r.get("peak_velocity") or np.nan for r in c]) < 0)),
        "F_phase3_end_ratio": {str(r["activation.termination_position"]): r.get("phase3_end_ratio") for r in f},
        "F_phase3_mean_ratio": {str(r["activation.termination_position"]): r.get("phase3_mean_ratio") for r in f},
        "figure": figure,
    }
    data = {
        "paper": PAPER,
        "settings": {"n_segments": [n1, n2], "ac_a": 0.625, "ac_t": ac_ts, "terminations": terms, "duration": duration},
        "ours": ours,
    }
    path = _repro.write_json(args.json_dir, "fig8_velocity_profiles", data, args.quick)
    print(
        f"C vs D: peak ratio {ours['C_vs_D']['peak_ratio_range']}, shift {ours['C_vs_D']['mean_peak_time_shift']}, "
        f"wall ratio {ours['C_vs_D']['wall_time_ratio']:.2f} -> {path}"
    )
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig8_velocity_profiles", lambda: main(sys.argv[1:])))
