"""Y05 Fig. 10: final arm length vs the longitudinal:transverse force ratio, final shape vs dorsal:ventral.

Standard reach (20 segments, 1.5 s; --quick: 16 segments, 1.2 s, ratios 0.5, 1, 2) with the ratio
``muscle.longitudinal_to_transverse`` (A) or ``muscle.dorsal_to_ventral`` (B) from 0.5 to 2, run with
:func:`octo_casadi.sweep.run_sweep` (out/reproduction/fig10_*). Measures: final centre-line length
in percent of the 1:1 run's; the final total turning of the centre line, positive when the arm
curves towards its dorsal side (the side is measured from the mass pairs, not assumed), and the
tip's height above the base. Writes docs/reproduction/fig10_muscle_ratios.json and
docs/figures/reproduction/fig10_muscle_ratios.png.
"""

from __future__ import annotations

import sys

import _repro
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullFormatter

from octo_casadi.cli import run_guarded

RATIOS = [0.5, 0.67, 0.8, 1.0, 1.25, 1.5, 2.0]
QUICK_RATIOS = [0.5, 1.0, 2.0]
PAPER = {
    "length_range_percent": [90, 110],
    "longitudinal_stronger": "shorter (and thicker) arm",
    "dorsal_stronger": "arm curves upward (dorsally); ventral stronger: downward",
}


def experiment(args, n: int, duration: float, ratios: list[float]) -> dict:
    base = _repro.run_config(n, duration)
    lt = _repro.sweep(args, "fig10_lt", base, [{"muscle.longitudinal_to_transverse": r} for r in ratios])
    dv = _repro.sweep(args, "fig10_dv", base, [{"muscle.dorsal_to_ventral": r} for r in ratios])
    ref = next(tr for p, _, tr in lt if p["muscle.longitudinal_to_transverse"] == 1.0)
    ref_length = float(_repro.centreline_length(ref)[-1])
    rows_lt, rows_dv = [], []
    for p, row, tr in lt:
        length = float(_repro.centreline_length(tr)[-1])
        rows_lt.append(
            {
                "ratio": p["muscle.longitudinal_to_transverse"],
                "status": row.get("status"),
                "final_length": length,
                "final_length_percent": 100 * length / ref_length,
                "final_mean_width": float(np.linalg.norm(tr.dorsal[-1] - tr.ventral[-1], axis=1).mean()),
                "straightness_final": row.get("straightness_final"),
            }
        )
    for p, row, tr in dv:
        c = tr.centreline[-1]
        rows_dv.append(
            {
                "ratio": p["muscle.dorsal_to_ventral"],
                "status": row.get("status"),
                "final_dorsal_turning_rad": _repro.dorsal_turning(tr),
                "tip_height_above_base": float(c[-1, 1] - c[0, 1]),
                "straightness_final": row.get("straightness_final"),
            }
        )
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    a.plot([r["ratio"] for r in rows_lt], [r["final_length_percent"] for r in rows_lt], "o-")
    a.axhspan(90, 110, color="grey", alpha=0.15, label="Y05 range 90-110%")
    a.set(xscale="log", xlabel="longitudinal : transverse force ratio", ylabel="final length [% of 1:1]")
    a.set_xticks(ratios, [f"{r:g}" for r in ratios])
    a.xaxis.set_minor_formatter(NullFormatter())
    a.set_title("A: final arm length")
    a.legend(fontsize=8)
    cmap = plt.get_cmap("coolwarm")
    for k, (p, _, tr) in enumerate(dv):
        c = tr.centreline[-1]
        b.plot(c[:, 0], c[:, 1], color=cmap(k / max(len(dv) - 1, 1)), label=f"D:V = {p['muscle.dorsal_to_ventral']:g}")
    b.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="B: final arm shape (dorsal side up at the base)")
    b.legend(fontsize=7)
    figure = _repro.save(fig, args.fig_dir, "fig10_muscle_ratios", args.quick)
    lengths = [r["final_length_percent"] for r in rows_lt]
    turning = [r["final_dorsal_turning_rad"] for r in rows_dv]
    return {
        "longitudinal_to_transverse": rows_lt,
        "dorsal_to_ventral": rows_dv,
        "length_percent_range": [min(lengths), max(lengths)],
        "length_decreases_with_longitudinal": bool(np.all(np.diff(lengths) < 0)),
        "dorsal_stronger_curves_dorsally": bool(
            all(t > 0 for r, t in zip(ratios, turning, strict=True) if r > 1)
            and all(t < 0 for r, t in zip(ratios, turning, strict=True) if r < 1)
        ),
        "figure": figure,
    }


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    n, duration, ratios = (16, 1.2, QUICK_RATIOS) if args.quick else (20, 1.5, RATIOS)
    result = experiment(args, n, duration, ratios)
    data = {"paper": PAPER, "settings": {"n_segments": n, "duration": duration, "ratios": ratios}, "ours": result}
    path = _repro.write_json(args.json_dir, "fig10_muscle_ratios", data, args.quick)
    lo, hi = result["length_percent_range"]
    print(
        f"final length {lo:.1f}-{hi:.1f}% of 1:1; dorsal stronger curves dorsally: "
        f"{result['dorsal_stronger_curves_dorsally']} -> {path}"
    )
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig10_muscle_ratios", lambda: main(sys.argv[1:])))
