"""Y05 Figs. 6C-D and 7: the standard reach with both muscle models: snapshots, bend path, V_tan profile.

Standard reach: constant-velocity wave, ac_a = 0.625, ac_t = 1 s, 1.5 s simulated, 20 segments
(--quick: 16 segments, 1.2 s). Writes docs/reproduction/fig7_standard_reach.json and, per muscle
model, fig6_snapshots_<model>.png, fig7_bend_path_<model>.png and fig7_velocity_<model>.png, plus
fig7_velocity_both.png (the two profiles in one panel).
"""

from __future__ import annotations

import sys

import _repro
import matplotlib.pyplot as plt
import numpy as np

import octo_casadi as oc
from octo_casadi.analysis import bend_point, muscle_lengths, psi
from octo_casadi.cli import run_guarded
from octo_casadi.plotting import plot_bend_path, plot_bend_velocity, plot_snapshots

PAPER = {
    "bend_path": "almost straight (Fig. 7B)",
    "velocity_profile": "3 phases: minor decrease, monotonic increase, plateau and minor decrease (Fig. 7C)",
    "muscle_models": "almost identical arm shapes and velocity profiles; linear an order of magnitude faster",
}


def run_models(n_segments: int, duration: float) -> dict[str, oc.Trajectory]:
    runs = {}
    for model in ("nonlinear", "linear"):
        opts = oc.SolverOptions(duration=duration)
        runs[model] = oc.simulate(_repro.arm(n_segments, model=model), oc.TravellingWave(), opts)
    return runs


def muscle_length_summary(traj, bend_gone: float | None) -> dict:
    """Where the muscle lengths l / l0 lie (Y05: 'usually' 0.7-1.1 l0): per group the 5 and 95
    percentiles and the extremes over the run, and the fraction of samples in 0.7-1.1, over the run
    and until the bend is gone (the reach itself)."""
    lengths = muscle_lengths(traj)
    out = lengths.ranges()
    reach = traj.t <= (bend_gone if bend_gone is not None else traj.t[-1])
    for group, summary in out.items():
        r = lengths.group(group)
        summary["fraction_in_0.7_1.1"] = float(np.mean((r >= 0.7) & (r <= 1.1)))
        summary["fraction_in_0.7_1.1_during_reach"] = float(np.mean((r[reach] >= 0.7) & (r[reach] <= 1.1)))
    return out


def main(argv=None) -> dict:
    args = _repro.parser(__doc__.splitlines()[0]).parse_args(argv)
    n, duration = (16, 1.2) if args.quick else (20, 1.5)
    runs = run_models(n, duration)
    figures, results, bends = {}, {}, {}
    for model, traj in runs.items():
        bend = bend_point(traj)
        bends[model] = bend
        results[model] = _repro.reach_summary(traj)
        results[model]["muscle_lengths"] = muscle_length_summary(traj, bend.disappear_time)
        figures[f"snapshots_{model}"] = _repro.save(
            plot_snapshots(traj, 8), args.fig_dir, f"fig6_snapshots_{model}", args.quick
        )
        figures[f"bend_path_{model}"] = _repro.save(
            plot_bend_path(traj, bend), args.fig_dir, f"fig7_bend_path_{model}", args.quick
        )
        figures[f"velocity_{model}"] = _repro.save(
            plot_bend_velocity(bend), args.fig_dir, f"fig7_velocity_{model}", args.quick
        )
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    for model, bend in bends.items():
        ax.plot(bend.t, bend.velocity, label=f"{model} muscles")
    ax.set(xlabel="t [s]", ylabel="$V_{tan}$ [m/s]", title=f"Bend point V_tan, standard reach ({n} segments)")
    ax.set_ylim(bottom=0)
    ax.legend()
    figures["velocity_both"] = _repro.save(fig, args.fig_dir, "fig7_velocity_both", args.quick)

    nl, li = runs["nonlinear"], runs["linear"]
    both = bends["nonlinear"].present & bends["linear"].present
    dv = np.abs(bends["nonlinear"].velocity - bends["linear"].velocity)[both]
    shape_diff = np.linalg.norm(nl.centreline - li.centreline, axis=2).max(axis=1)
    comparison = {
        "psi_linear_vs_nonlinear": psi(li, nl),
        "max_centreline_distance": float(shape_diff.max()),
        "max_centreline_distance_over_length": float(shape_diff.max() / 0.24),
        "mean_abs_velocity_difference": float(np.nanmean(dv)) if dv.size else None,
        "peak_velocity_ratio_linear_over_nonlinear": (
            results["linear"]["peak_velocity"] / results["nonlinear"]["peak_velocity"]
            if results["linear"]["peak_velocity"] and results["nonlinear"]["peak_velocity"]
            else None
        ),
        "wall_time_ratio_nonlinear_over_linear": nl.stats["wall_time"] / li.stats["wall_time"],
        "steps_ratio_nonlinear_over_linear": nl.stats["steps"] / li.stats["steps"],
    }
    data = {
        "paper": PAPER,
        "settings": {"n_segments": n, "duration": duration, "ac_a": 0.625, "ac_t": 1.0, "profile": "constant"},
        "ours": results,
        "comparison": comparison,
        "figures": figures,
    }
    path = _repro.write_json(args.json_dir, "fig7_standard_reach", data, args.quick)
    for model, r in results.items():
        print(
            f"{model}: peak V_tan {r['peak_velocity']:.3f} m/s at {r['peak_time']:.2f} s, "
            f"path deviation {r['bend_path_deviation']:.3f}, extension {r['extension_time']} s"
        )
    print(f"-> {path}")
    return data


if __name__ == "__main__":
    sys.exit(run_guarded("reproduce_fig7_standard_reach", lambda: main(sys.argv[1:])))
